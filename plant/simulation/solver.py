"""How a plant is integrated: the settings both plants' simulators take."""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from plant.inputs.influent import SAMPLE_INTERVAL_D
from plant.instrumentation.noise import NOISE_KNOTS

SOLVER_RTOL_RANGE = (1e-12, 1e-2)
"""Relative tolerances CVODES is given (-): tighter is below double precision's reach over a run,
looser moves the BSM1 criteria by percent."""


SOLVER_ATOL_RANGE = (1e-14, 1.0)
"""Absolute tolerances (state units: g/m3, 1/d, m3/d): looser than 1 lets the small concentrations
(S_O, S_NO near 0.1 g/m3) go unresolved."""


LINEAR_SOLVERS = ("qr", "csparse", "lapacklu", "lapackqr", "mumps", "symbolicqr")
"""CasADi linear-solver plugins that take CVODES' Newton systems (nonsymmetric, sparse)."""


def rk4_step(f, x, t, h, e_start, e_end):
    """One step of the classical fourth-order Runge-Kutta method: ``x`` at ``t`` advanced by ``h``, for the
    right-hand side ``f(x, t, e)`` whose piecewise-linear input ``e`` is ``e_start`` at the step's start
    and ``e_end`` at its end (their mean at its middle). Numbers or CasADi expressions."""
    e_mid = (e_start + e_end) / 2
    k1 = f(x, t, e_start)
    k2 = f(x + h / 2 * k1, t + h / 2, e_mid)
    k3 = f(x + h / 2 * k2, t + h / 2, e_mid)
    k4 = f(x + h * k3, t + h, e_end)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


FIXED_STEP_METHODS = {"rk4": rk4_step}
"""The fixed-step methods by name, each a step function as ``rk4_step``: 'rk4', the classical
fourth-order Runge-Kutta method."""


REFERENCE_INTERVAL_D = SAMPLE_INTERVAL_D
"""The interval a fixed step count is given for: one 15-min influent sample [d]."""


@dataclass(frozen=True)
class FixedStep:
    """A fixed-step explicit method instead of CVODES' variable-step BDF.

    Choices made here: the step count is fixed per interval, so a run costs the same whatever its
    noise (CVODES takes about nine times its noise-free steps to resolve the sensors' 1-min noise
    knots); a multiple of the noise's knots per interval puts every knot on a step edge, so the
    piecewise-linear noise is smooth within each step. The plant's stiffest mode, the oxygen uptake of
    the anoxic tanks, sets how small a step must be: ``python -m experiments.benchmark --stability``
    measures the largest |lambda| of the system's Jacobian over the BSM1 protocol's runs and where the
    method's stability function |R(h lambda)| reaches 1.

    Attributes:
        method: One of ``FIXED_STEP_METHODS``.
        steps_per_interval: Steps per 15-min interval (``REFERENCE_INTERVAL_D``), a multiple of the noise
            knots (``plant.instrumentation.noise.NOISE_KNOTS``, 15); a longer interval takes proportionally more steps
            (rounded up to a multiple of the knots), a shorter one as many.
    """

    method: str = "rk4"
    steps_per_interval: int = 90

    def __post_init__(self):
        if self.method not in FIXED_STEP_METHODS:
            raise ValueError(f"FixedStep.method must be one of {', '.join(FIXED_STEP_METHODS)}, got {self.method!r}")
        n = self.steps_per_interval
        if not (isinstance(n, int) and not isinstance(n, bool) and n >= NOISE_KNOTS and n % NOISE_KNOTS == 0):
            raise ValueError(f"FixedStep.steps_per_interval must be a positive multiple of {NOISE_KNOTS} (the noise "
                             f"knots per interval), got {n!r}")

    def steps(self, dt_d: float) -> int:
        """The steps over an interval of ``dt_d`` [d]."""
        if dt_d <= REFERENCE_INTERVAL_D * (1 + 1e-9):
            return self.steps_per_interval
        return int(np.ceil(self.steps_per_interval * dt_d / REFERENCE_INTERVAL_D / NOISE_KNOTS - 1e-9)) * NOISE_KNOTS


@dataclass(frozen=True)
class SolverSettings:
    """How the system is integrated.

    Attributes:
        interpolation: The influent between its samples: 'linear' (as Simulink's From Workspace block
            reads the files) or 'zoh' (held at the first sample).
        rtol: CVODES' relative tolerance [-], in ``SOLVER_RTOL_RANGE``.
        atol: CVODES' absolute tolerance [state units: g/m3, 1/d, m3/d], in ``SOLVER_ATOL_RANGE``.
        linear_solver: CVODES' linear solver, one of ``LINEAR_SOLVERS`` available in this CasADi.
        jit: Compile the integrator's functions to C (``plant.infrastructure.jit``): True, False, or None for this
            process's default. It changes the time a run takes, never its numbers, so it is not part of
            the store key.
        fixed_step: None integrates with CVODES at ``rtol`` and ``atol``; a ``FixedStep`` (or its method's
            name, e.g. 'rk4') with that method; left out of the store key while None
            (``plant.infrastructure.keys``). The steady state is found with CVODES and Newton
            either way (``Simulator.settle``): it is the root of the right-hand side, not a trajectory.
    """

    interpolation: str = "linear"
    rtol: float = 1e-5
    atol: float = 1e-6
    linear_solver: str = "qr"
    jit: bool | None = field(default=None, metadata={"store_key": False})
    fixed_step: FixedStep | None = field(default=None, metadata={"store_key": "unless_none", "from_text": True})

    @property
    def method_name(self) -> str:
        """How it integrates, in short, as tables and file names name it: 'cvodes' or '<method> x <steps>'."""
        fs = self.fixed_step
        return "cvodes" if fs is None else f"{fs.method} x {fs.steps_per_interval}"

    def describe(self) -> str:
        """How a report names this integration: the method with its steps or tolerances, the influent
        between its samples."""
        between = f"{self.interpolation} influent between samples"
        if self.fixed_step is not None:
            fs = self.fixed_step
            return (f"{fs.method.upper()}, {fs.steps_per_interval} fixed steps per 15-min interval, {between} "
                    "(steady states with CVODES)")
        return f"CVODES (rtol {self.rtol:g}, atol {self.atol:g}, {between}, linear solver {self.linear_solver})"

    def __post_init__(self):
        if isinstance(self.fixed_step, str):  # a method's name, as --solver fixed_step=rk4 gives it
            object.__setattr__(self, "fixed_step", FixedStep(self.fixed_step))
        elif isinstance(self.fixed_step, dict):
            try:
                object.__setattr__(self, "fixed_step", FixedStep(**self.fixed_step))
            except TypeError as exc:
                raise ValueError(f"SolverSettings.fixed_step: {exc}; fields: method, steps_per_interval") from None
        if self.fixed_step is not None and not isinstance(self.fixed_step, FixedStep):
            raise ValueError(f"SolverSettings.fixed_step must be None, a FixedStep or a method name "
                             f"({', '.join(FIXED_STEP_METHODS)}), got {self.fixed_step!r}")
        if self.interpolation not in ("linear", "zoh"):
            raise ValueError(f"SolverSettings.interpolation must be 'linear' or 'zoh', got {self.interpolation!r}")
        lo, hi = SOLVER_RTOL_RANGE
        if not (isinstance(self.rtol, (int, float)) and lo <= self.rtol <= hi):
            raise ValueError(f"SolverSettings.rtol must be a number in [{lo:g}, {hi:g}] (-), got {self.rtol!r}")
        lo, hi = SOLVER_ATOL_RANGE
        if not (isinstance(self.atol, (int, float)) and lo <= self.atol <= hi):
            raise ValueError(f"SolverSettings.atol must be a number in [{lo:g}, {hi:g}] (state units), "
                             f"got {self.atol!r}")
        if not (isinstance(self.linear_solver, str) and self.linear_solver in LINEAR_SOLVERS
                and ca.has_linsol(self.linear_solver)):
            raise ValueError(f"SolverSettings.linear_solver must be one of CasADi's linear solvers for CVODES "
                             f"available here: {', '.join(s for s in LINEAR_SOLVERS if ca.has_linsol(s))}; "
                             f"got {self.linear_solver!r}")
        if self.jit is not None and not isinstance(self.jit, bool):
            raise ValueError("SolverSettings.jit must be True, False or None (this process's default, "
                             f"plant.infrastructure.jit), got {self.jit!r}")

    def cvodes_options(self) -> dict:
        """CasADi's CVODES options of these settings (without JIT)."""
        return {"abstol": self.atol, "reltol": self.rtol, "max_num_steps": 20000,
                "linear_solver": self.linear_solver, "newton_scheme": "direct"}


__all__ = ["SOLVER_RTOL_RANGE", "SOLVER_ATOL_RANGE", "LINEAR_SOLVERS", "FIXED_STEP_METHODS", "rk4_step",
           "REFERENCE_INTERVAL_D", "FixedStep", "SolverSettings"]
