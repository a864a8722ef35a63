"""The BSM1 protocol as the validation runs it, shared by the studies that run it outside the store
(``experiments/bsm1_validation/``, ``experiments/abac_comparison/``): from a steady state, 14 d of
the official dry file, then the 14-day weather file, evaluated over its days 7-14; each 14-day
simulation starts at t = 0 d (so an official-noise run reads the noise file from its start)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from plant.bsm1.evaluation import evaluate
from plant.inputs.influent import read_influent
from plant.simulation.contract import FixedOperation
from plant.simulation.loop import simulate


def dry_run(sim, operation, x_ss, data_dir: Path) -> np.ndarray:
    """The system state after 14 d of the dry file from ``x_ss`` (the start of every weather's run)."""
    return simulate(sim, FixedOperation(operation), read_influent(data_dir / "dryinfluent.ascii"), x_ss).final_state


def run_dynamic(sim, operation, x_ss, data_dir: Path, weather: str, x_dry: np.ndarray | None = None):
    """Steady state -> 14 d dry -> 14 d of ``weather``; returns (evaluation over the weather file's days
    7-14, result). Both simulations start at t = 0 d. ``x_dry``: the state after the dry run, if made."""
    if x_dry is None:
        x_dry = dry_run(sim, operation, x_ss, data_dir)
    res = simulate(sim, FixedOperation(operation), read_influent(data_dir / f"{weather}influent.ascii"), x_dry)
    return evaluate(sim, res, 7.0, 14.0), res


__all__ = ["dry_run", "run_dynamic"]
