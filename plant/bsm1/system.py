"""The integrated plant system: the BSM1 plant with its local PI loops, its sensors and actuators,
as symbolic CasADi functions (``build_system_functions``) and the layout of its state.

State of the integrated system: the 145 plant states, the integral states of the DO loops of tanks
3, 4, 5 and of the nitrate loop of tank 2 (manipulated-variable units) -- 149 with ideal sensors --
then the filter states of each non-ideal sensor (``sensor.<signal>.<i>``, signal units) and the two
states of each KLa actuator (``actuator.KLa<t>.<i>``, 1/d) of the plant's ``Instrumentation``, then,
where the plant has the ammonium cascade (``LocalLoops.nh4_tank5``), its integral ``loop.I_NH5``
(g O2/m3). The cascade's state comes last and only where it exists, so a plant without it has the
state and the numbers of the plain BSM1 system, to the last bit.
A local loop whose signal has a non-ideal sensor acts on that sensor's measured signal (filter output
plus noise, saturated to the range); the noise enters the integrator as a piecewise-linear input
(``noise_inputs``). An ``Operation`` (``plant.instrumentation.operation``) says, for one decision interval, which loops
run and at what set-points; where a loop is off its manipulated variable takes the manual value.
Where the ammonium cascade is on, its output replaces the tank-5 DO set-point of the ``Operation``.
The simulator that integrates these functions is ``plant.bsm1.simulator``.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from plant.bsm1.layout import N_PLANT_STATES, reactor_index, settler_soluble_index, settler_tss_index, state_names
from plant.bsm1.model import PlantModel
from plant.instrumentation.loops import LocalLoops, pi_law
from plant.instrumentation.noise import NOISE_KNOTS
from plant.instrumentation.operation import DO_TANKS, N_OPERATION, OP
from plant.instrumentation.sensors import IDEAL, KLA_ACTUATOR, Instrumentation
from plant.units.components import COMPONENTS, N_INFLUENT, SOLUBLES
from plant.units.streams import tss

LOOP_STATE_NAMES = tuple(f"loop.I_DO{t}" for t in DO_TANKS) + ("loop.I_NO2",)
"""Integral states of the local PI loops (manipulated-variable units: 1/d for DO, m3/d for nitrate)."""
N_LOOP_STATES = len(LOOP_STATE_NAMES)
N_SYSTEM_STATES = N_PLANT_STATES + N_LOOP_STATES
SYSTEM_STATE_NAMES = tuple(state_names()) + LOOP_STATE_NAMES
SYSTEM_STATE_INDEX = {name: i for i, name in enumerate(SYSTEM_STATE_NAMES)}
STATE_INDEX_145 = {name: i for i, name in enumerate(state_names())}
"""Names and indices of the 149 states every system has (plant and loop integrals); a system with
sensors appends its sensor and actuator states (``Simulator.state_names``, ``Simulator.state_index``)."""

NH4_CASCADE_STATE = "loop.I_NH5"
"""Name of the ammonium cascade's integral state [g O2/m3], the last system state where it exists."""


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
    """The true value of a measurable signal (``plant.instrumentation.sensors.measurable_signals``) from the plant
    state ``x`` and the influent ``d`` (symbolic or numeric)."""
    if name == "influent.Q":
        return d[N_INFLUENT - 1]
    if name.startswith("influent."):
        return d[COMPONENTS.index(name[len("influent."):])]
    if name.endswith(".TSS") and name.startswith("tank"):
        tank = int(name[4:name.index(".")])
        return tss([x[reactor_index(tank, c)] for c in COMPONENTS])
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
    stateful = inst.stateful_sensors
    filt, d_filt = _sensor_filters(xs, x, d, stateful)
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

    do_sp = [op[OP[f"DO{t}_setpoint_g_m3"]] for t in DO_TANKS]
    d_cascade = []
    if loops.nh4_tank5 is not None:  # its integral is the last state; its output replaces its tanks' DO set-points
        sp_nh, on_nh, di = _nh4_cascade(loops.nh4_tank5, xs[len(names) - 1], x, op, d, loop_reading)
        for tank in loops.nh4_tank5.tanks:
            j = DO_TANKS.index(tank)
            do_sp[j] = on_nh * sp_nh + (1 - on_nh) * do_sp[j]
        d_cascade.append(on_nh * di)
    KLa_cmd, Q_a, d_integ = _local_loops(loops, xs[N_PLANT_STATES:N_SYSTEM_STATES], x, op, do_sp, loop_reading)
    pos = N_SYSTEM_STATES + sum(sen.cls.order for sen in stateful)
    KLa, d_act = _kla_actuators(xs, pos, KLa_cmd, inst.kla_actuator_tanks)
    assert pos + len(d_act) + len(d_cascade) == len(names)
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


def _sensor_filters(xs, x, d, stateful) -> tuple:
    """({signal: its filter output}, the filter states' derivatives) of the non-ideal sensors ``stateful``,
    whose states follow the loop integrals in ``xs``: each a chain of first-order lags of its class."""
    pos, filt, d_filt = N_SYSTEM_STATES, {}, []
    for sen in stateful:
        n, T = sen.cls.order, sen.cls.time_constant_d
        z = [xs[pos + i] for i in range(n)]
        pos += n
        inputs = [true_signal(sen.signal, x, d)] + z[:-1]
        d_filt += [(u_i - z_i) / T for u_i, z_i in zip(inputs, z, strict=True)]
        filt[sen.signal] = z[-1]
    return filt, d_filt


def _nh4_cascade(cascade, integral, x, op, d, loop_reading) -> tuple:
    """(the cascade's DO set-point [g O2/m3], whether it is on, its integral's derivative unswitched): its
    PI on the tank-5 NH4 reading (with the influent-load feedforward where on); where it is on, its output
    replaces the DO set-points of its tanks."""
    nh = loop_reading("tank5.S_NH", x[reactor_index(5, "S_NH")])
    load = cascade.feedforward(loop_reading("influent.Q", true_signal("influent.Q", x, d)),
                               loop_reading("influent.S_NH", true_signal("influent.S_NH", x, d)))
    on_nh, on_ff = op[OP["NH5_loop_on"]], op[OP["NH5_feedforward_on"]]
    # reverse acting: the error is measured NH4 - set-point (see plant.instrumentation.loops)
    sp_nh, di = pi_law(nh, op[OP["NH5_setpoint_g_m3"]], integral, cascade.pi, feedforward=on_ff * load)
    return sp_nh, on_nh, di


def _local_loops(loops: LocalLoops, integ, x, op, do_sp, loop_reading) -> tuple:
    """(KLa commands of tanks 1-5 [1/d], Q_a [m3/d], the loop integrals' derivatives): the DO loops of
    tanks 3-5 at ``do_sp`` and the nitrate loop of tank 2 where on, the operation's manual values where off."""
    KLa_cmd = [op[OP[f"KLa{k}_manual_d"]] for k in range(1, 6)]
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
    return KLa_cmd, Q_a, d_integ


def _kla_actuators(xs, pos: int, KLa_cmd: list, tanks) -> tuple:
    """(KLa applied to tanks 1-5 [1/d], the actuator states' derivatives): the command itself, or through
    two first-order lags (``KLA_ACTUATOR``) in the tanks with an actuator, whose states start at ``pos``."""
    KLa, d_act = list(KLa_cmd), []
    T_act = KLA_ACTUATOR.time_constant_d
    for t in tanks:
        a1, a2 = xs[pos], xs[pos + 1]
        pos += 2
        d_act += [(KLa_cmd[t - 1] - a1) / T_act, (a1 - a2) / T_act]
        KLa[t - 1] = a2
    return KLa, d_act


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


def noise_inputs(knots, tau, n_signals: int, n_knots: int = NOISE_KNOTS) -> list:
    """The in-loop sensors' standard-normal noise at normalised time ``tau`` in [0, 1] of an interval,
    piecewise linear through its ``n_knots + 1`` knot values per signal (symbolic or numeric): ``knots``
    row-major, signal j's values at ``knots[j * (n_knots + 1) + i]``, i = 0..n_knots, at tau = i / n_knots.
    Written as v_0 + slope_0 tau plus a slope change at each inner knot, so that it is one expression."""
    K = n_knots
    out = []
    for j in range(n_signals):
        v = [knots[j * (K + 1) + i] for i in range(K + 1)]
        val = v[0] + K * (v[1] - v[0]) * tau
        for i in range(1, K):
            val += K * (v[i + 1] - 2 * v[i] + v[i - 1]) * ca.fmax(0, tau - i / K)
        out.append(val)
    return out


__all__ = ["N_SYSTEM_STATES", "N_LOOP_STATES", "SYSTEM_STATE_NAMES", "SYSTEM_STATE_INDEX", "STATE_INDEX_145",
           "LOOP_STATE_NAMES", "NH4_CASCADE_STATE", "NH4_CASCADE_SIGNALS", "initial_guess_state",
           "build_system_functions", "SystemFunctions", "system_state_names", "true_signal", "loop_sensor_signals",
           "noise_inputs"]
