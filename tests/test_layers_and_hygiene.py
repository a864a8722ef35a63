"""Project rules that code review alone would not keep: layers import downward, ruff is clean, JIT
builds leave nothing in the user's folder."""
import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ALLOWED = {"plant": {"plant"}, "controllers": {"plant", "controllers"},
           "experiments": {"plant", "controllers", "experiments"}}


def _project_imports(path: Path) -> set:
    tree = ast.parse(path.read_text(), filename=str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split(".")[0])
    return found & set(ALLOWED)


@pytest.mark.parametrize("layer", sorted(ALLOWED))
def test_layers_import_only_downward(layer):
    bad = {str(p.relative_to(ROOT)): sorted(_project_imports(p) - ALLOWED[layer])
           for p in (ROOT / layer).rglob("*.py")}
    assert {k: v for k, v in bad.items() if v} == {}


def test_ruff_finds_nothing():
    ruff = shutil.which("ruff")
    cmd = [ruff] if ruff else [sys.executable, "-m", "ruff"]
    out = subprocess.run(cmd + ["check", "--no-cache", "plant", "controllers", "experiments", "tests"], cwd=ROOT,
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_jit_builds_leave_no_file_in_the_current_folder(tmp_path, monkeypatch):
    from plant.simulator import Simulator
    monkeypatch.chdir(tmp_path)
    sim = Simulator(jit=True)
    assert os.getcwd() == str(tmp_path)
    assert list(tmp_path.iterdir()) == []
    assert sim.jit_used or shutil.which("gcc") is None


FLOOR = "core"  # experiments/core: the runner, store, executor, CLI frame, PDF pages, paths, presets


def _studies() -> dict:
    """{study name: its files}: every package and module of experiments/ but the floor."""
    out = {}
    for p in sorted((ROOT / "experiments").iterdir()):
        if p.name.startswith(("_", ".")) or p.name in (FLOOR, "data"):
            continue
        if p.is_dir() and (p / "__init__.py").exists():
            out[p.name] = sorted(p.rglob("*.py"))
        elif p.suffix == ".py":
            out[p.stem] = [p]
    return out


def _experiments_modules_imported(path: Path) -> set:
    """The experiments.<name> that ``path`` imports (absolute or relative), by their first part."""
    tree = ast.parse(path.read_text(), filename=str(path))
    rel = path.relative_to(ROOT / "experiments").parts
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name.split(".")[1] for a in node.names if a.name.startswith("experiments.")}
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0 and node.module and node.module.startswith("experiments."):
                found.add(node.module.split(".")[1])
            elif node.level == 0 and node.module == "experiments":
                found |= {a.name for a in node.names}
            elif node.level > 0:
                base = list(rel[:-1])[:len(rel) - node.level]  # the package the dots reach
                parts = base + (node.module.split(".") if node.module else [])
                if parts:
                    found.add(parts[0])
                else:  # 'from .. import x' at the top of experiments/
                    found |= {a.name for a in node.names}
    return found


def test_no_study_imports_another_only_the_floor_under_them():
    studies = _studies()
    assert {"instruction_time", "itpi_ablation", "controller_comparison", "gym", "setpoint_sweep"} <= set(studies)
    bad = {}
    for name, files in studies.items():
        for f in files:
            others = sorted(_experiments_modules_imported(f) & (set(studies) - {name}))
            if others:
                bad[str(f.relative_to(ROOT))] = others
    assert bad == {}


def test_the_floor_imports_no_study():
    studies = set(_studies())
    bad = {str(f.relative_to(ROOT)): sorted(_experiments_modules_imported(f) & studies)
           for f in (ROOT / "experiments" / FLOOR).rglob("*.py")}
    assert {k: v for k, v in bad.items() if v} == {}


def test_jit_and_interpreted_functions_give_the_same_numbers_to_the_last_bit(monkeypatch):
    """What lets the test suite run interpreted (tests/conftest.py): a 12-h closed-loop run with the
    plant's functions JIT-compiled and interpreted gives identical states."""
    import numpy as np

    from plant.control import FixedOperation
    from plant.operation import DEFAULT_CLOSED_LOOP
    from plant.simulate import simulate
    from plant.simulator import Simulator
    from plant.steady_state import steady_state
    from plant.weather import weather_influent
    if shutil.which("gcc") is None and shutil.which("cc") is None:
        pytest.skip("no C compiler: nothing is JIT-compiled here")
    inf = weather_influent(1, seed=3).slice(0, 49)
    compiled = Simulator(jit=True)
    interpreted = Simulator(jit=False)
    assert compiled.jit_used and not interpreted.jit_used
    x0 = steady_state(interpreted, DEFAULT_CLOSED_LOOP, inf.data.mean(axis=0))
    a, b = (simulate(s, FixedOperation(DEFAULT_CLOSED_LOOP), inf, x0) for s in (compiled, interpreted))
    assert np.array_equal(a.states, b.states) and np.array_equal(a.inputs, b.inputs)
