"""Steady state of the integrated BSM1 system for a constant influent."""
from __future__ import annotations

import casadi as ca
import numpy as np

from plant.bsm1.layout import N_PLANT_STATES
from plant.bsm1.simulator import Simulator
from plant.bsm1.system import N_SYSTEM_STATES
from plant.errors import PlantError
from plant.instrumentation.operation import DO_TANKS, OP, Operation


def steady_state(sim: Simulator, operation: Operation, influent_row, *, x0=None,
                 t_integrate_d: float = 200.0, tol: float = 1e-9) -> np.ndarray:
    """Steady state (plant, loop integrals, sensor and actuator states) for constant influent and
    operation, without noise.

    Integrates ``t_integrate_d`` days from ``x0`` (default: a rough BSM1-sized guess), then polishes
    with Newton's method on the right-hand side. The integrals of loops that are off keep their
    value (the ammonium cascade's too). Raises PlantError if Newton does not reach ``tol`` (max |dx/dt|, units/d).
    """
    d = np.asarray(influent_row, float).ravel()
    op = operation.vector()
    x = sim.initial_guess() if x0 is None else np.asarray(x0, float).copy()
    n_chunks = max(1, int(np.ceil(t_integrate_d / 50.0)))
    for i in range(n_chunks):
        x = sim.settle(x, op, d, t_integrate_d / n_chunks, t_d=i * t_integrate_d / n_chunks)
    loop_on = [op[OP[f"DO{t}_loop_on"]] for t in DO_TANKS] + [op[OP["NO2_loop_on"]]]  # loop-state order
    xs = ca.SX.sym("xs", sim.n_states)
    res = sim.f(xs, op, d)
    # Loops that are off have a zero integral derivative: pin their integral instead.
    pinned = [res[N_PLANT_STATES + j] if loop_on[j] else xs[N_PLANT_STATES + j] - x[N_PLANT_STATES + j]
              for j in range(4)]
    rest = res[N_SYSTEM_STATES:]
    if sim.has_nh4_cascade and not op[OP["NH5_loop_on"]]:  # the ammonium cascade's integral is the last state
        rest = ca.vertcat(res[N_SYSTEM_STATES:sim.n_states - 1], xs[sim.n_states - 1] - x[sim.n_states - 1])
    g = ca.Function("ss_residual", [xs], [ca.vertcat(res[:N_PLANT_STATES], *pinned, rest)])
    newton = ca.rootfinder("ss_newton", "newton", g, {"abstol": tol, "max_iter": 50,
                                                       "error_on_fail": False})
    xr = np.asarray(newton(x)).ravel()
    resid = np.abs(np.asarray(g(xr)).ravel()).max()
    if not np.all(np.isfinite(xr)) or resid > tol * 10:
        raise PlantError(f"steady state not found: max |dx/dt| = {resid:.3g} after Newton", t_integrate_d, x)
    return xr
