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
    from plant.system import Simulator
    monkeypatch.chdir(tmp_path)
    sim = Simulator()
    assert os.getcwd() == str(tmp_path)
    assert list(tmp_path.iterdir()) == []
    assert sim.jit_used or shutil.which("gcc") is None
