"""The integrated plant system: the BSM1 plant with its local PI loops, its sensors and actuators,
and its CasADi integrator.

State of the integrated system: the 145 plant states, the integral states of the DO loops of tanks
3, 4, 5 and of the nitrate loop of tank 2 (manipulated-variable units) -- 149 with ideal sensors --
then the filter states of each non-ideal sensor (``sensor.<signal>.<i>``, signal units) and the two
states of each KLa actuator (``actuator.KLa<t>.<i>``, 1/d) of the plant's ``Instrumentation``, then,
where the plant has the ammonium cascade (``LocalLoops.nh4_tank5``), its integral ``loop.I_NH5``
(g O2/m3). The cascade's state comes last and only where it exists, so a plant without it is the
plant as it was before the cascade existed, to the last bit.
A local loop whose signal has a non-ideal sensor acts on that sensor's measured signal (filter output
plus noise, saturated to the range); the noise enters the integrator as a piecewise-linear input.
``Operation`` says, for one decision interval, which loops run and at what set-points; where a
loop is off its manipulated variable takes the manual value. Where the ammonium cascade is on, its
output replaces the tank-5 DO set-point of the ``Operation``.
"""
from __future__ import annotations

import contextlib
import dataclasses
import os
import shutil
import tempfile
import threading
import warnings
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .components import (
    COMPONENTS,
    N_INFLUENT,
    N_PLANT_STATES,
    SOLUBLES,
    reactor_index,
    settler_soluble_index,
    settler_tss_index,
    state_names,
)
from .loops import LocalLoops, pi_law
from .model import PlantModel, build_plant_model, tss_of
from .parameters import PlantParameters
from .sensors import IDEAL, KLA_ACTUATOR, NOISE_KNOTS, Instrumentation

DO_TANKS = (3, 4, 5)
LOOP_STATE_NAMES = tuple(f"loop.I_DO{t}" for t in DO_TANKS) + ("loop.I_NO2",)
"""Integral states of the local PI loops (manipulated-variable units: 1/d for DO, m3/d for nitrate)."""
N_LOOP_STATES = len(LOOP_STATE_NAMES)
N_SYSTEM_STATES = N_PLANT_STATES + N_LOOP_STATES
SYSTEM_STATE_NAMES = tuple(state_names()) + LOOP_STATE_NAMES
SYSTEM_STATE_INDEX = {name: i for i, name in enumerate(SYSTEM_STATE_NAMES)}
STATE_INDEX_145 = {name: i for i, name in enumerate(state_names())}
"""Names and indices of the 149 states every system has (plant and loop integrals); a system with
sensors appends its sensor and actuator states (``Simulator.state_names``, ``Simulator.state_index``)."""

OPERATION_SLOTS = (
    *(f"KLa{k}_manual_d" for k in range(1, 6)),           # manual KLa [1/d] where a DO loop is off
    "Q_a_manual_m3_d", "Q_r_m3_d", "Q_w_m3_d",             # flows [m3/d]
    *(f"DO{t}_setpoint_g_m3" for t in DO_TANKS),          # DO set-points [g O2/m3]
    "NO2_setpoint_g_m3",                                   # nitrate set-point of tank 2 [g N/m3]
    *(f"DO{t}_loop_on" for t in DO_TANKS), "NO2_loop_on",  # 1 = loop on, 0 = manual
    "NH5_setpoint_g_m3", "NH5_loop_on", "NH5_feedforward_on",  # the ammonium cascade of tank 5 [g N/m3], 1 = on
)
"""Named slots of the numeric operation vector (``Operation.vector()``); index with ``OP``."""
OP = {name: i for i, name in enumerate(OPERATION_SLOTS)}
NEGATIVE_STATE_TOLERANCE = 1e-3
"""How far below zero a plant state (a concentration [g/m3] or a settler TSS [g SS/m3]) may go before
the simulator refuses it; CVODES' error at the default tolerances is below 1e-5, and the BSM1 runs'
smallest state is +1e-5 g O2/m3 (anoxic S_O)."""
MAP_CHUNK = 4096
"""Samples per call of a mapped CasADi function: mapping a two-year run at once needs about 1 GB."""
N_OPERATION = len(OPERATION_SLOTS)
NH4_CASCADE_STATE = "loop.I_NH5"
"""Name of the ammonium cascade's integral state [g O2/m3], the last system state where it exists."""


class PlantError(RuntimeError):
    """The integrator failed; carries the time [d] and the state at which it happened."""

    def __init__(self, message: str, t_d: float, state: np.ndarray | None = None):
        self.t_d = t_d
        self.state = state
        super().__init__(message)


@dataclass(frozen=True)
class Operation:
    """What the plant's local loops do during one decision interval.

    KLa_d: manual KLa of tanks 1-5 [1/d], used where that tank's DO loop is off.
    Q_a_m3_d: manual internal recycle [m3/d], used where the nitrate loop is off.
    Q_r_m3_d, Q_w_m3_d: return and waste sludge flows [m3/d].
    DO_setpoints_g_m3: DO set-points of tanks 3, 4, 5 [g O2/m3]; None switches that loop off.
    NO_setpoint_g_m3: nitrate set-point of tank 2 [g N/m3]; None switches the loop off.
    NH_setpoint_g_m3: ammonium set-point of tank 5 [g N/m3] of the ammonium cascade, whose output
    then replaces the tank-5 DO set-point (the tank-5 DO loop must be on; the plant must have the
    cascade, ``LocalLoops.nh4_tank5``); None switches the cascade off.
    NH_feedforward: True adds the cascade's influent-load feedforward (needs NH_setpoint_g_m3).
    """

    KLa_d: tuple = (0.0, 0.0, 240.0, 240.0, 84.0)
    Q_a_m3_d: float = 55338.0
    Q_r_m3_d: float = 18446.0
    Q_w_m3_d: float = 385.0
    DO_setpoints_g_m3: tuple = (None, None, None)
    NO_setpoint_g_m3: float | None = None
    NH_setpoint_g_m3: float | None = None
    NH_feedforward: bool = False

    def __post_init__(self):
        if len(self.KLa_d) != 5 or any(not (0 <= float(k) < np.inf) for k in self.KLa_d):
            raise ValueError(f"Operation.KLa_d must be 5 finite values >= 0 1/d, got {self.KLa_d!r}")
        for name in ("Q_a_m3_d", "Q_r_m3_d", "Q_w_m3_d"):
            if not 0 <= float(getattr(self, name)) < np.inf:
                raise ValueError(f"Operation.{name} must be a finite flow >= 0 m3/d, got {getattr(self, name)!r}")
        if len(self.DO_setpoints_g_m3) != 3:
            raise ValueError("Operation.DO_setpoints_g_m3 must have 3 entries (tanks 3, 4, 5), "
                             f"got {self.DO_setpoints_g_m3!r}")
        for sp in self.DO_setpoints_g_m3:
            if sp is not None and not (0 <= float(sp) <= 8):
                raise ValueError(f"Operation.DO_setpoints_g_m3 entries must be None or in "
                                 f"[0, 8] g O2/m3, got {sp!r}")
        if self.NO_setpoint_g_m3 is not None and not 0 <= float(self.NO_setpoint_g_m3) < np.inf:
            raise ValueError(f"Operation.NO_setpoint_g_m3 must be None or finite and >= 0 g N/m3, "
                             f"got {self.NO_setpoint_g_m3!r}")
        nh = self.NH_setpoint_g_m3
        if nh is not None:
            if not (isinstance(nh, (int, float)) and 0 <= float(nh) <= 20):
                raise ValueError(f"Operation.NH_setpoint_g_m3 must be None or in [0, 20] g N/m3, got {nh!r}")
            if self.DO_setpoints_g_m3[2] is None:
                raise ValueError("Operation.NH_setpoint_g_m3: the ammonium cascade sets the tank-5 DO set-point, "
                                 "so the tank-5 DO loop must be on (DO_setpoints_g_m3[2] not None)")
        if not isinstance(self.NH_feedforward, bool):
            raise ValueError(f"Operation.NH_feedforward must be True or False, got {self.NH_feedforward!r}")
        if self.NH_feedforward and nh is None:
            raise ValueError("Operation.NH_feedforward=True needs the ammonium cascade on (NH_setpoint_g_m3)")

    def with_do_setpoint(self, setpoint_g_m3: float, tank: int = 5) -> Operation:
        """A copy with the DO loop of ``tank`` (3, 4 or 5) on at ``setpoint_g_m3``."""
        sps = list(self.DO_setpoints_g_m3)
        sps[DO_TANKS.index(tank)] = float(setpoint_g_m3)
        return dataclasses.replace(self, DO_setpoints_g_m3=tuple(sps))

    def vector(self) -> np.ndarray:
        """The numeric operation vector the integrated system takes (slots ``OPERATION_SLOTS``)."""
        do_on = [0.0 if sp is None else 1.0 for sp in self.DO_setpoints_g_m3]
        do_sp = [0.0 if sp is None else float(sp) for sp in self.DO_setpoints_g_m3]
        no_on = 0.0 if self.NO_setpoint_g_m3 is None else 1.0
        no_sp = 0.0 if self.NO_setpoint_g_m3 is None else float(self.NO_setpoint_g_m3)
        nh_on = 0.0 if self.NH_setpoint_g_m3 is None else 1.0
        nh_sp = 0.0 if self.NH_setpoint_g_m3 is None else float(self.NH_setpoint_g_m3)
        v = np.array([*map(float, self.KLa_d), float(self.Q_a_m3_d), float(self.Q_r_m3_d),
                      float(self.Q_w_m3_d), *do_sp, no_sp, *do_on, no_on, nh_sp, nh_on, float(self.NH_feedforward)])
        assert v.size == N_OPERATION  # the order above is the order of OPERATION_SLOTS
        return v


OPEN_LOOP = Operation()
"""BSM1 open loop: Q_a = 55338 m3/d, KLa = 0, 0, 240, 240, 84 1/d."""

DEFAULT_CLOSED_LOOP = Operation(DO_setpoints_g_m3=(None, None, 2.0), NO_setpoint_g_m3=1.0)
"""BSM1 default control: DO of tank 5 at 2 g/m3 by KLa5, S_NO of tank 2 at 1 g N/m3 by Q_a."""


def system_state_names(inst: Instrumentation = IDEAL, loops: LocalLoops | None = None) -> tuple:
    """Names of the system states of a plant with instrumentation ``inst`` and local loops ``loops``."""
    names = list(SYSTEM_STATE_NAMES)
    for sen in inst.stateful_sensors:
        names += [f"sensor.{sen.signal}.{i + 1}" for i in range(sen.cls.order)]
    for t in inst.kla_actuator_tanks:
        names += [f"actuator.KLa{t}.{i + 1}" for i in range(2)]
    if loops is not None and loops.nh4_tank5 is not None:
        names.append(NH4_CASCADE_STATE)
    return tuple(names)


NH4_CASCADE_SIGNALS = ("tank5.S_NH", "influent.Q", "influent.S_NH")
"""The signals the ammonium cascade reads: its controlled NH4 and the influent load of its feedforward."""


def loop_sensor_signals(loops: LocalLoops | None = None) -> tuple:
    """The signals the local loops act on, in loop order: S_O of tanks 3, 4, 5 and S_NO of tank 2, then
    those of the ammonium cascade where ``loops`` has one (``NH4_CASCADE_SIGNALS``)."""
    base = tuple(f"tank{t}.S_O" for t in DO_TANKS) + ("tank2.S_NO",)
    return base + (NH4_CASCADE_SIGNALS if loops is not None and loops.nh4_tank5 is not None else ())


def true_signal(name: str, x, d):
    """The true value of a measurable signal (``plant.sensors.measurable_signals``) from the plant
    state ``x`` and the influent ``d`` (symbolic or numeric)."""
    if name == "influent.Q":
        return d[N_INFLUENT - 1]
    if name.startswith("influent."):
        return d[COMPONENTS.index(name[len("influent."):])]
    if name.endswith(".TSS") and name.startswith("tank"):
        tank = int(name[4:name.index(".")])
        return tss_of([x[reactor_index(tank, c)] for c in COMPONENTS])
    return x[STATE_INDEX_145[name]]


def build_system_functions(model: PlantModel, loops: LocalLoops, inst: Instrumentation = IDEAL):
    """CasADi Functions of the integrated system.

    f(xs, op, d[14]) -> dxs: noise-free right-hand side [units/d];
    fe(xs, op, d, e) -> dxs: the right-hand side with ``e``, the standard-normal noise of the in-loop
    non-ideal sensors now (order of ``loop_noise_rows``);
    mv(xs, op, d) -> u[8], mve(xs, op, d, e) -> u: the plant inputs applied (Q_a, Q_r, Q_w, KLa1..5);
    measure(xs, d) -> y: the noise-free, unsaturated reading of every sensor (order of ``inst.sensors``);
    do5_setpoint(xs, op, d) -> sp: the tank-5 DO set-point in effect [g O2/m3], noise-free: the
    ammonium cascade's output where it is on, else the operation's.
    Also returns ``loop_noise_rows``: for each entry of ``e``, the row of its sensor among
    ``inst.stateful_sensors``.
    """
    names = system_state_names(inst, loops)
    xs = ca.SX.sym("xs", len(names))
    op = ca.SX.sym("op", N_OPERATION)
    d = ca.SX.sym("d", N_INFLUENT)
    x = xs[:N_PLANT_STATES]
    integ = xs[N_PLANT_STATES:N_SYSTEM_STATES]
    stateful = inst.stateful_sensors
    # filter states of the sensors, then the actuators
    pos, filt, d_filt = N_SYSTEM_STATES, {}, []
    for sen in stateful:
        n, T = sen.cls.order, sen.cls.time_constant_d
        z = [xs[pos + i] for i in range(n)]
        pos += n
        inputs = [true_signal(sen.signal, x, d)] + z[:-1]
        d_filt += [(u_i - z_i) / T for u_i, z_i in zip(inputs, z, strict=True)]
        filt[sen.signal] = z[-1]
    loop_signals = loop_sensor_signals(loops)
    loop_noise_rows = [i for i, sen in enumerate(stateful) if sen.signal in loop_signals]
    e = ca.SX.sym("e", len(loop_noise_rows))
    e_of = {stateful[i].signal: e[j] for j, i in enumerate(loop_noise_rows)}

    def loop_reading(signal, true_value):
        if signal not in filt:
            return true_value  # an ideal sensor
        sen = inst.sensor(signal)
        y = filt[signal] + e_of[signal] * sen.noise_sd
        return ca.fmin(sen.range_max, ca.fmax(sen.range_min, y))

    KLa_cmd = [op[OP[f"KLa{k}_manual_d"]] for k in range(1, 6)]
    do_sp = [op[OP[f"DO{t}_setpoint_g_m3"]] for t in DO_TANKS]
    d_cascade = []
    cascade = loops.nh4_tank5
    if cascade is not None:  # its integral is the last state; its output replaces the tank-5 DO set-point
        nh = loop_reading("tank5.S_NH", x[reactor_index(5, "S_NH")])
        load = cascade.feedforward(loop_reading("influent.Q", true_signal("influent.Q", x, d)),
                                   loop_reading("influent.S_NH", true_signal("influent.S_NH", x, d)))
        on_nh, on_ff = op[OP["NH5_loop_on"]], op[OP["NH5_feedforward_on"]]
        # reverse acting: the error is measured NH4 - set-point (see plant.loops)
        sp_nh, di = pi_law(nh, op[OP["NH5_setpoint_g_m3"]], xs[len(names) - 1], cascade.pi,
                           feedforward=on_ff * load)
        do_sp[2] = on_nh * sp_nh + (1 - on_nh) * do_sp[2]
        d_cascade.append(on_nh * di)
    d_integ = []
    for j, (tank, pip) in enumerate(zip(DO_TANKS, loops.do_loops, strict=True)):
        on = op[OP[f"DO{tank}_loop_on"]]
        y = loop_reading(f"tank{tank}.S_O", x[reactor_index(tank, "S_O")])
        u_pi, di = pi_law(do_sp[j], y, integ[j], pip)
        KLa_cmd[tank - 1] = on * u_pi + (1 - on) * KLa_cmd[tank - 1]
        d_integ.append(on * di)
    on_no = op[OP["NO2_loop_on"]]
    qa_pi, di = pi_law(op[OP["NO2_setpoint_g_m3"]], loop_reading("tank2.S_NO", x[reactor_index(2, "S_NO")]),
                       integ[3], loops.nitrate_tank2)
    Q_a = on_no * qa_pi + (1 - on_no) * op[OP["Q_a_manual_m3_d"]]
    d_integ.append(on_no * di)
    KLa, d_act = list(KLa_cmd), []
    T_act = KLA_ACTUATOR.time_constant_d
    for t in inst.kla_actuator_tanks:
        a1, a2 = xs[pos], xs[pos + 1]
        pos += 2
        d_act += [(KLa_cmd[t - 1] - a1) / T_act, (a1 - a2) / T_act]
        KLa[t - 1] = a2
    assert pos + len(d_cascade) == len(names)
    u = ca.vertcat(Q_a, op[OP["Q_r_m3_d"]], op[OP["Q_w_m3_d"]], *KLa)  # order of model.INPUT_NAMES
    dxs = ca.vertcat(model.rhs(x, u, d), *d_integ, *d_filt, *d_act, *d_cascade)
    e0 = ca.DM.zeros(e.numel())
    fe = ca.Function("bsm1_system_e", [xs, op, d, e], [dxs], ["xs", "op", "d", "e"], ["dxs"])
    mve = ca.Function("bsm1_mv_e", [xs, op, d, e], [u], ["xs", "op", "d", "e"], ["u"])
    f = ca.Function("bsm1_system", [xs, op, d], [fe(xs, op, d, e0)], ["xs", "op", "d"], ["dxs"])
    mv = ca.Function("bsm1_mv", [xs, op, d], [mve(xs, op, d, e0)], ["xs", "op", "d"], ["u"])
    y = [filt.get(sen.signal, true_signal(sen.signal, x, d)) for sen in inst.sensors]
    measure = ca.Function("bsm1_measure", [xs, d], [ca.vertcat(*y)], ["xs", "d"], ["y"])
    sp5 = ca.Function("bsm1_do5_setpoint_e", [xs, op, d, e], [do_sp[2]])
    do5 = ca.Function("bsm1_do5_setpoint", [xs, op, d], [sp5(xs, op, d, e0)], ["xs", "op", "d"], ["sp"])
    return SystemFunctions(f, fe, mv, mve, measure, tuple(loop_noise_rows), names, do5)


@dataclass(frozen=True)
class SystemFunctions:
    """The CasADi Functions of ``build_system_functions`` and the layout they share."""

    f: ca.Function
    fe: ca.Function
    mv: ca.Function
    mve: ca.Function
    measure: ca.Function
    loop_noise_rows: tuple
    state_names: tuple
    do5_setpoint: ca.Function


_JIT_WARNED = False


JIT_ENV = "WWTP_BENCH_JIT"
"""Environment variable: '0' runs every CasADi function interpreted (no C compilation; the same
numbers, slower steps), e.g. for a test run whose many short simulations would each pay a compile."""


def _jit_options() -> dict | None:
    """CasADi JIT options if a C compiler is available and ``WWTP_BENCH_JIT`` is not '0', else None
    (with one warning where no compiler is found)."""
    global _JIT_WARNED
    if os.environ.get(JIT_ENV, "1").strip() == "0":
        return None
    compiler = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
    if compiler is None:
        if not _JIT_WARNED:
            warnings.warn("no C compiler found: the plant right-hand side is not JIT-compiled "
                          "(simulation is slower, results are the same)", RuntimeWarning, stacklevel=2)
            _JIT_WARNED = True
        return None
    return {"jit": True, "compiler": "shell",
            "jit_options": {"compiler": compiler, "flags": ["-O2"], "verbose": False},
            "jit_name": "wwtp_bench_jit", "jit_temp_suffix": True}


@contextlib.contextmanager
def jit_build_dir():
    """Build JIT code in the temporary folder ``<tmp>/wwtp_bench_jit``: CasADi writes the generated C
    file and the library into the current folder (its ``jit_name`` is relative to it), which must not
    be the user's. File names carry random suffixes, so processes can share the folder; CasADi removes
    its files when the function is freed."""
    here = os.getcwd()
    build = os.path.join(tempfile.gettempdir(), "wwtp_bench_jit")
    os.makedirs(build, exist_ok=True)
    os.chdir(build)
    try:
        yield build
    finally:
        os.chdir(here)


SOLVER_RTOL_RANGE = (1e-12, 1e-2)
"""Relative tolerances CVODES is given (-): tighter is below double precision's reach over a run,
looser moves the BSM1 criteria by percent."""
SOLVER_ATOL_RANGE = (1e-14, 1.0)
"""Absolute tolerances (state units: g/m3, 1/d, m3/d): looser than 1 lets the small concentrations
(S_O, S_NO near 0.1 g/m3) go unresolved."""
LINEAR_SOLVERS = ("qr", "csparse", "lapacklu", "lapackqr", "mumps", "symbolicqr")
"""CasADi linear-solver plugins that take CVODES' Newton systems (nonsymmetric, sparse)."""


@dataclass(frozen=True)
class SolverSettings:
    """How the system is integrated. interpolation: the influent between its samples, 'linear' (as
    Simulink's From Workspace block) or 'zoh'.  rtol, atol: CVODES relative and absolute tolerances
    (-, state units).  linear_solver: CVODES' linear solver ('qr', 'csparse', ...). JIT compilation is
    not a setting: it changes the time a run takes, not its numbers."""

    interpolation: str = "linear"
    rtol: float = 1e-5
    atol: float = 1e-6
    linear_solver: str = "qr"

    def __post_init__(self):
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


@dataclass(frozen=True)
class PlantSetup:
    """Everything that defines the simulated plant: its parameters, the tunings of its local loops,
    the integrator settings and its sensors and actuators (``plant.sensors.Instrumentation``).
    ``simulator()`` builds (once per process) the matching Simulator."""

    params: PlantParameters = PlantParameters()
    loops: LocalLoops = LocalLoops()
    solver: SolverSettings = SolverSettings()
    instrumentation: Instrumentation = IDEAL

    def simulator(self) -> Simulator:
        return _simulator_for(self)


class Simulator:
    """Integrates the BSM1 system over one interval at a time with CVODES.

    The influent over an interval is linear between its end samples (``interpolation='linear'``,
    as Simulink's From Workspace block reads the files) or held at the first
    (``interpolation='zoh'``). The integrator runs on a normalised time tau in [0, 1] with the
    interval length dt [d] as a parameter, so one integrator serves any interval.
    """

    def __init__(self, params: PlantParameters | None = None, loops: LocalLoops | None = None, *,
                 interpolation: str = "linear", rtol: float = 1e-5, atol: float = 1e-6,
                 jit: bool = True, linear_solver: str = "qr", instrumentation: Instrumentation = IDEAL):
        if interpolation not in ("linear", "zoh"):
            raise ValueError(f"Simulator: interpolation must be 'linear' or 'zoh', got {interpolation!r}")
        if not (0 < rtol < 1 and 0 < atol):
            raise ValueError(f"Simulator: rtol must be in (0, 1) and atol > 0, got {rtol}, {atol}")
        self.params = params or PlantParameters()
        self.loops = loops or LocalLoops()
        self.interpolation = interpolation
        self.model = build_plant_model(self.params)
        self.instrumentation = instrumentation
        fns = self.functions = build_system_functions(self.model, self.loops, instrumentation)
        self.f, self.mv, self.measure = fns.f, fns.mv, fns.measure
        self.n_states = len(fns.state_names)
        self.n_loop_noise = len(fns.loop_noise_rows)
        self.rtol, self.atol = rtol, atol
        self.linear_solver = linear_solver
        self.setup = PlantSetup(self.params, self.loops, SolverSettings(interpolation, rtol, atol, linear_solver),
                                instrumentation)
        self.jit_used = False
        self._integrator = self._build_integrator(jit)
        self._local = threading.local()  # this thread's integrator buffer (``_call``)
        self.state_names = list(fns.state_names)
        self.state_index = {name: i for i, name in enumerate(self.state_names)}
        self._zero_knots = np.zeros((self.n_loop_noise, NOISE_KNOTS + 1))
        self.has_nh4_cascade = self.loops.nh4_tank5 is not None

    def _call(self):
        """This thread's (x0, p, xf, buffer, evaluate) of the integrator: a CasADi FunctionBuffer on
        preallocated arrays gives the same numbers as ``integrator(x0=..., p=...)`` without converting
        numpy to DM and back at every call (about 50 us of a 0.5 ms interval)."""
        call = getattr(self._local, "call", None)
        if call is None:
            integ = self._integrator
            call = self._local.call = _function_buffer(integ, [integ.index_in("x0"), integ.index_in("p")],
                                                       integ.index_out("xf"))
        return call

    def read_sensors(self, xs: np.ndarray, d: np.ndarray) -> np.ndarray:
        """The noise-free, unsaturated reading of every sensor (order of ``instrumentation.sensors``,
        signal units) for the system state ``xs`` and the influent row ``d``: ``measure`` through this
        thread's FunctionBuffer, the same numbers as ``measure(xs, d)`` without its DM conversions
        (about 50 us, as much as a tenth of a plant step)."""
        call = getattr(self._local, "read", None)
        if call is None:
            call = self._local.read = _function_buffer(self.measure, [0, 1], 0)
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
        K = NOISE_KNOTS
        knots = ca.SX.sym("knots", self.n_loop_noise * (K + 1))  # row-major: sensor j's K+1 values
        e = []
        for j in range(self.n_loop_noise):
            v = [knots[j * (K + 1) + i] for i in range(K + 1)]
            # piecewise linear through (i/K, v_i): v_0 + slope_0 tau + slope changes at the inner knots
            val = v[0] + K * (v[1] - v[0]) * tau
            for i in range(1, K):
                val += K * (v[i + 1] - 2 * v[i] + v[i - 1]) * ca.fmax(0, tau - i / K)
            e.append(val)
        rhs = self.functions.fe(xs, op, d, ca.vertcat(*e)) if e else self.f(xs, op, d)
        params = ca.vertcat(op, d0, d1, dt, knots) if e else ca.vertcat(op, d0, d1, dt)
        dae = {"x": xs, "p": params, "t": tau, "ode": dt * rhs}
        opts = {"abstol": self.atol, "reltol": self.rtol, "max_num_steps": 20000,
                "linear_solver": self.linear_solver, "newton_scheme": "direct"}
        if jit:
            jo = _jit_options()
            if jo is not None:
                try:
                    with jit_build_dir():
                        integ = ca.integrator("bsm1_step", "cvodes", dae, 0.0, 1.0, {**opts, **jo})
                    self.jit_used = True
                    return integ
                except RuntimeError as exc:  # compiler present but unusable
                    warnings.warn(f"JIT compilation of the plant failed ({str(exc).splitlines()[0]}); "
                                  "using the interpreted right-hand side", RuntimeWarning, stacklevel=2)
        return ca.integrator("bsm1_step", "cvodes", dae, 0.0, 1.0, opts)

    def step(self, xs: np.ndarray, op: np.ndarray, d0: np.ndarray, d1: np.ndarray,
             dt_d: float, t_d: float = float("nan"), noise_knots: np.ndarray | None = None) -> np.ndarray:
        """Integrate the system state ``xs`` over ``dt_d`` days; raises PlantError on failure and where
        the plant leaves its physical bounds (see ``check_bounds``). ``noise_knots``: the standard-normal
        noise of the in-loop sensors at the step's knots, (n_loop_noise, NOISE_KNOTS + 1) (rows:
        ``functions.loop_noise_rows``); None is no noise."""
        q_w = float(op[OP["Q_w_m3_d"]])
        if op[OP["NH5_loop_on"]] and not self.has_nh4_cascade:
            raise ValueError("the Operation switches the ammonium cascade on (NH_setpoint_g_m3), but this plant has "
                             "none: give the PlantSetup's LocalLoops an nh4_tank5 (plant.loops.AmmoniaCascade)")
        for when, d in (("start", d0), ("end", d1)):
            q = float(d[N_INFLUENT - 1])
            if q < q_w:
                raise PlantError(
                    f"at t = {t_d:.6f} d (interval {when}) the influent flow Q = {q:.6g} m3/d is below the waste flow "
                    f"Q_w = {q_w:.6g} m3/d: the effluent flow Q - Q_w would be negative ({q - q_w:.6g} m3/d); check "
                    "the influent (a gap? a unit error?) or lower Q_w", t_d, np.array(xs))
        x_in, p, x_out, _, evaluate = self._call()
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
            raise PlantError(self._failure_message(f"integrator failed: {str(exc).splitlines()[-1]}",
                                                   t_d, xs), t_d, np.array(xs)) from None
        xf = x_out.copy()
        if not np.isfinite(xf).all():
            raise PlantError(self._failure_message("integrator returned non-finite states", t_d, xs),
                             t_d, np.array(xs))
        if xf[:N_PLANT_STATES].min() < -NEGATIVE_STATE_TOLERANCE:
            low = np.flatnonzero(xf[:N_PLANT_STATES] < -NEGATIVE_STATE_TOLERANCE)
            worst = ", ".join(f"{self.state_names[i]} = {xf[i]:.4g}" for i in low[np.argsort(xf[low])][:3])
            raise PlantError(f"the plant left its physical bounds in the interval from t = {t_d:.6f} d: {low.size} "
                             f"state(s) below -{NEGATIVE_STATE_TOLERANCE:g} (state units), e.g. {worst}",
                             t_d + dt_d, xf)
        return xf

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


def _function_buffer(fn: ca.Function, inputs: list, output: int) -> tuple:
    """(*input arrays, output array, buffer, evaluate) of a CasADi FunctionBuffer of ``fn`` on
    preallocated NumPy arrays (inputs and output by index): fill the inputs, call ``evaluate()``,
    read the output. The same numbers as calling ``fn``, without its DM conversions."""
    ins = [np.zeros(fn.size1_in(i)) for i in inputs]
    out = np.zeros(fn.size1_out(output))
    buffer, evaluate = fn.buffer()
    for i, arr in zip(inputs, ins, strict=True):
        buffer.set_arg(i, memoryview(arr))
    buffer.set_res(output, memoryview(out))
    return (*ins, out, buffer, evaluate)


def map_rows(fn: ca.Function, *rows: np.ndarray, outputs=(0,)) -> list:
    """The column outputs ``outputs`` (indices) of ``fn`` on rows of its inputs (each (n, size), or one
    row for all), evaluated in chunks of ``MAP_CHUNK`` samples; one (n, size) array per output."""
    n = max(r.shape[0] for r in rows)
    for i in outputs:
        if fn.size2_out(i) != 1:
            raise ValueError(f"map_rows: output {fn.name_out(i)!r} of {fn.name()} is not a column")
    outs = [np.empty((n, fn.size1_out(i))) for i in outputs]
    mapped: dict = {}
    for a in range(0, n, MAP_CHUNK):
        b = min(n, a + MAP_CHUNK)
        if b - a not in mapped:
            mapped[b - a] = fn.map(b - a)
        res = mapped[b - a](*[(r if r.shape[0] == 1 else r[a:b]).T for r in rows])
        res = res if isinstance(res, (list, tuple)) else [res]
        for out, i in zip(outs, outputs, strict=True):
            out[a:b] = np.asarray(res[i]).T
    return outs


_SIMULATORS: dict = {}


def _simulator_for(setup: PlantSetup) -> Simulator:
    """One Simulator per plant set-up and process (building one takes about a second with JIT)."""
    if setup not in _SIMULATORS:
        s = setup.solver
        _SIMULATORS[setup] = Simulator(setup.params, setup.loops, interpolation=s.interpolation, rtol=s.rtol,
                                       atol=s.atol, linear_solver=s.linear_solver,
                                       instrumentation=setup.instrumentation)
    return _SIMULATORS[setup]


def initial_guess_state() -> np.ndarray:
    """A rough plant state of typical BSM1 magnitudes, the start of the steady-state search."""
    guess = dict(S_I=30, S_S=5, X_I=1000, X_S=100, X_BH=2500, X_BA=150, X_P=450, S_O=1, S_NO=5,
                 S_NH=5, S_ND=1, X_ND=5, S_ALK=5)
    x = np.zeros(N_SYSTEM_STATES)
    for tank in range(1, 6):
        for c, v in guess.items():
            x[reactor_index(tank, c)] = v
    for j in range(10):
        x[settler_tss_index(j)] = 20 + 600 * j
        for c in SOLUBLES:
            x[settler_soluble_index(j, c)] = guess[c]
    return x


__all__ = ["Simulator", "SolverSettings", "PlantSetup", "Operation", "OPEN_LOOP", "DEFAULT_CLOSED_LOOP",
           "PlantError", "N_SYSTEM_STATES",
           "SYSTEM_STATE_NAMES", "SYSTEM_STATE_INDEX", "OPERATION_SLOTS", "OP", "N_OPERATION",
           "LOOP_STATE_NAMES", "initial_guess_state", "build_system_functions", "map_rows", "system_state_names",
           "true_signal", "loop_sensor_signals", "SystemFunctions", "NH4_CASCADE_STATE", "NH4_CASCADE_SIGNALS"]
