"""The ITPI study: instruction times 0/30/90/180/270/365 days and the operator, two simulated years.

    python -m experiments.instruction_time [--days 730] [--seeds 5] [--workers N]

Every (setting, seed) run is cached as ``reports/data/instruction_time/seed<S>_<setting>.npz``;
a rerun skips finished runs (a corrupted or mismatching cache file is recomputed), so the
experiment can be interrupted and resumed. Runs go in parallel on the available cores.
Status: the runs and their cache work; the figures and the PDF report are still to be written.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CACHE_DIR = ROOT / "reports" / "data" / "instruction_time"
INSTRUCTION_DAYS = (0, 30, 90, 180, 270, 365)
SETTINGS = tuple(f"itpi_{d}d" for d in INSTRUCTION_DAYS) + ("operator",)
CACHE_VERSION = 1


def validate(days: int, instruction_days=INSTRUCTION_DAYS, seeds=5) -> None:
    if not (isinstance(days, int) and days >= 1):
        raise ValueError(f"instruction_time: days must be an integer >= 1, got {days!r}")
    if not (isinstance(seeds, int) and seeds >= 1):
        raise ValueError(f"instruction_time: seeds must be an integer >= 1, got {seeds!r}")
    for d in instruction_days:
        if d < 0:
            raise ValueError(f"instruction_time: instruction time {d} d is negative")
        if d > days:
            raise ValueError(f"instruction_time: instruction time {d} d is longer than the run ({days} d)")


def make_controller(setting: str):
    from controllers.itpi import ITPIAgent, ITPISettings
    from controllers.operator import Operator
    if setting == "operator":
        return Operator()
    if setting.startswith("itpi_") and setting.endswith("d"):
        return ITPIAgent(ITPISettings(instruction_time_d=float(setting[5:-1])))
    raise ValueError(f"instruction_time: unknown setting {setting!r}; expected one of {SETTINGS}")


def cache_path(cache_dir: Path, setting: str, seed: int) -> Path:
    return Path(cache_dir) / f"seed{seed}_{setting}.npz"


def _run_meta(setting, seed, days):
    return {"version": CACHE_VERSION, "setting": setting, "seed": seed, "days": days}


def load_run(path: Path, setting: str, seed: int, days: int) -> dict | None:
    """The cached run, or None if missing, unreadable or made with other settings."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            if any(meta.get(k) != v for k, v in _run_meta(setting, seed, days).items()):
                return None
            data = {k: z[k] for k in z.files if k != "meta"}
    except (OSError, KeyError, ValueError, EOFError):
        return None
    n = days * 96
    if data.get("cost_EUR") is None or data["cost_EUR"].shape != (n,) or not np.all(np.isfinite(data["cost_EUR"])):
        return None
    data["meta"] = meta
    return data


def run_one(setting: str, seed: int, days: int, cache_dir: Path = CACHE_DIR) -> Path:
    """Simulate one setting for one seed and cache it; returns the cache path."""
    from plant.components import reactor_index
    from plant.cost import StepCost
    from plant.simulate import evaluate, simulate
    from plant.steady_state import steady_state
    from plant.system import DEFAULT_CLOSED_LOOP, Simulator
    from plant.weather import weather_influent

    sim = Simulator()
    influent = weather_influent(days, seed=seed)
    x0 = steady_state(sim, DEFAULT_CLOSED_LOOP.with_do_setpoint(1.2), influent.data[:96 * 7].mean(axis=0))
    step_cost = StepCost()
    costs = []

    def summary(sim_, x_prev, x_next, op, d0, d1, dt):
        out = step_cost(sim_, x_prev, x_next, op, d0, d1, dt)
        costs.append([out[k] for k in StepCost.TERMS])
        return out

    res = simulate(sim, make_controller(setting), influent, x0, step_summary=summary, seed=seed)
    c = np.asarray(costs)
    ev = evaluate(sim, res, res.t_d[0], res.t_d[-1])
    path = cache_path(cache_dir, setting, seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = dict(_run_meta(setting, seed, days),
                summary={"EQI_kgPU_d": ev["EQI_kgPU_d"], "OCI": ev["OCI"],
                         "violations_percent": {k: v["percent_of_time"] for k, v in ev["violations"].items()}})
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(
        tmp, meta=np.array(json.dumps(meta)), cost_EUR=c[:, 3], energy_EUR=c[:, 0],
        sludge_EUR=c[:, 1], fines_EUR=c[:, 2], DO_setpoint=res.operations[:-1, 10],
        S_NH5=res.states[:-1, reactor_index(5, "S_NH")], S_O5=res.states[:-1, reactor_index(5, "S_O")],
        weather=np.array([{"dry": 0, "rain": 1, "storm": 2}[w] for w in res.weather[:-1]], dtype=np.int8))
    tmp.replace(path)
    return path


def _workers(requested: int | None, n_jobs: int) -> int:
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    n = min(requested or cores, n_jobs)
    if n <= 1 and n_jobs > 1 and requested is None:
        warnings.warn("one core available: the runs go one after another", RuntimeWarning)
    return max(1, n)


def run(days: int = 730, seeds: int = 5, settings=SETTINGS, cache_dir: Path = CACHE_DIR,
        workers: int | None = None, progress: bool = True) -> dict:
    """Run every (setting, seed) not yet cached; returns {(setting, seed): cache path}."""
    validate(days, [int(s[5:-1]) for s in settings if s.startswith("itpi_")], seeds)
    jobs = [(s, seed) for seed in range(seeds) for s in settings]
    done = {j: cache_path(cache_dir, *j) for j in jobs if load_run(cache_path(cache_dir, *j), j[0], j[1], days)}
    todo = [j for j in jobs if j not in done]
    t0 = time.perf_counter()

    def report(k):
        if progress:
            el = time.perf_counter() - t0
            eta = el / k * (len(todo) - k) if k else float("nan")
            sys.stderr.write(f"\rinstruction_time: {k}/{len(todo)} runs done ({len(done) - k} cached), "
                             f"elapsed {el:5.0f} s, ETA {eta:5.0f} s")
            sys.stderr.flush()

    n = _workers(workers, len(todo))
    finished = 0
    report(0)
    if n == 1:
        for j in todo:
            done[j] = run_one(*j, days, cache_dir)
            finished += 1
            report(finished)
    else:
        with ProcessPoolExecutor(max_workers=n) as pool:
            futures = {pool.submit(run_one, *j, days, cache_dir): j for j in todo}
            for f in as_completed(futures):
                done[futures[f]] = f.result()
                finished += 1
                report(finished)
    if progress:
        sys.stderr.write("\n")
    return done


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--days", type=int, default=730, help="simulated days per run (default 730)")
    ap.add_argument("--seeds", type=int, default=5, help="number of seeds (default 5)")
    ap.add_argument("--workers", type=int, default=None, help="parallel processes (default: cores)")
    args = ap.parse_args(argv)
    done = run(args.days, args.seeds, workers=args.workers)
    print(f"{len(done)} runs cached under {CACHE_DIR.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
