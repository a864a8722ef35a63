"""Linear models of the BSM1 plant from CasADi Jacobians, as python-control ``StateSpace`` objects.

The plant is linearised in its inputs u (Q_a, Q_r, Q_w [m3/d], KLa1..5 [1/d]) with the influent
held at the operating point's sample; the local PI loops are *not* part of it (the DO-loop
analysis closes them itself). Time is in days, so frequencies are in rad/d.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import control
import numpy as np

from plant.bsm1.layout import N_LAYERS, N_PLANT_STATES, N_TANKS, reactor_index, settler_soluble_index, state_names
from plant.bsm1.model import INPUT_NAMES, N_INPUTS
from plant.bsm1.steady_state import steady_state
from plant.inputs.builtin_influent import builtin_influent
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
from plant.simulation.contract import FixedOperation
from plant.simulation.loop import simulate
from plant.units.components import N_INFLUENT, SOLUBLES

_STATE_INDEX = {n: i for i, n in enumerate(state_names())}


@dataclass(frozen=True, eq=False)
class OperatingPoint:
    """A plant state x (145), inputs u (8: m3/d and 1/d) and influent sample d (13 g/m3 + Q m3/d).

    ``equilibrium``: whether x is a steady state for (u, d) (the DC gain is meaningful only then).
    """

    name: str
    x: np.ndarray
    u: np.ndarray
    d: np.ndarray
    equilibrium: bool
    note: str = ""


_JACOBIANS: dict = {}


def soluble_state_indices() -> np.ndarray:
    """Indices of the soluble states (reactors and settler layers), in state order."""
    idx = [reactor_index(t, c) for t in range(1, N_TANKS + 1) for c in SOLUBLES]
    idx += [settler_soluble_index(j, c) for j in range(N_LAYERS) for c in SOLUBLES]
    return np.array(sorted(idx))


def _jacobian_function(model) -> ca.Function:
    key = id(model)
    if key not in _JACOBIANS:
        x = ca.SX.sym("x", N_PLANT_STATES)
        u = ca.SX.sym("u", N_INPUTS)
        d = ca.SX.sym("d", N_INFLUENT)
        f = model.rhs(x, u, d)
        _JACOBIANS[key] = (model, ca.Function("plant_jacobians", [x, u, d],
                                              [f, ca.jacobian(f, x), ca.jacobian(f, u)],
                                              ["x", "u", "d"], ["f", "A", "B"]))
    return _JACOBIANS[key][1]


def linearize(model, point: OperatingPoint, inputs=("KLa5",), outputs=("tank5.S_O",),
              states: str = "solubles") -> control.StateSpace:
    """Deviation model dx' = A dx + B du, dy = C dx at the point (time in d).

    ``states='solubles'`` (default) keeps the 105 soluble states and freezes the particulates and
    the settler TSS at the point: they move over days, the aeration loop over minutes, and the
    Takacs settler's flux minimum makes the full Jacobian non-smooth (at the BSM1 steady state
    it has a spurious unstable pair in the settler TSS that the nonlinear plant does not show).
    ``states='all'`` gives the full 145-state Jacobian.
    """
    if states not in ("solubles", "all"):
        raise ValueError(f"linearize: states must be 'solubles' or 'all', got {states!r}")
    for name in inputs:
        if name not in INPUT_NAMES:
            raise ValueError(f"linearize: unknown input {name!r}; expected one of {INPUT_NAMES}")
    for name in outputs:
        if name not in _STATE_INDEX:
            raise ValueError(f"linearize: unknown output {name!r}; expected a plant state such as 'tank5.S_O'")
    _, A, B = _jacobian_function(model)(point.x, point.u, point.d)
    A = np.asarray(A.full() if hasattr(A, "full") else A)
    B = np.asarray(B.full() if hasattr(B, "full") else B)[:, [INPUT_NAMES.index(n) for n in inputs]]
    keep = soluble_state_indices() if states == "solubles" else np.arange(N_PLANT_STATES)
    A, B = A[np.ix_(keep, keep)], B[keep]
    C = np.zeros((len(outputs), keep.size))
    for i, name in enumerate(outputs):
        where = np.nonzero(keep == _STATE_INDEX[name])[0]
        if where.size == 0:
            raise ValueError(f"linearize: output {name!r} is frozen with states='solubles'; use states='all'")
        C[i, where[0]] = 1.0
    return control.ss(A, B, C, np.zeros((len(outputs), len(inputs))),
                      inputs=list(inputs), outputs=[o.replace(".", "_") for o in outputs],
                      name=f"BSM1 at {point.name}".replace(" ", "_"))


def frozen_steady_state(model, point: OperatingPoint, u: np.ndarray, tol: float = 1e-10) -> np.ndarray:
    """The plant state whose solubles are at steady state for inputs ``u``, particulates frozen at the point.

    This is the steady state of the model ``linearize(..., states='solubles')`` linearises, so its
    finite differences give that model's DC gain.
    """
    keep = soluble_state_indices()
    z = ca.SX.sym("z", keep.size)
    x = ca.SX(point.x)
    for k, i in enumerate(keep):
        x[int(i)] = z[k]
    f = model.rhs(x, ca.DM(u), ca.DM(point.d))[keep.tolist()]
    g = ca.Function("frozen_residual", [z], [f])
    newton = ca.rootfinder("frozen_newton", "newton", g, {"abstol": tol, "max_iter": 50, "error_on_fail": False})
    zs = np.asarray(newton(point.x[keep])).ravel()
    resid = float(np.abs(np.asarray(g(zs))).max())
    if not np.isfinite(resid) or resid > 10 * tol:
        raise RuntimeError(f"frozen_steady_state at {point.name}: Newton stopped at max |dx/dt| = {resid:.3g}")
    out = point.x.copy()
    out[keep] = zs
    return out


def operating_points(sim, setpoint_g_m3: float = 1.5) -> list[OperatingPoint]:
    """Three points of the plant under the DO loop at ``setpoint_g_m3`` (tank 5) and the nitrate loop.

    - 'constant influent': the steady state on the mean of the built-in dry week;
    - 'dry low load' / 'dry high load': the plant on the second built-in dry day at the samples of
      lowest and highest KLa5 (the oxygen demand the DO loop sees), with that sample's influent.
    """
    op = DEFAULT_CLOSED_LOOP.with_do_setpoint(setpoint_g_m3)
    week = builtin_influent(["dry"] * 7)
    d_mean = week.data.mean(axis=0)
    xs = steady_state(sim, op, d_mean)
    u = sim.applied_inputs(xs, op.vector(), d_mean)[0]
    points = [OperatingPoint("constant influent", xs[:N_PLANT_STATES], u, d_mean, True,
                             f"steady state, dry-week mean influent, DO set-point {setpoint_g_m3} g/m3")]
    days = builtin_influent(["dry"] * 2)
    res = simulate(sim, FixedOperation(op), days, xs)
    k0 = len(days) // 2
    kla5 = res.trace("KLa5")[k0:-1]
    for name, k in (("dry low load", k0 + int(np.argmin(kla5))), ("dry high load", k0 + int(np.argmax(kla5)))):
        points.append(OperatingPoint(name, res.states[k, :N_PLANT_STATES], res.inputs[k], res.influent[k], False,
                                     f"dry day at t = {res.t_d[k]:.3f} d, KLa5 = {kla5[k - k0]:.0f} 1/d"))
    return points


__all__ = ["OperatingPoint", "linearize", "operating_points", "frozen_steady_state", "soluble_state_indices"]
