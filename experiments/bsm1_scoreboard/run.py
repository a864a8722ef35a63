"""Making the scoreboard into the store: the ITPI training (where an ITPI row asks for it), each row's
dry run, then its weather runs (the NMPC rows first). A failed run fails its row alone: the other
rows complete, and the failures (row, weather, message, simulated time) are written beside the runs
(``failures_path``) for the report to list; a rerun makes only what is not stored."""
from __future__ import annotations

import json
import math

from plant.files import atomic_write_text
from plant.influent import STEPS_PER_DAY

from ..core.parallel import RunsFailed, run_all
from ..core.runs import RunSettings
from ..core.store import Store, settings_key
from .settings import ScoreboardSettings

NMPC_STEP_WEIGHT = 500.0
"""Rough cost of one NMPC decision in plant steps, for the ETA only."""


class MissingRunError(FileNotFoundError):
    """A run the report needs is not in the store (and is not a recorded failure)."""


def failures_path(settings: ScoreboardSettings, store: Store):
    """Where the failures of the last ``run`` of ``settings`` are recorded (JSON, beside the runs)."""
    return store.root / f"scoreboard-failures-{settings_key(settings)}.json"


def step_weight(rs: RunSettings) -> float:
    return NMPC_STEP_WEIGHT / rs.decision_every if rs.controller.name == "nmpc" else 1.0


def _record(failures: dict, exc: RunsFailed, which: dict) -> None:
    for f in exc.failures:
        for key, rs in which.items():
            if (rs.label or "run") == f.label:
                failures[key] = {"message": str(f), "t_d": None if math.isnan(f.t_d) else float(f.t_d)}


def run(settings: ScoreboardSettings, store: Store, *, workers: int | None = None, progress: bool = True,
        executor=None) -> dict:
    """Make every run of the scoreboard the store lacks; returns the failures
    {"row/weather/seed": {"message", "t_d"}} (also written to ``failures_path``), {} when all ran."""
    failures: dict = {}
    kw = dict(workers=workers, executor=executor, progress=progress)
    trained = [r for r in settings.rows if r.trained]
    if trained:
        from .settings import itpi_training_run
        try:
            run_all(store, [itpi_training_run()], label="bsm1_scoreboard: the ITPI training (paper preset)", **kw)
        except RunsFailed as exc:
            for r in trained:
                for w in settings.weathers:
                    for s in settings.seeds:
                        failures[f"{r.name}/{w}/{s}"] = {"message": str(exc.failures[0]), "t_d": None}
    dry = {(r.name, s): settings.dry_run(r, s) for r in settings.rows for s in settings.seeds
           if not any(k.startswith(f"{r.name}/") for k in failures)}
    try:
        run_all(store, sorted(dry.values(), key=lambda rs: -step_weight(rs)), weights={rs: step_weight(rs) for rs in
                dry.values()}, label=f"bsm1_scoreboard: dry runs ({len(dry)})", **kw)
    except RunsFailed as exc:
        got: dict = {}
        _record(got, exc, dry)
        for (row, s), info in got.items():
            for w in settings.weathers:
                failures[f"{row}/{w}/{s}"] = dict(info, message="the dry run failed: " + info["message"])
    weather = {f"{r}/{w}/{s}": rs for (r, w, s), rs in settings.runs().items() if f"{r}/{w}/{s}" not in failures}
    order = sorted(weather.values(), key=lambda rs: -step_weight(rs))
    try:
        run_all(store, order, weights={rs: step_weight(rs) for rs in order},
                label=f"bsm1_scoreboard: weather runs ({len(order)})", **kw)
    except RunsFailed as exc:
        _record(failures, exc, weather)
    store.root.mkdir(parents=True, exist_ok=True)
    atomic_write_text(failures_path(settings, store), json.dumps(failures, indent=1))
    return failures


def expected_steps(settings: ScoreboardSettings) -> float:
    """Weighted plant steps of the whole scoreboard (an NMPC decision ~ ``NMPC_STEP_WEIGHT`` steps)."""
    runs = settings.dry_runs() + list(settings.runs().values())
    return sum(rs.days * STEPS_PER_DAY * step_weight(rs) for rs in runs)


__all__ = ["run", "failures_path", "MissingRunError", "expected_steps"]
