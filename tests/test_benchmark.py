"""The benchmark's own arithmetic: what it attributes to the plant, and the memory it counts."""
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from experiments.benchmark.main_job import tree_rss_bytes
from experiments.benchmark.plant import loop_overhead
from plant.builtin_influent import builtin_influent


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


def test_the_noise_levers_are_measured_against_the_plant_s_own_integration_of_the_same_noise():
    from experiments.benchmark.noise import noise_levers

    res = noise_levers(builtin_influent(["dry"]), n=3, n_collocation=1)
    assert list(res) == ["noise-free sensors", "noise, as the plant integrates it", "16-point output grid",
                         "one call per 1-min segment", "... noise held over each minute",
                         "restart at each knot, one call", "Radau IIA, an element per knot (1)", "rtol 0.0001"]
    own = res["noise, as the plant integrates it"]
    assert own["max_rel_diff"] == 0.0 and res["noise-free sensors"]["max_rel_diff"] is None
    assert own["steps"] > 3 * res["noise-free sensors"]["steps"]       # the noise is what costs the steps
    # the same noise integrated another way: the same states within the integrator's tolerance
    for label in ("16-point output grid", "one call per 1-min segment", "restart at each knot, one call"):
        assert 0 < res[label]["max_rel_diff"] < 1e-3, label
    # a one-step method without error control: its steps are its elements, one per noise segment; the
    # sensor's range and Q_a's limits put kinks inside them, so its state is printed, not bounded here
    radau = res["Radau IIA, an element per knot (1)"]
    assert radau["steps"] == 15 and 0 < radau["max_rel_diff"] < np.inf
    assert 0 < res["rtol 0.0001"]["max_rel_diff"] < 1e-2               # ten times looser: a coarser state
    assert res["... noise held over each minute"]["max_rel_diff"] > 1e-3   # another noise signal, not a lever


def test_the_replay_benchmark_refuses_an_arm_without_instruction_before_any_run():
    from experiments.benchmark.replay import run_replay

    with pytest.raises(ValueError, match="'operator' has no instruction by the operator"):
        run_replay(arm="operator")


def test_two_benchmark_modes_at_once_are_refused_naming_both_before_any_run(capsys):
    from experiments.benchmark.cli import build_parser

    with pytest.raises(SystemExit):
        build_parser().parse_args(["--noise", "--replay"])
    assert "argument --replay: not allowed with argument --noise" in capsys.readouterr().err
