"""The simulator of the integrated plant system (``plant.bsm1.system``): how it is integrated
(``SolverSettings``), what defines a simulated plant (``PlantSetup``), the ``Simulator`` that
integrates one interval at a time, and one simulator per set-up and process (``PlantSetup.simulator``).
"""
from __future__ import annotations

import dataclasses
import threading
import warnings
from dataclasses import dataclass

import casadi as ca
import numpy as np

from plant.bsm1.layout import N_PLANT_STATES
from plant.bsm1.model import build_plant_model
from plant.bsm1.parameters import PlantParameters
from plant.bsm1.system import N_SYSTEM_STATES, build_system_functions, initial_guess_state, noise_inputs
from plant.errors import PlantError
from plant.infrastructure import jit as jit_build
from plant.infrastructure.casadi_calls import function_buffer, map_rows
from plant.instrumentation.loops import LocalLoops
from plant.instrumentation.noise import NOISE_KNOTS
from plant.instrumentation.operation import N_OPERATION, OP
from plant.instrumentation.sensors import IDEAL, Instrumentation
from plant.simulation.solver import FIXED_STEP_METHODS, REFERENCE_INTERVAL_D, SolverSettings
from plant.units.components import N_INFLUENT

NEGATIVE_STATE_TOLERANCE = 1e-3
"""How far below zero a plant state (a concentration [g/m3] or a settler TSS [g SS/m3]) may go before
the simulator refuses it; CVODES' error at the default tolerances is below 1e-5, and the BSM1 runs'
smallest state is +1e-5 g O2/m3 (anoxic S_O)."""


@dataclass(frozen=True)
class PlantSetup:
    """Everything that defines the simulated plant.

    Attributes:
        params: The plant's parameters (``plant.bsm1.parameters.PlantParameters``).
        loops: The tunings of its local loops (``plant.instrumentation.loops.LocalLoops``).
        solver: How it is integrated (``SolverSettings``).
        instrumentation: Its sensors and actuators (``plant.instrumentation.sensors.Instrumentation``).
    """

    params: PlantParameters = PlantParameters()
    loops: LocalLoops = LocalLoops()
    solver: SolverSettings = SolverSettings()
    instrumentation: Instrumentation = IDEAL

    def simulator(self) -> Simulator:
        """The Simulator of this set-up, built once per process (``simulator_for``)."""
        return simulator_for(self)


class Simulator:
    """Integrates the BSM1 system over one interval at a time, with CVODES or a fixed-step method
    (``SolverSettings.fixed_step``).

    The influent over an interval is linear between its end samples (``interpolation='linear'``,
    as Simulink's From Workspace block reads the files) or held at the first
    (``interpolation='zoh'``). The integrator runs on a normalised time tau in [0, 1] with the
    interval length dt [d] as a parameter, so one integrator serves any interval.
    """

    def __init__(self, params: PlantParameters | None = None, loops: LocalLoops | None = None, *,
                 solver: SolverSettings | None = None, instrumentation: Instrumentation = IDEAL, **solver_fields):
        """``solver``: the ``SolverSettings`` (default ``SolverSettings()``); ``solver_fields`` (interpolation,
        rtol, atol, linear_solver, jit) replace its fields, checked by ``SolverSettings``."""
        solver = solver or SolverSettings()
        try:
            solver = dataclasses.replace(solver, **solver_fields)
        except TypeError:
            names = ", ".join(f.name for f in dataclasses.fields(SolverSettings))
            raise TypeError(f"Simulator: unknown solver setting(s) {sorted(solver_fields)}; expected some of {names}") \
                from None
        self.solver = solver
        self.params = params or PlantParameters()
        self.loops = loops or LocalLoops()
        self.interpolation = solver.interpolation
        self.model = build_plant_model(self.params)
        self.instrumentation = instrumentation
        fns = self.functions = build_system_functions(self.model, self.loops, instrumentation)
        self.f, self.mv, self.measure = fns.f, fns.mv, fns.measure
        self.n_states = len(fns.state_names)
        self.n_loop_noise = len(fns.loop_noise_rows)
        self.rtol, self.atol = solver.rtol, solver.atol
        self.linear_solver = solver.linear_solver
        self.setup = PlantSetup(self.params, self.loops, solver, instrumentation)
        self.jit_used = False
        self._jit = jit_build.resolve(solver.jit)
        self._integrators: dict = {}  # ("cvodes", 0) or ("rk4", steps) -> the CasADi Function
        self._integrators_lock = threading.Lock()
        self._local = threading.local()  # this thread's integrator buffers (``_call``)
        self._integrator(*self._active(REFERENCE_INTERVAL_D))  # the one a run uses, built now
        self.state_names = list(fns.state_names)
        self.state_index = {name: i for i, name in enumerate(self.state_names)}
        self._zero_knots = np.zeros((self.n_loop_noise, NOISE_KNOTS + 1))
        self.has_nh4_cascade = self.loops.nh4_tank5 is not None

    def _call(self, kind: str = "cvodes", steps: int = 0):
        """This thread's (x0, p, xf, buffer, evaluate) of the integrator ``(kind, steps)`` (built once per
        simulator, ``_integrator``): a CasADi FunctionBuffer on preallocated arrays gives the same numbers
        as ``integrator(x0=..., p=...)`` without converting numpy to DM and back at every call (about 50 us
        of a 0.5 ms interval)."""
        calls = getattr(self._local, "calls", None)
        if calls is None:
            calls = self._local.calls = {}
        call = calls.get((kind, steps))
        if call is None:
            integ = self._integrator(kind, steps)
            call = calls[(kind, steps)] = function_buffer(integ, [integ.index_in("x0"), integ.index_in("p")],
                                                          integ.index_out("xf"))
        return call

    def _integrator(self, kind: str, steps: int) -> ca.Function:
        """The integrator of one interval: CVODES (``kind`` 'cvodes') or ``steps`` fixed steps of ``kind``,
        built at the first call and kept."""
        with self._integrators_lock:
            integ = self._integrators.get((kind, steps))
            if integ is None:
                integ = self._integrators[(kind, steps)] = (
                    self._build_integrator(self._jit) if kind == "cvodes"
                    else self._build_fixed_step(kind, steps, self.solver.jit is not False))
            return integ

    def _active(self, dt_d: float) -> tuple:
        """(kind, steps) of the integrator that ``step`` uses over ``dt_d`` [d]."""
        fs = self.solver.fixed_step
        return ("cvodes", 0) if fs is None else (fs.method, fs.steps(dt_d))

    def read_sensors(self, xs: np.ndarray, d: np.ndarray) -> np.ndarray:
        """The noise-free, unsaturated reading of every sensor (order of ``instrumentation.sensors``,
        signal units) for the system state ``xs`` and the influent row ``d``: ``measure`` through this
        thread's FunctionBuffer, the same numbers as ``measure(xs, d)`` without its DM conversions
        (about 50 us, as much as a tenth of a plant step)."""
        call = getattr(self._local, "read", None)
        if call is None:
            call = self._local.read = function_buffer(self.measure, [0, 1], 0)
        x_in, d_in, y_out, _, evaluate = call
        x_in[:] = xs
        d_in[:] = d
        evaluate()
        return y_out.copy()

    def integrator_stats(self) -> dict:
        """CVODES statistics: its counters of the last ``step`` (nsteps, nfevals, nlinsetups, nniters,
        netfails, ...); the right-hand side and Jacobian counters and times (n_call_daeF, n_call_jacF,
        t_wall_daeF, t_wall_jacF, ...) add up over every step since the simulator was built."""
        return self._call()[3].stats()

    def _build_integrator(self, jit: bool):
        xs = ca.SX.sym("xs", self.n_states)
        op = ca.SX.sym("op", N_OPERATION)
        d0 = ca.SX.sym("d0", N_INFLUENT)
        d1 = ca.SX.sym("d1", N_INFLUENT)
        dt = ca.SX.sym("dt")
        tau = ca.SX.sym("tau")
        d = d0 + tau * (d1 - d0) if self.interpolation == "linear" else d0
        knots = ca.SX.sym("knots", self.n_loop_noise * (NOISE_KNOTS + 1))  # row-major: sensor j's knot values
        e = noise_inputs(knots, tau, self.n_loop_noise)
        rhs = self.functions.fe(xs, op, d, ca.vertcat(*e)) if e else self.f(xs, op, d)
        params = ca.vertcat(op, d0, d1, dt, knots) if e else ca.vertcat(op, d0, d1, dt)
        dae = {"x": xs, "p": params, "t": tau, "ode": dt * rhs}
        opts = self.solver.cvodes_options()
        jo = jit_build.options(jit) if jit else None
        if jo is not None:
            try:
                with jit_build.oracle_build():
                    integ = ca.integrator("bsm1_step", "cvodes", dae, 0.0, 1.0, {**opts, **jo})
                self.jit_used = True
                return integ
            except RuntimeError as exc:  # compiler present but unusable
                warnings.warn(f"JIT compilation of the plant failed ({str(exc).splitlines()[0]}); "
                              "using the interpreted right-hand side", RuntimeWarning, stacklevel=2)
        return ca.integrator("bsm1_step", "cvodes", dae, 0.0, 1.0, opts)

    def _build_fixed_step(self, method: str, n: int, jit: bool) -> ca.Function:
        """``n`` steps of the fixed-step ``method`` (``FIXED_STEP_METHODS``) over one interval, as one CasADi
        Function (x0, p) -> xf with the CVODES integrator's inputs: the step itself an SX function of the
        state, the operation, the influent's ends, dt, the step's start tau and the noise at its two
        edges; ``mapaccum`` chains the ``n`` steps. The noise at the step edges is the knots' linear
        interpolation (a constant matrix): every knot lies on an edge (``FixedStep``)."""
        K, ne = NOISE_KNOTS, self.n_loop_noise
        x, op = ca.SX.sym("x", self.n_states), ca.SX.sym("op", N_OPERATION)
        d0, d1, dt, tau = ca.SX.sym("d0", N_INFLUENT), ca.SX.sym("d1", N_INFLUENT), ca.SX.sym("dt"), ca.SX.sym("tau")
        ea, eb = ca.SX.sym("ea", ne), ca.SX.sym("eb", ne)
        h = 1.0 / n
        linear = self.interpolation == "linear"

        def f(xx, t, e):
            d = d0 + t * (d1 - d0) if linear else d0
            return dt * (self.functions.fe(xx, op, d, e) if ne else self.f(xx, op, d))

        advance = FIXED_STEP_METHODS[method]
        step = ca.Function(f"bsm1_{method}_step", [x, op, d0, d1, dt, tau, ea, eb], [advance(f, x, tau, h, ea, eb)])
        chain = step.mapaccum(f"bsm1_{method}_steps", n)
        x0 = ca.MX.sym("x0", self.n_states)
        p = ca.MX.sym("p", N_OPERATION + 2 * N_INFLUENT + 1 + ne * (K + 1))
        a = N_OPERATION + 2 * N_INFLUENT
        if ne:
            knots = ca.reshape(p[a + 1:], K + 1, ne).T  # row j: sensor j's K+1 knot values
            edges = ca.mtimes(knots, ca.DM(_edge_weights(n, K)))
            e_start, e_end = edges[:, :n], edges[:, 1:]
        else:
            e_start = e_end = ca.MX(0, n)
        xf = chain(x0, p[:N_OPERATION], p[N_OPERATION:N_OPERATION + N_INFLUENT], p[N_OPERATION + N_INFLUENT:a], p[a],
                   ca.DM(np.arange(n) / n).T, e_start, e_end)[:, -1]
        fn = ca.Function(f"bsm1_{method}", [x0, p], [xf], ["x0", "p"], ["xf"])
        if jit:
            lib = jit_build.compiled(fn)
            if lib is not None:
                self.jit_used = True
                return lib
        return fn

    def step(self, xs: np.ndarray, op: np.ndarray, d0: np.ndarray, d1: np.ndarray,
             dt_d: float, t_d: float = float("nan"), noise_knots: np.ndarray | None = None) -> np.ndarray:
        """Integrate the system state ``xs`` over ``dt_d`` days; raises PlantError on failure and where
        the plant leaves its physical bounds (see ``check_bounds``). ``noise_knots``: the standard-normal
        noise of the in-loop sensors at the step's knots, (n_loop_noise, NOISE_KNOTS + 1) (rows:
        ``functions.loop_noise_rows``); None is no noise. The method is ``SolverSettings.fixed_step``'s, or
        CVODES."""
        return self._integrate(self._active(dt_d), xs, op, d0, d1, dt_d, t_d, noise_knots)

    def settle(self, xs: np.ndarray, op: np.ndarray, d: np.ndarray, dt_d: float, t_d: float = 0.0) -> np.ndarray:
        """Integrate ``xs`` over ``dt_d`` days (as long as days) of a constant influent ``d``, without noise,
        with CVODES whatever ``SolverSettings.fixed_step`` says: the approach to a steady state
        (``plant.bsm1.steady_state``), where a fixed step would take hundreds of thousands of steps."""
        return self._integrate(("cvodes", 0), xs, op, d, d, dt_d, t_d, None)

    def _integrate(self, which: tuple, xs, op, d0, d1, dt_d: float, t_d: float, noise_knots) -> np.ndarray:
        q_w = float(op[OP["Q_w_m3_d"]])
        if op[OP["NH5_loop_on"]]:
            if not self.has_nh4_cascade:
                raise ValueError("the Operation switches the ammonium cascade on (NH_setpoint_g_m3), but this plant "
                                 "has none: give the PlantSetup's LocalLoops an nh4_tank5 "
                                 "(plant.instrumentation.loops.AmmoniaCascade)")
            off = [t for t in self.loops.nh4_tank5.tanks if not op[OP[f"DO{t}_loop_on"]]]
            if off:
                raise ValueError(f"the ammonium cascade sets the DO set-points of tanks {self.loops.nh4_tank5.tanks}, "
                                 f"but the Operation has the DO loop of tank(s) {off} off: switch them on "
                                 "(Operation.with_do_setpoint(sp, tank))")
        for when, d in (("start", d0), ("end", d1)):
            q = float(d[N_INFLUENT - 1])
            if q < q_w:
                raise PlantError(
                    f"at t = {t_d:.6f} d (interval {when}) the influent flow Q = {q:.6g} m3/d is below the waste flow "
                    f"Q_w = {q_w:.6g} m3/d: the effluent flow Q - Q_w would be negative ({q - q_w:.6g} m3/d); check "
                    "the influent (a gap? a unit error?) or lower Q_w", t_d, np.array(xs))
        x_in, p, x_out, _, evaluate = self._call(*which)
        p[:N_OPERATION] = op  # the parameter vector: op, d0, d1, dt (see _build_integrator)
        p[N_OPERATION:N_OPERATION + N_INFLUENT] = d0
        p[N_OPERATION + N_INFLUENT:N_OPERATION + 2 * N_INFLUENT] = d1
        p[N_OPERATION + 2 * N_INFLUENT] = dt_d
        if self.n_loop_noise:
            knots = self._zero_knots if noise_knots is None else np.asarray(noise_knots, float)
            if knots.shape != self._zero_knots.shape:
                raise ValueError(f"Simulator.step: noise_knots must be {self._zero_knots.shape}, got {knots.shape}")
            p[N_OPERATION + 2 * N_INFLUENT + 1:] = knots.ravel()
        x_in[:] = np.asarray(xs, float).ravel()
        try:
            evaluate()
        except RuntimeError as exc:
            raise PlantError(self._failure_message(f"integrator ({which[0]}) failed: {str(exc).splitlines()[-1]}",
                                                   t_d, xs), t_d, np.array(xs)) from None
        xf = x_out.copy()
        if not np.isfinite(xf).all():
            raise PlantError(self._failure_message("integrator returned non-finite states", t_d, xs)
                             + self._step_hint(which), t_d, np.array(xs))
        if xf[:N_PLANT_STATES].min() < -NEGATIVE_STATE_TOLERANCE:
            low = np.flatnonzero(xf[:N_PLANT_STATES] < -NEGATIVE_STATE_TOLERANCE)
            worst = ", ".join(f"{self.state_names[i]} = {xf[i]:.4g}" for i in low[np.argsort(xf[low])][:3])
            hint = self._step_hint(which)
            raise PlantError(f"the plant left its physical bounds in the interval from t = {t_d:.6f} d: {low.size} "
                             f"state(s) below -{NEGATIVE_STATE_TOLERANCE:g} (state units), e.g. {worst}{hint}",
                             t_d + dt_d, xf)
        return xf

    @staticmethod
    def _step_hint(which: tuple) -> str:
        """What to do where a fixed-step integration left the plant's bounds: its steps were too long."""
        if which[0] == "cvodes":
            return ""
        return (f"; integrated with {which[1]} {which[0].upper()} steps per interval, a step too long for the "
                "plant's stiffest mode does this: raise FixedStep.steps_per_interval (--solver "
                "fixed_step.steps_per_interval=N; python -m experiments.benchmark --stability measures the least "
                "that is stable)")

    def _failure_message(self, what: str, t_d: float, xs) -> str:
        xs = np.asarray(xs, float).ravel()
        order = np.argsort(np.where(np.isfinite(xs), xs, -np.inf))[:3]
        worst = ", ".join(f"{self.state_names[i]} = {xs[i]:.4g}" for i in order)
        return f"{what} at t = {t_d:.6f} d starting from the state with the lowest values {worst}"

    def applied_inputs(self, xs: np.ndarray, ops: np.ndarray, ds: np.ndarray,
                       es: np.ndarray | None = None) -> np.ndarray:
        """Plant inputs u (Q_a, Q_r, Q_w [m3/d], KLa1..5 [1/d]) for rows of states/operations; ``es``: the
        in-loop sensors' standard-normal noise per row (n, n_loop_noise), None for none."""
        if es is None or not self.n_loop_noise:
            return map_rows(self.mv, np.atleast_2d(xs), np.atleast_2d(ops), np.atleast_2d(ds))[0]
        return map_rows(self.functions.mve, np.atleast_2d(xs), np.atleast_2d(ops), np.atleast_2d(ds),
                        np.atleast_2d(es))[0]

    def do5_setpoints(self, xs: np.ndarray, ops: np.ndarray, ds: np.ndarray) -> np.ndarray:
        """The tank-5 DO set-point in effect [g O2/m3] for rows of states/operations/influent, noise-free:
        the ammonium cascade's output where it is on, else the operation's set-point."""
        return map_rows(self.functions.do5_setpoint, np.atleast_2d(xs), np.atleast_2d(ops),
                        np.atleast_2d(ds))[0][:, 0]

    def initial_guess(self) -> np.ndarray:
        """``initial_guess_state`` extended by zeros for the sensor and actuator states."""
        return np.r_[initial_guess_state(), np.zeros(self.n_states - N_SYSTEM_STATES)]


def _edge_weights(n: int, knots: int) -> np.ndarray:
    """(knots + 1, n + 1) weights whose product with a row of knot values gives the linear interpolation
    at the ``n + 1`` edges of ``n`` equal steps over the interval (knot i at i / knots)."""
    w = np.zeros((knots + 1, n + 1))
    for c in range(n + 1):
        pos = c * knots / n
        i = min(int(np.floor(pos + 1e-12)), knots - 1)
        w[i, c] += 1 - (pos - i)
        w[i + 1, c] += pos - i
    return w


_SIMULATORS: dict = {}
_SIMULATORS_LOCK = threading.Lock()


def simulator_for(setup: PlantSetup) -> Simulator:
    """One Simulator per plant set-up and process (building one takes about a second with JIT), keyed also
    by the set-up's JIT choice as resolved now (``plant.infrastructure.jit.resolve``), so a simulator built under one
    process default is never handed out under another."""
    key = (setup, jit_build.resolve(setup.solver.jit))
    with _SIMULATORS_LOCK:
        if key not in _SIMULATORS:
            _SIMULATORS[key] = Simulator(setup.params, setup.loops, solver=setup.solver,
                                         instrumentation=setup.instrumentation)
        return _SIMULATORS[key]


__all__ = ["Simulator", "PlantSetup", "simulator_for", "NEGATIVE_STATE_TOLERANCE"]
