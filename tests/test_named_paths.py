"""Text points where something is: every repository path (``plant/units/asm1.py``, ``experiments/core/``)
and every dotted name of the project (``plant.bsm1.simulator.PlantSetup``) that a docstring, a comment, a
help text, the text of a generated report, README or the documentation names exists."""
import ast
import dataclasses
import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PATH = re.compile(r"(?<![\w/.\-])((?:plant|controllers|experiments|tests|tools|docs)/[\w/.\-]*"
                  r"(?:\.(?:py|md|json|csv|ascii|mat|gz|yml|toml)|/))")
DOTTED = re.compile(r"(?<![\w./{])((?:plant|controllers|experiments)(?:\.[A-Za-z_]\w*)+)")


def _resolves(dotted: str) -> bool:
    """Whether ``dotted`` is a module of the project, or an attribute (a dataclass field too) of one."""
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for name in parts[i:]:
            fields = getattr(obj, "__dataclass_fields__", {})
            if name in fields and not hasattr(obj, name):
                field = fields[name]
                obj = field.type if isinstance(field.type, type) else None
                if obj is None:
                    return True  # a field whose type is text: its own attributes are not checked
                continue
            if not hasattr(obj, name):
                return False
            obj = getattr(obj, name)
        return True
    return False


def _text_of(path: Path) -> str:
    """The strings (docstrings, help and report text, the literal parts of f-strings) and comments of a
    module; the whole of a page."""
    text = path.read_text()
    if path.suffix != ".py":
        return text
    strings = [n.value for n in ast.walk(ast.parse(text)) if isinstance(n, ast.Constant) and isinstance(n.value, str)]
    comments = [line.split("#", 1)[1] for line in text.splitlines() if "#" in line]
    return "\n".join(strings + comments)


CODE_SNIPPETS = {"tests/mutation_check.py", "tests/test_named_paths.py"}
"""Files whose strings are code, not text about the repository (the mutations' lines, this test's probe)."""
FILES = sorted([p for d in ("plant", "controllers", "experiments", "tests", "tools") for p in (ROOT / d).rglob("*.py")
                if str(p.relative_to(ROOT)) not in CODE_SNIPPETS]
               + list((ROOT / "docs").rglob("*.md")) + [ROOT / "README.md"])


def named_nowhere(path: Path) -> list:
    """The paths and dotted names ``path`` names that do not exist."""
    blob, bad = _text_of(path), []
    for m in PATH.finditer(blob):
        named = m.group(1).rstrip(".")
        if not (ROOT / named).exists():
            bad.append(named)
    for m in DOTTED.finditer(blob):
        named = m.group(1).rstrip(".")
        if not _resolves(named):
            bad.append(named)
    return sorted(set(bad))


@pytest.mark.parametrize("path", FILES, ids=[str(p.relative_to(ROOT)) for p in FILES])
def test_every_path_and_name_the_text_names_exists(path):
    assert named_nowhere(path) == []


def test_the_check_sees_a_path_and_a_name_that_moved(tmp_path):
    probe = tmp_path / "probe.md"
    probe.write_text("See ``plant/simulator.py``, ``plant.simulate.simulate`` and ``experiments/instruction_time/"
                     "presets.py``; ``plant.simulation.loop.simulate`` and ``plant/units/`` are there.")
    assert named_nowhere(probe) == ["experiments/instruction_time/presets.py", "plant.simulate.simulate",
                                    "plant/simulator.py"]
    assert dataclasses.is_dataclass(importlib.import_module("plant.bsm1.simulator").PlantSetup)
