"""Making the study's runs (``run``) and reading them back from the store (``load_study``)."""
from __future__ import annotations

import numpy as np

from plant.builtin_influent import WEATHER_TYPES

from ..parallel import run_all
from ..store import Store
from .settings import StudySettings

WEATHER_CODE = {w: i for i, w in enumerate(WEATHER_TYPES)}  # dry 0, rain 1, storm 2 in the arrays


def run(settings: StudySettings, store: Store, *, workers: int | None = None, progress: bool = True,
        executor=None) -> dict:
    """Make every (arm, seed) run the store does not hold yet; returns {RunSettings: stored path}."""
    runs = settings.all_runs()
    return run_all(store, runs, workers=workers, executor=executor, progress=progress,
                   label=f"instruction_time ({len(runs)} runs)")


class MissingRunError(FileNotFoundError):
    """A run the report needs is not in the store."""


def load_study(settings: StudySettings, store: Store, seeds=None) -> dict:
    """{arm: {series: array (n_seeds, n_steps), 'summary': [per-seed evaluation], 'run_settings': [...]}}
    read from the store (only runs made with exactly these settings)."""
    seeds = list(range(settings.seeds)) if seeds is None else list(seeds)
    study = {}
    for arm in settings.arm_names:
        runs = []
        for seed in seeds:
            rs = settings.run_settings(arm, seed)
            res = store.load(rs)
            if res is None:
                raise MissingRunError(
                    f"instruction_time: the store {store.root} holds no run of arm {arm!r}, seed {seed} with these "
                    "settings; make it with python -m experiments.instruction_time (same options, without --plot-only)")
            runs.append(res)
        d = {k: np.stack([r.steps[k] for r in runs]) for k in ("cost_EUR", "energy_EUR", "sludge_EUR", "fines_EUR")}
        d["DO_setpoint"] = np.stack([r.trace("DO5_setpoint_g_m3")[:-1] for r in runs])
        d["S_NH5"] = np.stack([r.trace("tank5.S_NH")[:-1] for r in runs])
        d["S_O5"] = np.stack([r.trace("tank5.S_O")[:-1] for r in runs])
        d["traces"] = {name: np.stack([r.trace(name)[:-1] for r in runs]) for name in settings.traces_of(arm)}
        if all("td_error_EUR" in r.infos for r in runs):
            d["td_error_EUR"] = np.stack([r.infos["td_error_EUR"] for r in runs])
        d["snapshots"] = [r.meta.get("controller_snapshots") or {} for r in runs]
        d["weather"] = np.stack([np.array([WEATHER_CODE[w] for w in r.weather[:-1]], np.int8) for r in runs])
        d["summary"] = [_summary(r.meta["evaluation"]) for r in runs]
        d["run_settings"] = [r.meta["settings"] for r in runs]
        d["controller_name"] = runs[0].meta.get("controller_name", arm)
        study[arm] = d
    return study


def stored_seeds(settings: StudySettings, store: Store) -> list[int]:
    """Seeds 0, 1, ... for which every arm is stored (stops at the first gap)."""
    seeds = []
    while len(seeds) < settings.seeds and all(store.has(settings.run_settings(a, len(seeds)))
                                              for a in settings.arm_names):
        seeds.append(len(seeds))
    return seeds


def _summary(ev: dict) -> dict:
    return {"EQI_kgPU_d": ev["EQI_kgPU_d"], "OCI": ev["OCI"],
            "violations_percent": {k: v["percent_of_time"] for k, v in ev["violations"].items()}}


__all__ = ["run", "load_study", "stored_seeds", "MissingRunError", "WEATHER_CODE"]
