"""The sweep's figure, from the store only."""
from __future__ import annotations

from pathlib import Path

from ..core.pages import plt, save_figure
from ..core.paths import FIGURES
from ..core.store import Store
from ..setups import sweep
from ..setups.sweep import SweepSettings
from .settings import STORE


def plot(settings: SweepSettings | None = None, store: Store | None = None, fig_dir: Path = FIGURES,
         command: str = "") -> dict:
    """setpoint_sweep.png|pdf in ``fig_dir`` from the store only (default settings ``SweepSettings()``, default
    store ``STORE``); returns {'figure': [paths], 'optimum': {cost form: {weather: set-point [g/m3]}}}. A run
    missing from the store is a FileNotFoundError naming the command that makes it."""
    settings = settings or SweepSettings()
    data = sweep.load(settings, store if store is not None else Store(STORE, check=False), command)
    fig = sweep.figure(data)
    paths = save_figure(fig, fig_dir, "setpoint_sweep")
    plt.close(fig)
    return {"figure": paths, "optimum": {f: sweep.optimal_setpoints(f, data) for f in settings.forms}}


__all__ = ["plot"]
