"""Making the study's runs (``run``); ``load_study`` (the shared ``experiments.setups.itpi``) reads them back."""
from __future__ import annotations

from ..core.errors import MissingRunError
from ..core.parallel import run_all
from ..core.store import Store
from ..setups.itpi import ITPIStudySettings, load_study


def run(settings: ITPIStudySettings, store: Store, *, workers: int | None = None, progress: bool = True,
        executor=None) -> dict:
    """Make every (arm, seed) run the store does not hold yet; returns {RunSettings: stored path}."""
    runs = settings.all_runs()
    return run_all(store, runs, workers=workers, executor=executor, progress=progress,
                   label=f"instruction_time ({len(runs)} runs)")


__all__ = ["run", "load_study", "MissingRunError"]
