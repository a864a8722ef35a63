"""Steady state of the integrated BSM1 system for a constant influent."""
from __future__ import annotations

import casadi as ca
import numpy as np

from plant.bsm1.layout import N_PLANT_STATES
from plant.bsm1.simulator import Simulator
from plant.bsm1.system import N_SYSTEM_STATES
from plant.errors import PlantError
from plant.inputs.influent import MAX_CONCENTRATION_G_M3, MAX_FLOW_M3_D
from plant.instrumentation.operation import DO_TANKS, OP, Operation
from plant.units.components import INFLUENT_FIELDS, N_INFLUENT


def check_influent_row(d: np.ndarray, what: str) -> None:
    """Refuse, naming ``what``, an influent row (13 concentrations [g/m3], Q [m3/d]) outside what a plant can
    take: not finite, negative, a flow of zero or above ``MAX_FLOW_M3_D``, a concentration above
    ``MAX_CONCENTRATION_G_M3`` (a unit error, most likely); the steady state of such an input does not exist."""
    if d.size != N_INFLUENT:
        raise ValueError(f"{what} has {d.size} values; expected {N_INFLUENT} ({', '.join(INFLUENT_FIELDS)})")
    for name, v in zip(INFLUENT_FIELDS, d, strict=True):
        top = MAX_FLOW_M3_D if name == "Q" else MAX_CONCENTRATION_G_M3
        if not (np.isfinite(v) and 0 <= v <= top) or (name == "Q" and v == 0):
            unit = "m3/d" if name == "Q" else "g/m3"
            raise ValueError(f"{what}: {name} = {v:g} {unit} is not a plausible influent (expected "
                             f"{'> 0' if name == 'Q' else '>= 0'} and at most {top:g} {unit}; a unit error?)")


def steady_state(sim: Simulator, operation: Operation, influent_row, *, x0=None,
                 t_integrate_d: float = 200.0, tol: float = 1e-9) -> np.ndarray:
    """Steady state (plant, loop integrals, sensor and actuator states) for constant influent and
    operation, without noise.

    Integrates ``t_integrate_d`` days from ``x0`` (default: a rough BSM1-sized guess), then polishes
    with Newton's method on the right-hand side. The integrals of loops that are off keep their
    value (the ammonium cascade's too). Raises PlantError if Newton does not reach ``tol`` (max |dx/dt|, units/d).
    """
    d = np.asarray(influent_row, float).ravel()
    check_influent_row(d, "steady_state: the influent")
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
