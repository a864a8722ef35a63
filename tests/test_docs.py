"""The documentation: it builds with no warning, a study page shows the study's stored table (or the
command that makes it), and README stays a front door."""
import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _hooks():
    spec = importlib.util.spec_from_file_location("docs_hooks", ROOT / "docs" / "hooks.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_documentation_builds_strictly(tmp_path):
    mkdocs = shutil.which("mkdocs")
    cmd = [mkdocs] if mkdocs else [sys.executable, "-m", "mkdocs"]
    out = subprocess.run(cmd + ["build", "--strict", "--site-dir", str(tmp_path / "site")], cwd=ROOT,
                         capture_output=True, text=True, env=dict(os.environ, NO_MKDOCS_2_WARNING="1"))
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    assert (tmp_path / "site" / "studies" / "instruction_time" / "index.html").is_file()


def test_a_page_shows_the_studys_stored_table_or_the_command_that_makes_it(tmp_path, monkeypatch):
    hooks = _hooks()
    monkeypatch.setattr(hooks, "ROOT", tmp_path)
    page = "# Study\n\n<!-- stored-table: instruction_time -->\n"
    empty = hooks.on_page_markdown(page, None, None, None)
    assert "`python -m experiments.instruction_time` makes the runs and writes this table" in empty
    table = tmp_path / "reports" / "data" / "instruction_time" / "table.md"
    table.parent.mkdir(parents=True)
    table.write_text("| arm | cost |\n| --- | --- |\n| operator | 414.08 |\n")
    shown = hooks.on_page_markdown(page, None, None, None)
    assert "| operator | 414.08 |" in shown and "stored-table" not in shown


def test_every_study_page_takes_its_numbers_from_a_stored_table():
    for name in ("instruction_time", "itpi_ablation", "controller_comparison", "bsm1_scoreboard"):
        assert f"<!-- stored-table: {name} -->" in (ROOT / "docs" / "studies" / f"{name}.md").read_text(), name


def test_the_readme_is_a_front_door_of_at_most_250_lines():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 250, len(lines)
    assert "python -m pip install -e \".[test]\" && python -m experiments.instruction_time" in "\n".join(lines)
    assert "python -m pytest" in "\n".join(lines)
