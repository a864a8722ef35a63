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
    out = subprocess.run(cmd + ["check", "--no-cache", "plant", "controllers", "experiments", "tests", "tools"],
                         cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_jit_builds_leave_no_file_in_the_current_folder(tmp_path, monkeypatch):
    from plant.bsm1.simulator import Simulator
    monkeypatch.chdir(tmp_path)
    sim = Simulator(jit=True)
    assert os.getcwd() == str(tmp_path)
    assert list(tmp_path.iterdir()) == []
    assert sim.jit_used or shutil.which("gcc") is None


FLOOR = "core"      # experiments/core: the framework (runs, store, executor, progress, Dask, CLI frame, pages, paths)
SHARED = "setups"   # experiments/setups: content several studies share (the ITPI family, presets, tariffs, ...)


def _studies() -> dict:
    """{study name: its files}: every package and module of experiments/ but the floor."""
    out = {}
    for p in sorted((ROOT / "experiments").iterdir()):
        if p.name.startswith(("_", ".")) or p.name in (FLOOR, SHARED, "data"):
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


def test_the_floor_imports_no_study_nor_the_shared_setups():
    above = set(_studies()) | {SHARED}
    bad = {str(f.relative_to(ROOT)): sorted(_experiments_modules_imported(f) & above)
           for f in (ROOT / "experiments" / FLOOR).rglob("*.py")}
    assert {k: v for k, v in bad.items() if v} == {}


def test_the_shared_setups_import_only_the_floor():
    studies = set(_studies())
    bad = {str(f.relative_to(ROOT)): sorted(_experiments_modules_imported(f) & studies)
           for f in (ROOT / "experiments" / SHARED).rglob("*.py")}
    assert {k: v for k, v in bad.items() if v} == {}


def _module_of(path: Path) -> tuple:
    """The module a file is, as parts below the root: ('plant', 'units', 'asm1'), ('tests', 'test_store'), ..."""
    parts = path.relative_to(ROOT).with_suffix("").parts
    return parts[:-1] if parts[-1] == "__init__" else parts


def _private_imports(path: Path) -> list:
    """(line, module, name) of every ``from X import _name`` in ``path`` whose X is another module of the
    project: a private name is its module's own."""
    tree = ast.parse(path.read_text(), filename=str(path))
    here = _module_of(path)
    package = here if path.name == "__init__.py" else here[:-1]
    out = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.ImportFrom):
            continue
        if node.level:
            base = list(package)[:len(package) - (node.level - 1)]
            target = tuple(base + (node.module.split(".") if node.module else []))
        else:
            target = tuple((node.module or "").split("."))
        if target[0] not in ALLOWED and target[0] not in ("tests", "tools"):
            continue
        for a in node.names:
            if a.name.startswith("_") and not a.name.startswith("__") and target != here:
                out.append((node.lineno, ".".join(target), a.name))
    return out


def test_no_private_name_is_imported_from_another_module():
    files = ([p for layer in ALLOWED for p in (ROOT / layer).rglob("*.py")] + sorted((ROOT / "tests").glob("*.py"))
             + sorted((ROOT / "tools").glob("*.py")))
    bad = {str(p.relative_to(ROOT)): _private_imports(p) for p in files}
    assert {k: v for k, v in bad.items() if v} == {}


def test_the_private_name_check_sees_a_private_import(tmp_path):
    """The check above can fail: a study importing a private name of the floor, or of a module beside it
    in its own package, is caught."""
    fake = ROOT / "experiments" / "instruction_time" / "_probe_private_import.py"
    try:
        fake.write_text("from ..core.parallel import _Job\nfrom .run import _private_of_the_same_study\n")
        assert _private_imports(fake) == [(1, "experiments.core.parallel", "_Job"),
                                          (2, "experiments.instruction_time.run", "_private_of_the_same_study")]
    finally:
        fake.unlink()


MAX_FUNCTION_LINES = 80


def _long_functions(path: Path) -> list:
    """(name, lines) of the functions of ``path`` longer than ``MAX_FUNCTION_LINES``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    functions = [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]
    lengths = [(n.name, n.end_lineno - n.lineno + 1) for n in functions]
    return [(name, lines) for name, lines in lengths if lines > MAX_FUNCTION_LINES]


def test_no_function_is_longer_than_80_lines():
    files = [p for d in ("plant", "controllers", "experiments", "tools") for p in (ROOT / d).rglob("*.py")]
    bad = {str(p.relative_to(ROOT)): _long_functions(p) for p in files}
    assert {k: v for k, v in bad.items() if v} == {}


UNIT_MODULES = sorted((ROOT / "plant" / "units").glob("*.py"))
ASSEMBLIES = ("plant.bsm1", "plant.bsm2")


def _assembly_imports(path: Path) -> list:
    """The plant assemblies (and layers above the plant) a module of plant/units/ imports."""
    tree = ast.parse(path.read_text(), filename=str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            prefix = {0: "", 1: "plant.units.", 2: "plant."}[node.level]
            found.add(prefix + (node.module or ""))
    return sorted(m for m in found if m.startswith(ASSEMBLIES) or m.split(".")[0] in ("controllers", "experiments"))


@pytest.mark.parametrize("path", UNIT_MODULES, ids=[p.stem for p in UNIT_MODULES])
def test_a_unit_model_imports_no_plant_assembly(path):
    """The units both plants use sit apart from the plants that join them: nothing in plant/units/ imports
    plant.bsm1 or plant.bsm2 (nor anything above the plant)."""
    assert _assembly_imports(path) == []


def test_the_unit_check_sees_a_unit_that_imports_a_plant(tmp_path):
    fake = tmp_path / "probe.py"
    fake.write_text("from plant.bsm1.layout import N_TANKS\nfrom ..bsm2 import layout\n")
    assert _assembly_imports(fake) == ["plant.bsm1.layout", "plant.bsm2"]


def test_the_rooms_of_plant_are_these_and_each_says_what_it_holds():
    rooms = sorted(p.name for p in (ROOT / "plant").iterdir() if p.is_dir() and (p / "__init__.py").exists())
    assert rooms == ["bsm1", "bsm2", "economics", "infrastructure", "inputs", "instrumentation", "simulation", "units"]
    loose = sorted(p.name for p in (ROOT / "plant").glob("*.py") if p.name not in ("__init__.py", "errors.py"))
    assert loose == []
    for room in rooms:
        assert len(ast.get_docstring(ast.parse((ROOT / "plant" / room / "__init__.py").read_text())) or "") > 40, room


def test_jit_and_interpreted_functions_give_the_same_numbers_to_the_last_bit(monkeypatch):
    """What lets the test suite run interpreted (tests/conftest.py): a 12-h closed-loop run with the
    plant's functions JIT-compiled and interpreted gives identical states."""
    import numpy as np

    from plant.bsm1.simulator import Simulator
    from plant.bsm1.steady_state import steady_state
    from plant.inputs.weather import weather_influent
    from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
    from plant.simulation.contract import FixedOperation
    from plant.simulation.loop import simulate
    if shutil.which("gcc") is None and shutil.which("cc") is None:
        pytest.skip("no C compiler: nothing is JIT-compiled here")
    inf = weather_influent(1, seed=3).slice(0, 49)
    compiled = Simulator(jit=True)
    interpreted = Simulator(jit=False)
    assert compiled.jit_used and not interpreted.jit_used
    x0 = steady_state(interpreted, DEFAULT_CLOSED_LOOP, inf.data.mean(axis=0))
    a, b = (simulate(s, FixedOperation(DEFAULT_CLOSED_LOOP), inf, x0) for s in (compiled, interpreted))
    assert np.array_equal(a.states, b.states) and np.array_equal(a.inputs, b.inputs)


RESULT_DATACLASSES = {"Tape", "TapeOf", "SystemFunctions", "PlantModel", "Observation", "Influent", "OperatingPoint",
                      "_Entry", "PriceTable", "LagChain", "FOPDT", "PredictionCheckRun", "ABACTuning",
                      "ControllerContext"}
"""Frozen dataclasses that hold results or internal layouts, not settings a user writes."""


def _undocumented_fields(path: Path) -> dict:
    """{class: fields missing from its docstring's Attributes section} of the settings dataclasses in
    ``path`` (frozen dataclasses not in ``RESULT_DATACLASSES``)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    out = {}
    for c in ast.walk(tree):
        if not isinstance(c, ast.ClassDef) or c.name in RESULT_DATACLASSES:
            continue
        if not any("dataclass" in ast.unparse(d) and "frozen=True" in ast.unparse(d) for d in c.decorator_list):
            continue
        fields = [s.target.id for s in c.body if isinstance(s, ast.AnnAssign) and isinstance(s.target, ast.Name)]
        doc = ast.get_docstring(c) or ""
        section = doc.split("Attributes:", 1)[1] if "Attributes:" in doc else ""
        named = {line.strip().split(":", 1)[0] for line in section.splitlines() if line.startswith("    ")
                 and not line.startswith("        ") and ":" in line}
        missing = [f for f in fields if f not in named]
        if missing:
            out[c.name] = missing
    return out


def test_every_settings_field_is_documented_in_an_attributes_section():
    """Settings document each field (Google style), which the API reference renders as a table."""
    bad = {str(p.relative_to(ROOT)): _undocumented_fields(p) for layer in ALLOWED for p in (ROOT / layer).rglob("*.py")}
    assert {k: v for k, v in bad.items() if v} == {}
