"""Making the sweep's runs into the store."""
from __future__ import annotations

from ..core.store import Store
from ..setups import sweep
from ..setups.sweep import SweepSettings
from .settings import STORE


def run(settings: SweepSettings | None = None, store: Store | None = None, *, workers: int | None = None,
        progress: bool = True, executor=None) -> dict:
    """Make every run of the sweep (default ``SweepSettings()``) that the store (default ``STORE``) lacks;
    returns the sweep (``experiments.setups.sweep.load``)."""
    return sweep.run(settings or SweepSettings(), store if store is not None else Store(STORE), workers=workers,
                     progress=progress, executor=executor)


__all__ = ["run"]
