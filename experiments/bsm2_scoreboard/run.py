"""Running the BSM2 scoreboard: each row's 609-day run made where the store lacks it, one after
another (each run is one process's integration), with a progress bar over the simulated days."""
from __future__ import annotations

from ..core.progress import Progress
from ..core.store import Store
from ..setups.bsm2 import load_or_run, load_stored
from .settings import BSM2ScoreboardSettings


def run(settings: BSM2ScoreboardSettings, store: Store, progress: bool = True) -> None:
    """Make every row's run the store lacks."""
    todo = [r for r in settings.rows if load_stored(settings.run(r), store) is None]
    if not todo:
        return
    days = int(round(settings.days))
    bar = Progress(float(days * len(todo)), f"bsm2_scoreboard: {len(todo)} rows of {days} d", progress)
    for i, row in enumerate(todo):
        load_or_run(settings.run(row), store, progress=lambda done, total, i=i: bar.report(None, i * days + done))
    bar.close()


__all__ = ["run"]
