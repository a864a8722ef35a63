"""One command-line frame: every study that runs the plant takes ``--solver`` (and ``--sensors`` where it
offers sensor sets), both defined once in ``experiments/core/cli.py``, and refuses a bad value naming the
option before any work."""
import ast
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ("instruction_time", "itpi_ablation", "controller_comparison", "controller_comparison.tariffs",
           "bsm1_scoreboard", "setpoint_sweep", "rl_training", "do_loop_analysis", "bsm1_validation",
           "bsm2_validation", "abac_comparison")
"""Every study whose command runs the plant."""


def _main(study: str):
    module = importlib.import_module(f"experiments.{study}" + ("" if "." in study else ".cli"))
    return module.main


@pytest.mark.parametrize("study", STUDIES)
def test_every_study_that_runs_the_plant_offers_solver(study, capsys):
    with pytest.raises(SystemExit) as exc:
        _main(study)(["--help"])
    assert exc.value.code == 0
    assert "--solver KEY=VALUE" in capsys.readouterr().out


@pytest.mark.parametrize("study", STUDIES)
def test_a_bad_solver_setting_is_refused_naming_the_option_before_any_work(study, tmp_path, capsys):
    argv = ["--solver", "rtol=abc"]
    if study not in ("bsm1_validation", "bsm2_validation", "abac_comparison", "do_loop_analysis"):
        argv += ["--store", str(tmp_path / "store")]
    with pytest.raises(SystemExit) as exc:
        _main(study)(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--solver" in err and "rtol" in err
    assert not (tmp_path / "store").exists() or not any((tmp_path / "store").iterdir())


def test_solver_and_sensors_are_defined_in_the_frame_alone():
    defined = []
    for path in (ROOT / "experiments").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "add_argument" and node.args \
                    and isinstance(node.args[0], ast.Constant) and node.args[0].value in ("--solver", "--sensors"):
                defined.append((str(path.relative_to(ROOT)), node.args[0].value))
    assert sorted(defined) == [("experiments/core/cli.py", "--sensors"), ("experiments/core/cli.py", "--solver")]


def test_the_solver_option_reaches_the_runs_it_names():
    from experiments.bsm1_scoreboard.cli import build_settings as scoreboard
    from experiments.bsm1_scoreboard.cli import parser as scoreboard_parser
    from experiments.controller_comparison.cli import build_settings as comparison
    from experiments.controller_comparison.cli import parser as comparison_parser
    from experiments.instruction_time.cli import build_settings as itpi
    from experiments.instruction_time.cli import parser as itpi_parser
    args = ["--solver", "fixed_step.steps_per_interval=180"]
    s = itpi(itpi_parser().parse_args(["--days", "400", *args]))
    assert s.plant.solver.fixed_step.steps_per_interval == 180
    c = comparison(comparison_parser().parse_args(["--scenarios", "dry", "--controllers", "fixed_2.0", *args]))
    assert c.plant.solver.fixed_step.steps_per_interval == 180
    b = scoreboard(scoreboard_parser().parse_args(["--rows", "default", *args]))
    assert b.solver.fixed_step.steps_per_interval == 180
    cvodes = itpi(itpi_parser().parse_args(["--days", "400", "--solver", "fixed_step=null", "rtol=1e-6"]))
    assert cvodes.plant.solver.fixed_step is None and cvodes.plant.solver.rtol == 1e-6
    rk4 = comparison(comparison_parser().parse_args(["--scenarios", "dry", "--controllers", "fixed_2.0", "--solver",
                                                     "fixed_step=null", "fixed_step=rk4"]))
    assert rk4.plant.solver.fixed_step.method == "rk4"
