"""The BSM2 mode: the wall and CPU time of the BSM2 open loop over the dynamic influent (609 days by
default) from the steady state of the constant influent, pinned to one core (the plant alone, as the
validation's open-loop unit runs it)."""
from __future__ import annotations

import time

import numpy as np

from plant.bsm2.influent import CONSTANT, DYNAMIC, read_bsm2_influent
from plant.bsm2.simulation import integrate
from plant.bsm2.steady_state import plant_steady_state, state_of
from plant.bsm2.system import build_bsm2_model


def run_bsm2(days: float = 609.0) -> dict:
    """{'days', 'wall_s', 'cpu_s', 'days_per_s'} of one open-loop run (the steady state included)."""
    wall, cpu = time.perf_counter(), time.process_time()
    x0, z0 = state_of(plant_steady_state(read_bsm2_influent(CONSTANT).row(0)))
    dyn = read_bsm2_influent(DYNAMIC)
    n = int(round(days * 96)) + 1
    rows = np.column_stack([dyn.influent.data[:n, :13], dyn.influent.data[:n, 13], dyn.T_C[:n]])
    integrate(build_bsm2_model(), rows, dyn.influent.t_d[:n], x0, z0)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return {"days": days, "wall_s": wall, "cpu_s": cpu, "days_per_s": days / wall}


__all__ = ["run_bsm2"]
