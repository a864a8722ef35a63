"""MkDocs hook: a page's stored tables come from the study's own stored table, never from the page.

A line ``<!-- stored-table: STUDY -->`` in a page is replaced by ``reports/data/STUDY/table.md``, the
table the study writes from its stored runs each time it writes its report (``experiments.core.pages.
docs_table``), so a page cannot show numbers of an older run than the one stored. Where the study has
not been run in this checkout, the page says which command makes the table.
"""
from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MARK = re.compile(r"^<!-- stored-table: ([a-z0-9_]+) -->$", re.M)
COMMANDS = {"bsm1_validation": "python -m experiments.bsm1_validation",
            "bsm2_validation": "python -m experiments.bsm2_validation",
            "instruction_time": "python -m experiments.instruction_time",
            "itpi_ablation": "python -m experiments.itpi_ablation",
            "controller_comparison": "python -m experiments.controller_comparison",
            "bsm1_scoreboard": "python -m experiments.bsm1_scoreboard",
            "benchmark": "python -m experiments.benchmark",
            "rl_training": "python -m experiments.rl_training",
            "tariffs": "python -m experiments.controller_comparison.tariffs"}


def stored_table(study: str) -> str:
    path = ROOT / "reports" / "data" / study / "table.md"
    if path.is_file():
        return path.read_text()
    command = COMMANDS.get(study, f"python -m experiments.{study}")
    return (f'!!! note "Not run in this checkout yet"\n    `{command}` makes the runs and writes this table '
            f"(`reports/data/{study}/table.md`), which this page then shows.\n")


def on_page_markdown(markdown, page, config, files):
    return MARK.sub(lambda m: stored_table(m.group(1)), markdown)
