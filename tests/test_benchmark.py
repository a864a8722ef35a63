"""The benchmark's own arithmetic: what it attributes to the plant, and the memory it counts."""
import subprocess
import sys
import textwrap
import time

import pytest

from experiments.benchmark.main_job import tree_rss_bytes
from experiments.benchmark.plant import loop_overhead
from plant.inputs.builtin_influent import builtin_influent


def test_the_loop_time_is_split_into_the_plant_steps_and_the_rest():
    res = loop_overhead(builtin_influent(["dry"]), repeat=1)
    assert list(res) == ["bare plant", "fixed operation + cost", "operator + cost", "ITPI agent + cost"]
    for name, r in res.items():
        assert 0 < r["plant_s"] < r["wall_s"], name
        assert r["outside_plant"] == pytest.approx((r["wall_s"] - r["plant_s"]) / r["plant_s"])
    assert res["bare plant"]["ratio"] == 1.0
    # the bare plant's loop is the observation and the records: well under the plant's own time
    assert res["bare plant"]["outside_plant"] < 0.5


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_the_memory_of_a_job_counts_all_its_processes():
    """A small parent with a child holding 150 MB: the tree's sum has both, the largest is the child."""
    child = "b = bytearray(150 * 2**20); b[::4096] = b'1' * len(b[::4096]); import time; time.sleep(20)"
    parent = textwrap.dedent(f"""
        import subprocess, sys, time
        p = subprocess.Popen([sys.executable, "-c", {child!r}])
        time.sleep(20)
    """)
    proc = subprocess.Popen([sys.executable, "-c", parent])
    try:
        deadline = time.monotonic() + 15
        total = largest = 0
        while time.monotonic() < deadline and largest < 150 * 2**20:
            time.sleep(0.3)
            total, largest = tree_rss_bytes(proc.pid)
        assert largest >= 150 * 2**20
        assert total > largest + 5 * 2**20  # the parent interpreter is in the sum too
    finally:
        try:
            subprocess.run(["pkill", "-P", str(proc.pid)], check=False)
        except FileNotFoundError:  # no pkill: the child ends by itself after its sleep
            pass
        proc.kill()
        proc.wait()


def test_the_noise_mode_measures_each_method_the_loop_s_split_and_the_environment():
    from experiments.benchmark.noise import env_speed, loop_split, plant_speeds

    inf = builtin_influent(["dry"])
    speeds = plant_speeds(inf, repeat=1)
    assert list(speeds) == ["cvodes", "rk4 x 90"]
    for cases in speeds.values():
        ideal, noisy = cases["ideal sensors"], cases["BSM1 sensors and noise"]
        assert cases["noisy_over_ideal"] == pytest.approx(noisy["days_per_s"] / ideal["days_per_s"])
        assert ideal["ms_per_interval"] == pytest.approx(1e3 / (ideal["days_per_s"] * 96))
    # CVODES resolves the noise with its own steps; the fixed step does not: the claim README makes
    assert speeds["cvodes"]["noisy_over_ideal"] < 0.5 < speeds["rk4 x 90"]["noisy_over_ideal"]
    split = loop_split(inf, repeat=1)
    for r in split.values():
        assert r["integrator_ms"] + r["rest_ms"] == pytest.approx(r["ms_per_interval"])
        assert 0 < r["rest_ms"] < r["ms_per_interval"]
    env = env_speed(days=1, repeat=1)
    assert env["steps_per_s"] > 0 and env["method"] == "rk4 x 90"


def test_the_replay_benchmark_refuses_an_arm_without_instruction_before_any_run():
    from experiments.benchmark.replay import run_replay

    with pytest.raises(ValueError, match="'operator' has no instruction by the operator"):
        run_replay(arm="operator")


def test_two_benchmark_modes_at_once_are_refused_naming_both_before_any_run(capsys):
    from experiments.benchmark.cli import build_parser

    with pytest.raises(SystemExit):
        build_parser().parse_args(["--noise", "--replay"])
    assert "argument --replay: not allowed with argument --noise" in capsys.readouterr().err
