"""Training throughput: environment steps per second of a training of each algorithm with its tuned
settings, on one environment in this process and on ``n_envs`` environment processes (both cores).

A measured training is a real one (``train.train``) of ``days`` simulated days per environment in a
temporary store, no validation, its gradient steps from the first decision (``learning_starts`` 0, so
the rate is the training's steady pace, not its random start); its wall time includes each episode's
start (the steady state). ``python -m experiments.rl_training --throughput`` prints the table and
stores it as ``reports/data/rl_training/throughput.json``, which the benchmark's ``--rl`` mode shows.
"""
from __future__ import annotations

import dataclasses
import tempfile
import time

from .settings import TRAINING_ALGORITHMS, TrainingSettings
from .train import train
from .tune import load_hyperparams


def measure(algo: str, n_envs: int, days: int = 14, preset: str = "paper", skip_d: int = 112) -> dict:
    """{'steps_per_s', 'wall_s', 'transitions'} of one training of ``algo`` with its tuned settings over
    ``days`` (a whole number of the search's 14-day validation interval, which PPO's rollout divides)."""
    ts = TrainingSettings(algo=algo, preset=preset, days=days, episode_days=days, n_envs=n_envs,
                          checkpoint_every_d=days, episode_skip_d=skip_d, n_steps=96, **load_hyperparams(algo))
    ts = dataclasses.replace(ts, learning_starts=0)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        train(ts, tmp, processes=n_envs > 1)
        wall = time.perf_counter() - t0
    n = ts.decisions * n_envs
    return {"steps_per_s": n / wall, "wall_s": wall, "transitions": n}


def table(algos=TRAINING_ALGORITHMS, envs=(1, 2), days: int = 14) -> dict:
    """{algo: {n_envs: measure(...)}}."""
    return {a: {str(n): measure(a, n, days) for n in envs} for a in algos}


__all__ = ["measure", "table"]
