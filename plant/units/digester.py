"""The BSM2 digester run on its own: integration of the ADM1 DAE and its steady state.

``digester_steady_state`` integrates the DAE of ``plant.units.adm1`` with IDAS from a working digester's state
(``start_state``) over many retention times, then solves ``ode = 0, alg = 0`` by Newton from there:
the integration brings the state into the basin of the working (methanogenic) steady state, the
Newton step removes the integration's last error. A digester that leaves the positive orthant or a
solver that fails raises ``DigesterSolverError`` with the time and the state, never NaN.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from plant.units.adm1 import ALGEBRAIC, DIFFERENTIAL, GAS, INFLOW, LIQUID, OUTPUTS, DigesterModel

# A state below this [kg COD/m3, kmol/m3] has left the positive orthant; above it, it is zero with
# round-off (S_cat of an inflow without cations settles at +-1e-26).
NEGATIVE_TOL = 1e-10


class DigesterSolverError(RuntimeError):
    """The digester's integration or steady-state solve failed (the message names time and state)."""


@dataclass(frozen=True)
class DigesterState:
    """A digester's state and what follows from it.

    Attributes:
        x: The differential states, ``plant.units.adm1.DIFFERENTIAL`` order.
        z: The algebraic states (pH [-], ln S_h2 [ln(kg COD/m3)]).
        liquid: The effluent concentrations in ``plant.units.adm1.LIQUID`` order (kg COD/m3, kmol/m3).
        outputs: ``plant.units.adm1.OUTPUTS`` by name (ions kmol/m3, pressures bar, q_gas m3/d).
    """

    x: np.ndarray
    z: np.ndarray
    liquid: dict
    outputs: dict


def inflow_vector(inflow: dict) -> np.ndarray:
    """The DAE's inflow vector from {name: value} of every ``plant.units.adm1.INFLOW`` field."""
    missing = [n for n in INFLOW if n not in inflow]
    if missing:
        raise ValueError(f"digester inflow: missing field(s) {', '.join(missing)}; expected every one of "
                         f"{', '.join(INFLOW)} (kg COD/m3, kmol/m3, Q m3/d)")
    vec = np.array([float(inflow[n]) for n in INFLOW])
    bad = [n for n, v in zip(INFLOW, vec, strict=True) if not np.isfinite(v) or v < 0]
    if bad:
        raise ValueError(f"digester inflow: field(s) {', '.join(bad)} must be finite and >= 0")
    if vec[-1] <= 0:
        raise ValueError("digester inflow: Q must be > 0 m3/d")
    return vec


def start_state(inflow: dict) -> tuple[np.ndarray, np.ndarray]:
    """A working digester's state to start from: the inflow's inert and ionic content, small
    substrate pools, an established biomass of every group and a methane-rich headspace."""
    start = {n: 0.01 for n in LIQUID}
    start.update({n: 0.5 for n in ("X_su", "X_aa", "X_fa", "X_c4", "X_pro", "X_ac", "X_h2")})
    start.update(S_IC=0.1, S_IN=0.1, S_ch4=0.05, X_I=float(inflow["X_I"]), S_I=float(inflow["S_I"]),
                 S_cat=float(inflow["S_cat"]), S_an=float(inflow["S_an"]))
    gas = {"S_gas_h2": 1e-5, "S_gas_ch4": 1.6, "S_gas_co2": 0.014}
    x0 = np.array([start[n] if n not in GAS else gas[n] for n in DIFFERENTIAL])
    z0 = np.array([7.0, np.log(2.5e-7)])
    return x0, z0


def _state(model: DigesterModel, x, z) -> DigesterState:
    liquid, out = model.outputs(x, z)
    liquid, out = np.asarray(liquid).ravel(), np.asarray(out).ravel()
    liquid = np.where((liquid < 0) & (liquid > -NEGATIVE_TOL), 0.0, liquid)  # round-off below zero
    return DigesterState(x=np.asarray(x, float).ravel(), z=np.asarray(z, float).ravel(),
                         liquid=dict(zip(LIQUID, liquid.tolist(), strict=True)),
                         outputs=dict(zip(OUTPUTS, out.tolist(), strict=True)))


def _describe(x, z) -> str:
    named = dict(zip(DIFFERENTIAL + ALGEBRAIC, np.concatenate([np.ravel(x), np.ravel(z)]).tolist(),
                     strict=True))
    return ", ".join(f"{k}={v:.6g}" for k, v in named.items())


def digester_steady_state(model: DigesterModel, inflow: dict, *, days: float = 400.0,
                 x0=None, z0=None) -> DigesterState:
    """The digester's steady state under a constant ``inflow`` ({``INFLOW`` name: value}), after
    ``days`` [d] of integration from ``x0, z0`` (default ``start_state``); ``days=0``: Newton from there."""
    u = inflow_vector(inflow)
    if x0 is None or z0 is None:
        x0, z0 = start_state(inflow)
    xs, zs, us = (ca.SX.sym(n, k) for n, k in (("x", len(DIFFERENTIAL)), ("z", len(ALGEBRAIC)),
                                              ("u", len(INFLOW))))
    if days > 0:
        ode, alg = model.dae(xs, zs, us)
        integ = ca.integrator("digester", "idas", {"x": xs, "z": zs, "p": us, "ode": ode, "alg": alg},
                              0.0, float(days), {"abstol": 1e-10, "reltol": 1e-8})
        try:
            sol = integ(x0=x0, z0=z0, p=u)
        except RuntimeError as err:
            raise DigesterSolverError(f"digester: integration over {days:g} d failed from the start state "
                                      f"({_describe(x0, z0)}): {err}") from err
        x1, z1 = np.asarray(sol["xf"]).ravel(), np.asarray(sol["zf"]).ravel()
    else:  # from a nearby steady state: Newton alone
        x1, z1 = np.asarray(x0, float).ravel(), np.asarray(z0, float).ravel()
    w = ca.SX.sym("w", len(DIFFERENTIAL) + len(ALGEBRAIC))
    nx = len(DIFFERENTIAL)
    res = ca.vertcat(*model.dae(w[:nx], w[nx:], u))
    newton = ca.rootfinder("digester_ss", "newton", ca.Function("res", [w], [res]),
                           {"abstol": 1e-13, "max_iter": 50})
    try:
        w1 = np.asarray(newton(np.concatenate([x1, z1]))).ravel()
    except RuntimeError as err:
        raise DigesterSolverError(f"digester: the steady-state Newton solve failed after {days:g} d "
                                  f"at ({_describe(x1, z1)}): {err}") from err
    if not np.all(np.isfinite(w1)) or np.any(w1[:nx] < -NEGATIVE_TOL):
        raise DigesterSolverError("digester: the steady state left the positive orthant: "
                                  f"{_describe(w1[:nx], w1[nx:])}")
    return _state(model, w1[:nx], w1[nx:])
