"""Making the ablation's runs (``run``) and reading each cell back (``load_cells``)."""
from __future__ import annotations

import json
import time
from pathlib import Path

from ..core.errors import MissingRunError
from ..core.parallel import run_all
from ..core.store import Store
from ..setups.itpi import load_study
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
    """{cell name: the cell's loaded study (``experiments.setups.itpi.load_study``)}, every seed of the
    settings; a run missing or not trusted is a ``MissingRunError`` naming the cell and the runs."""
    out = {}
    for c in settings.cells:
        try:
            out[c.name] = load_study(settings.study(c), store, command="python -m experiments.itpi_ablation")
        except MissingRunError as exc:
            raise MissingRunError(f"itpi_ablation, cell {c.name}: {exc}") from None
    return out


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
