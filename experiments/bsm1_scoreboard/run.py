"""Making the scoreboard into the store: the ITPI training (where an ITPI row asks for it), each row's
dry run, then its weather runs (the NMPC rows first). A failed run fails its row alone: the other
rows complete, and the failures (row, weather, message, simulated time) are written beside the runs
(``failures_path``) for the report to list; a rerun makes only what is not stored."""
from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

from plant.infrastructure.files import atomic_write_text
from plant.inputs.influent import STEPS_PER_DAY

from ..core.errors import MissingRunError, RunsFailed
from ..core.parallel import run_all
from ..core.paths import ITPI_STORE
from ..core.progress import step_weight
from ..core.runs import RunSettings
from ..core.store import Store, settings_key
from .settings import ScoreboardSettings


def failures_path(settings: ScoreboardSettings, store: Store):
    """Where the failures of the last ``run`` of ``settings`` are recorded (JSON, beside the runs)."""
    return store.root / f"scoreboard-failures-{settings_key(settings)}.json"


def borrow(store: Store, rs: RunSettings, source=ITPI_STORE) -> bool:
    """Copy the stored run ``rs`` from the store folder ``source`` (default the ITPI family's, where the
    main job keeps the ``paper`` training) into ``store`` where only ``source`` holds it; the copy is
    checked on loading like any stored run (its settings compared). Returns whether it copied."""
    found = sorted(Path(source).glob(f"*-{settings_key(rs)}.npz")) if Path(source).is_dir() else []
    if store.has(rs) or not found:
        return False
    store.root.mkdir(parents=True, exist_ok=True)
    for s in (found[0], found[0].with_suffix(".json")):
        if s.is_file():
            shutil.copyfile(s, store.path(rs).with_suffix(s.suffix))
    return store.has(rs)


def _record(failures: dict, exc: RunsFailed, which: dict) -> None:
    for f in exc.failures:
        for key, rs in which.items():
            if (rs.label or "run") == f.label:
                failures[key] = {"message": str(f), "t_d": None if math.isnan(f.t_d) else float(f.t_d)}


def _dry_phase(store, dry: dict, extra: list, label: str, kw: dict) -> tuple:
    """Run ``extra`` (trainings) and the ``dry`` runs {(row, seed): RunSettings}; returns the failed dry
    runs {(row, seed): {"message", "t_d"}} and the message of a failed training (or None)."""
    batch = extra + sorted(dry.values(), key=lambda rs: -step_weight(rs))
    got: dict = {}
    try:
        run_all(store, batch, weights={rs: step_weight(rs) for rs in batch},
                label=f"bsm1_scoreboard: {label} ({len(batch)})", **kw)
    except RunsFailed as exc:
        _record(got, exc, dry)
        labels = {rs.label or "run" for rs in extra}
        trained = [str(f) for f in exc.failures if f.label in labels]
        return got, (trained[0] if trained else None)
    return got, None


def run(settings: ScoreboardSettings, store: Store, *, workers: int | None = None, progress: bool = True,
        executor=None) -> dict:
    """Make every run of the scoreboard the store lacks; returns the failures
    {"row/weather/seed": {"message", "t_d"}} (also written to ``failures_path``), {} when all ran."""
    failures: dict = {}
    kw = dict(workers=workers, executor=executor, progress=progress)
    trained = [r for r in settings.rows if r.trained]
    # first the runs that need nothing (the ITPI training beside the dry runs that do not build on it),
    # then the dry runs of the trained rows
    first = {(r.name, s): settings.dry_run(r, s) for r in settings.rows if not r.trained for s in settings.seeds}
    then = {(r.name, s): settings.dry_run(r, s) for r in trained for s in settings.seeds}
    training = []
    if trained:
        from .settings import itpi_training_run
        borrow(store, itpi_training_run())
        training = [itpi_training_run()]
    what = "dry runs and the ITPI training" if training else "dry runs"
    got, training_failed = _dry_phase(store, first, training, what, kw)
    if training_failed:
        for (row, s) in then:
            for w in settings.weathers:
                failures[f"{row}/{w}/{s}"] = {"message": "the ITPI training failed: " + training_failed, "t_d": None}
        then = {}
    if then:
        got.update(_dry_phase(store, then, [], "dry runs of the trained rows", kw)[0])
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
