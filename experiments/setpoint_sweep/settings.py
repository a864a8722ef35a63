"""Where the set-point sweep study stores its runs and writes its figure; its settings are the shared
``experiments.setups.sweep.SweepSettings``."""
from __future__ import annotations

from pathlib import Path

from ..core.paths import DATA, FIGURES
from ..setups.sweep import SweepSettings

STORE = DATA / "setpoint_sweep" / "store"
"""The study's store."""


def default_figures(settings: SweepSettings, store_dir: Path) -> Path:
    """``reports/figures`` for the default sweep in the default store; otherwise beside the store, so
    that another sweep never overwrites the main figure."""
    if settings == SweepSettings() and Path(store_dir).resolve() == STORE.resolve():
        return FIGURES
    return Path(store_dir).parent / "figures"


__all__ = ["STORE", "default_figures"]
