"""How stiff the integrated system is, and how far a fixed-step method's steps are from instability.

An explicit method's step h is stable for the mode lambda of the system's Jacobian where its stability
function satisfies |R(h lambda)| <= 1. The plant's stiffest mode is the oxygen uptake of the anoxic
tanks (S_O near 0 with the heterotrophs' and autotrophs' uptake at its steepest): |lambda| of about
12,000 1/d, 120-130 per 15-min interval. For the classical RK4, |R(z)| = 1 on the negative real axis at
z = -2.785 (``RK4_REAL_LIMIT``), so a 15-min interval needs at least 48 steps; ``FixedStep``'s default of
90 steps keeps h |lambda| at about half that limit. ``step_stability`` measures both on given states
(``python -m experiments.benchmark --stability`` over the BSM1 protocol's runs).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from plant.bsm1.simulator import Simulator
from plant.instrumentation.operation import N_OPERATION

RK4_REAL_LIMIT = 2.785
"""Where the classical RK4's stability function reaches |R(z)| = 1 on the negative real axis (-)."""


def rk4_stability(z: np.ndarray) -> np.ndarray:
    """|R(z)| of the classical RK4, R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24."""
    z = np.asarray(z, complex)
    return np.abs(1 + z + z ** 2 / 2 + z ** 3 / 6 + z ** 4 / 24)


def jacobian_function(sim: Simulator) -> ca.Function:
    """(xs, op, d) -> the Jacobian of the noise-free right-hand side with respect to the system state [1/d]."""
    xs, op = ca.SX.sym("xs", sim.n_states), ca.SX.sym("op", N_OPERATION)
    d = ca.SX.sym("d", sim.f.size1_in(2))
    return ca.Function("bsm1_jacobian", [xs, op, d], [ca.jacobian(sim.f(xs, op, d), xs)], ["xs", "op", "d"], ["J"])


def step_stability(sim: Simulator, states, operations, influent, dt_d: float, steps) -> dict:
    """Over the rows of ``states``, ``operations`` and ``influent`` (each (n, size)): the largest |lambda dt|
    [-] of the Jacobian's decaying modes (Re lambda < 0) over an interval of ``dt_d`` [d], and for each step
    count of ``steps`` the largest |R(h lambda)| of RK4 with h = dt / steps (<= 1: stable)."""
    jac = jacobian_function(sim)
    worst, growth = 0.0, dict.fromkeys(steps, 0.0)
    for x, op, d in zip(np.atleast_2d(states), np.atleast_2d(operations), np.atleast_2d(influent), strict=True):
        lam = np.linalg.eigvals(np.asarray(jac(x, op, d)) * dt_d)
        lam = lam[lam.real < 0]
        if lam.size:
            worst = max(worst, float(np.max(np.abs(lam))))
            for n in steps:
                growth[n] = max(growth[n], float(np.max(rk4_stability(lam / n))))
    return {"max_abs_lambda_dt": worst, "max_rk4_growth": growth}


__all__ = ["RK4_REAL_LIMIT", "rk4_stability", "jacobian_function", "step_stability"]
