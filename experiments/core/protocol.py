"""The BSM1 protocol as the validation runs it, shared by the studies that run it outside the store
(``experiments/bsm1_validation.py``, ``experiments/abac_comparison.py``): from a steady state, 14 d of
the official dry file, then the 14-day weather file, evaluated over its days 7-14."""
from __future__ import annotations

from pathlib import Path

from plant.control import FixedOperation
from plant.influent import Influent, read_influent
from plant.simulate import evaluate, simulate


def run_dynamic(sim, operation, x_ss, data_dir: Path, weather: str, noise_seed: int | None = None):
    """Steady state -> 14 d dry -> 14 d of ``weather``; returns (evaluation over the weather file's days
    7-14, result). With ``noise_seed`` one noise sequence runs over both files: the weather file follows
    the dry one in time (days 14-28)."""
    controller = FixedOperation(operation)
    seed = 0 if noise_seed is None else noise_seed
    dry = read_influent(data_dir / "dryinfluent.ascii")
    pre = simulate(sim, controller, dry, x_ss, noise_seed=seed)
    test = read_influent(data_dir / f"{weather}influent.ascii")
    shift = 0.0 if noise_seed is None else 14.0
    if shift:
        test = Influent(test.t_d + shift, test.data, test.weather, test.source, test.meta)
    res = simulate(sim, controller, test, pre.final_state, noise_seed=seed)
    return evaluate(sim, res, 7.0 + shift, 14.0 + shift), res


__all__ = ["run_dynamic"]
