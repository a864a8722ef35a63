"""Where the experiments read and write, defined once (relative to the repository root)."""
from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
"""The repository root."""
REPORTS = ROOT / "reports"
"""PDF reports; their figures and data go below it by default."""
DATA = REPORTS / "data"
FIGURES = REPORTS / "figures"
ITPI_STORE = DATA / "instruction_time" / "store"
"""The store of the ITPI family of runs: the instruction-time study's, shared by its ablation (their
common runs, such as the operator's, are made once)."""


def shown(path) -> str:
    """A path as a user reads it: relative to the repository root where it lies below it."""
    path = Path(path).resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


__all__ = ["ROOT", "REPORTS", "DATA", "FIGURES", "ITPI_STORE", "shown"]
