"""Making the ablation's runs (``run``) and reading each cell back (``load_cells``)."""
from __future__ import annotations

import json
import time
from pathlib import Path

from ..core.errors import MissingRunError
from ..core.parallel import run_all
from ..core.store import Store
from ..setups.itpi import load_study, stored_seeds
from .settings import AblationSettings


def run(settings: AblationSettings, store: Store, *, workers: int | None = None, progress: bool = True,
        executor=None) -> float:
    """Make every run of every cell the store does not hold yet; returns the wall time [s]."""
    runs = settings.all_runs()
    started = time.perf_counter()
    run_all(store, runs, workers=workers, executor=executor, progress=progress,
            label=f"itpi_ablation ({len(runs)} runs, {len(settings.cells)} cells)")
    return time.perf_counter() - started


def load_cells(settings: AblationSettings, store: Store) -> dict:
    """{cell name: the cell's loaded study (``instruction_time.run.load_study``)} for the seeds every
    cell holds."""
    seeds = min(len(stored_seeds(settings.study(c), store)) for c in settings.cells)
    missing = [c.name for c in settings.cells if not stored_seeds(settings.study(c), store)]
    if missing:
        n = sum(not store.has(rs) for rs in settings.all_runs())
        raise MissingRunError(f"itpi_ablation: the store {store.root} lacks {n} of the {len(settings.all_runs())} runs "
                              f"of these settings (no complete seed in cells {', '.join(missing)}); make them with "
                              "python -m experiments.itpi_ablation (same options, without --plot-only)")
    return {c.name: load_study(settings.study(c), store, list(range(max(seeds, 1)))) for c in settings.cells}


def compute_time_s(settings: AblationSettings, store: Store) -> dict:
    """The stored runs' own times [s]: ``wall`` (each run's wall time, which depends on what else ran on
    the machine) and ``cpu`` (its process's CPU time, None where a run did not record it)."""
    metas = [store.load(rs).meta for rs in settings.all_runs() if store.has(rs)]
    cpu = [m.get("cpu_s") for m in metas]
    return {"wall": float(sum(m.get("compute_s", 0.0) for m in metas)),
            "cpu": None if any(c is None for c in cpu) else float(sum(cpu)), "runs": len(metas)}


def write_timing(path: Path, wall_s: float, n_runs: int, workers) -> None:
    """The wall time of the last ``run`` session, for the report [s]."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"wall_s": wall_s, "runs": n_runs, "workers": workers}, indent=1) + "\n")


__all__ = ["run", "load_cells", "compute_time_s", "write_timing"]
