"""The BSM2 closed loop as the ring test sets it (the CL-IDEAL and CL sheets' specifications): the DO of
tank 4 held at 2 g O2/m3 by a PI on KLa4, with KLa3 = KLa4 and KLa5 = KLa4 / 2; the waste sludge flow
Q_w by a timer; the flows Q_a 61944 and Q_r 20648 m3/d and the carbon dose of the open loop.

The loop lives inside the plant's DAE (``plant.bsm2.system``), continuous as in the reference
implementation (its controller block: a continuous PI with back-calculation anti-windup, K 25 (1/d) per
g O2/m3, Ti 0.002 d, Tt 0.001 d, an offset of 120 1/d, the command within 0-360 1/d; its gains 1, 1
and 0.5 on the KLa of tanks 3, 4 and 5); the PI law is the one both plants use
(``plant.instrumentation.loops.pi_law``). The timer's flow is held over each integration call: its
switches fall on whole days and the calls start on them (``plant.bsm2.simulation.integrate`` refuses
a switch inside a call).

Choices the sheets leave open, made here:
- the KLa actuators (``kla_actuators``): each KLa through two first-order lags of T90 4 min
  (``plant.instrumentation.sensors.KLA_ACTUATOR``), as the sheets' specifications list for KLa3-5; the
  CL-IDEAL sheet's title says ideal actuators, so both are offered and the validation states which it
  compares;
- the DO sensor (``do_sensor``): true S_O of tank 4 (CL-IDEAL) or a class-A sensor (two lags of T90
  1 min, range 0-10 g O2/m3) with the BSM1 noise (CL), the noise as the BSM1 plant reads it;
- the waste-flow actuator (``q_w_filter_d``): none (CL-IDEAL), or the CL sheet's first-order filter
  (T 0.001 d);
- the steady state the runs start from has the loop closed on the constant influent: KLa4 such that
  tank 4's DO is at its set-point, the timer's first flow (``closed_loop_steady_state`` finds it by a
  secant search on the open-loop steady state);
- the ammonium cascade (``cascade``, ammonia-based aeration control on BSM2): a PI on tank 5's NH4
  (true values, as the CL-IDEAL loop reads) sets tank 4's DO set-point, so the whole aeration grid
  follows it through the KLa couplings; its feedforward reads the raw influent's flow and NH4 before
  the bypass; its law and anti-windup are BSM1's (``plant.instrumentation.loops.AmmoniaCascade``).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from plant.infrastructure.checks import check_fields
from plant.instrumentation.loops import AmmoniaCascade, PIParameters, pi_law
from plant.instrumentation.noise import NOISE_SAMPLE_MIN, OFFICIAL_NOISE_COLUMN, official_noise_table
from plant.instrumentation.sensors import KLA_ACTUATOR, SENSOR_CLASSES

BSM2_DO_PI = PIParameters(K=25.0, Ti_d=0.002, Tt_d=0.001, offset=120.0, u_min=0.0, u_max=360.0)
"""The ring test's DO loop of tank 4: KLa4 [1/d] from S_O,4 [g O2/m3]."""
Q_W_SCHEDULE = ((0.0, 300.0), (182.0, 450.0), (364.0, 300.0), (546.0, 450.0))
"""The ring test's Q_w timer: (from day [d], Q_w [m3/d])."""
KLA_GAINS = ((3, 1.0), (4, 1.0), (5, 0.5))
"""(tank, gain) of the DO loop's command on each aerated tank's KLa [-]."""
DO_SENSOR_RANGE_G_M3 = (0.0, 10.0)
"""The DO sensor's measuring range [g O2/m3] (the BSM1 class-A sensor's)."""


@dataclass(frozen=True)
class BSM2Control:
    """The BSM2 closed loop (see the module docstring).

    Attributes:
        do_setpoint_g_m3: Tank 4's DO set-point [g O2/m3].
        do_pi: The DO loop's PI (KLa4 [1/d] from S_O,4 [g O2/m3]).
        kla_gains: (tank, gain) of the command on each aerated tank's KLa [-].
        kla_actuators: Each KLa through the BSM1 KLa actuator's two lags (T90 4 min).
        do_sensor: 'ideal' (true S_O,4) or 'A' (the BSM1 class-A sensor: two lags of T90 1 min).
        noise: The DO sensor's BSM1 noise (sd 0.25 g O2/m3), do_sensor 'A' only.
        q_w_schedule: The Q_w timer: ((from day [d], Q_w [m3/d]), ...), the first from day 0.
        q_w_filter_d: Time constant of the Q_w actuator's first-order filter [d] (None: none).
        cascade: The ammonium cascade that sets the DO set-point from tank 5's NH4 (None: the DO set-point
            is ``do_setpoint_g_m3``); its ``ff_gain_g_m3`` 0 for none.
        nh4_setpoint_g_m3: The cascade's tank-5 NH4 set-point [g N/m3] (1.0: between the default's tank-5 NH4,
            about 0.2 g N/m3 at a DO of 1-2 g/m3, and the effluent limit of 4, leaving the peaks room).
    """

    do_setpoint_g_m3: float = 2.0
    do_pi: PIParameters = BSM2_DO_PI
    kla_gains: tuple = KLA_GAINS
    kla_actuators: bool = True
    do_sensor: str = "ideal"
    noise: bool = False
    q_w_schedule: tuple = Q_W_SCHEDULE
    q_w_filter_d: float | None = None
    cascade: AmmoniaCascade | None = field(default=None, metadata={"store_key": "unless_none"})
    nh4_setpoint_g_m3: float = field(default=1.0, metadata={"store_key": "unless_default"})

    def __post_init__(self):
        check_fields(self, positive=("do_setpoint_g_m3",))
        if self.do_sensor not in ("ideal", "A"):
            raise ValueError(f"BSM2Control.do_sensor: expected 'ideal' or 'A', got {self.do_sensor!r}")
        if self.noise and self.do_sensor == "ideal":
            raise ValueError("BSM2Control.noise: an ideal sensor has no noise; give do_sensor='A'")
        days = [d for d, _ in self.q_w_schedule]
        if not days or days[0] != 0.0 or any(b <= a for a, b in zip(days, days[1:], strict=False)):
            raise ValueError(f"BSM2Control.q_w_schedule: expected ((0, Q_w), (day, Q_w), ...) with rising days, got "
                             f"{self.q_w_schedule!r}")
        if any(q < 0 for _, q in self.q_w_schedule):
            raise ValueError(f"BSM2Control.q_w_schedule: flows must be >= 0 m3/d, got {self.q_w_schedule!r}")
        if self.q_w_filter_d is not None and not self.q_w_filter_d > 0:
            raise ValueError(f"BSM2Control.q_w_filter_d: expected None or a time constant > 0 d, got "
                             f"{self.q_w_filter_d!r}")
        if self.cascade is not None and not isinstance(self.cascade, AmmoniaCascade):
            raise ValueError(f"BSM2Control.cascade: expected None or an AmmoniaCascade, got "
                             f"{type(self.cascade).__name__}")
        if not 0 < self.nh4_setpoint_g_m3 <= 20:
            raise ValueError(f"BSM2Control.nh4_setpoint_g_m3: expected (0, 20] g N/m3, got {self.nh4_setpoint_g_m3!r}")
        if sorted(t for t, _ in self.kla_gains) != [3, 4, 5]:
            raise ValueError(f"BSM2Control.kla_gains: expected a gain for each of tanks 3, 4, 5, got "
                             f"{self.kla_gains!r}")

    def q_w_at(self, t_d) -> np.ndarray:
        """The timer's Q_w [m3/d] at times ``t_d`` [d]."""
        t = np.asarray(t_d, float)
        out = np.full(t.shape, self.q_w_schedule[0][1])
        for day, q in self.q_w_schedule[1:]:
            out = np.where(t >= day - 1e-9, q, out)
        return out

    @property
    def state_names(self) -> tuple:
        """The loop's states appended to the plant's, in order."""
        names = ["do_pi_integral"] + (["nh4_pi_integral"] if self.cascade is not None else [])
        if self.do_sensor != "ideal":
            names += [f"do_sensor_lag{i + 1}" for i in range(SENSOR_CLASSES[self.do_sensor].order)]
        if self.kla_actuators:
            names += [f"KLa{t}_actuator_lag{i + 1}" for t, _ in self.kla_gains for i in range(KLA_ACTUATOR.order)]
        if self.q_w_filter_d is not None:
            names.append("Q_w_filter")
        return tuple(names)

    @property
    def input_names(self) -> tuple:
        """The loop's inputs appended to the influent row: the timer's Q_w (held over a call) and, with
        noise, the DO sensor's standard-normal noise (``fine_inputs``: sampled once a minute)."""
        return ("Q_w_timer",) + self.fine_inputs

    @property
    def fine_inputs(self) -> tuple:
        """The inputs sampled once a minute (``NOISE_SAMPLE_MIN``), linear between their samples."""
        return ("do_sensor_noise",) if self.noise else ()


CL_IDEAL = BSM2Control()
"""The CL-IDEAL sheet's loop: ideal DO sensor, the KLa actuators, no Q_w actuator, no noise."""
CL = BSM2Control(do_sensor="A", noise=True, q_w_filter_d=0.001)
"""The CL sheet's loop: the class-A DO sensor with the BSM1 noise, the KLa actuators, Q_w's filter."""
CONTROL_OUTPUT_NAMES = ("KLa3_d", "KLa4_d", "KLa5_d", "Q_w_m3_d", "S_O4_measured_g_m3", "S_O4_error_g_m3",
                        "KLa4_command_d", "DO_setpoint_g_m3", "S_NH5_g_m3")
"""The closed loop's named outputs: the KLa applied [1/d], Q_w [m3/d], tank 4's DO as the loop reads it
and its error [g O2/m3], the PI's command [1/d], the DO set-point (the cascade's where it has one)
[g O2/m3], tank 5's NH4 [g N/m3]."""


@dataclass(frozen=True)
class LoopExpressions:
    """The closed loop inside the DAE: what the plant gets and the loop's own derivatives.

    Attributes:
        KLa_d: {tank 3..5: the KLa applied [1/d]}.
        Q_w_m3_d: The waste flow applied [m3/d].
        ode: The loop states' derivatives (``BSM2Control.state_names``) [per d].
        outputs: The values of ``CONTROL_OUTPUT_NAMES``.
    """

    KLa_d: dict
    Q_w_m3_d: object
    ode: list
    outputs: list


def loop_expressions(control: BSM2Control, states, inputs: dict, signals: dict) -> LoopExpressions:
    """The loop's expressions from its ``states`` (``control.state_names``), its ``inputs``
    ({name: expression} of ``control.input_names``) and the plant's true ``signals``: ``S_O4`` [g O2/m3],
    ``S_NH5`` [g N/m3], the raw influent's ``Q_in`` [m3/d] and ``S_NH_in`` [g N/m3]."""
    names = control.state_names
    s = {n: states[i] for i, n in enumerate(names)}
    ode = {}
    S_O4 = signals["S_O4"]
    setpoint = control.do_setpoint_g_m3
    if control.cascade is not None:  # reverse acting: e = NH4 - set-point (plant.instrumentation.loops)
        setpoint, ode["nh4_pi_integral"] = pi_law(
            signals["S_NH5"], control.nh4_setpoint_g_m3, s["nh4_pi_integral"], control.cascade.pi,
            feedforward=control.cascade.feedforward(signals["Q_in"], signals["S_NH_in"]))
    reading = S_O4
    if control.do_sensor != "ideal":
        cls = SENSOR_CLASSES[control.do_sensor]
        chain = [s[f"do_sensor_lag{i + 1}"] for i in range(cls.order)]
        for i, (u, z) in enumerate(zip([S_O4, *chain[:-1]], chain, strict=True)):
            ode[f"do_sensor_lag{i + 1}"] = (u - z) / cls.time_constant_d
        reading = chain[-1]
        if control.noise:
            reading = reading + cls.noise_fraction * DO_SENSOR_RANGE_G_M3[1] * inputs["do_sensor_noise"]
        reading = ca.fmin(DO_SENSOR_RANGE_G_M3[1], ca.fmax(DO_SENSOR_RANGE_G_M3[0], reading))
    command, ode["do_pi_integral"] = pi_law(setpoint, reading, s["do_pi_integral"], control.do_pi)
    kla = {}
    for tank, gain in control.kla_gains:
        target = gain * command
        if control.kla_actuators:
            chain = [s[f"KLa{tank}_actuator_lag{i + 1}"] for i in range(KLA_ACTUATOR.order)]
            for i, (u, z) in enumerate(zip([target, *chain[:-1]], chain, strict=True)):
                ode[f"KLa{tank}_actuator_lag{i + 1}"] = (u - z) / KLA_ACTUATOR.time_constant_d
            target = chain[-1]
        kla[tank] = target
    q_w = inputs["Q_w_timer"]
    if control.q_w_filter_d is not None:
        ode["Q_w_filter"] = (q_w - s["Q_w_filter"]) / control.q_w_filter_d
        q_w = s["Q_w_filter"]
    outputs = [kla[3], kla[4], kla[5], q_w, reading, setpoint - reading, command, setpoint, signals["S_NH5"]]
    return LoopExpressions(KLa_d=kla, Q_w_m3_d=q_w, ode=[ode[n] for n in names], outputs=outputs)


def bsm2_noise(days: float, sensor_class: str = "A") -> np.ndarray:
    """The BSM2 noise of a sensor of ``sensor_class`` over [0, ``days``] in 1-min samples: the official
    BSM1 table's column of that class, repeated every 14 d (each repetition without its last row, as the
    official BSM2 set-up extends it, ``../shared/data/bsm2/README.md``) [-, standard normal]."""
    table = official_noise_table()
    col = table[:-1, OFFICIAL_NOISE_COLUMN[sensor_class] - 1]
    per_day = int(round(24 * 60 / NOISE_SAMPLE_MIN))
    n = int(round(days * per_day)) + 1
    return np.tile(col, n // col.size + 1)[:n]


def loop_steady_state(control: BSM2Control, KLa4_d: float, nh4_integral: float = 0.0) -> np.ndarray:
    """The loop's states at a steady state where the command is ``KLa4_d`` [1/d] and the DO sits at its
    set-point: the PI's integral, the sensor at the set-point, the actuators at their KLa, the filter at
    the timer's first flow, the cascade's integral ``nh4_integral`` [g O2/m3]."""
    out = []
    for n in control.state_names:
        if n == "do_pi_integral":
            out.append(KLa4_d - control.do_pi.offset)
        elif n == "nh4_pi_integral":
            out.append(nh4_integral)
        elif n.startswith("do_sensor"):
            out.append(control.do_setpoint_g_m3)
        elif n.startswith("KLa"):
            tank = int(n[3])
            out.append(dict(control.kla_gains)[tank] * KLa4_d)
        else:
            out.append(control.q_w_schedule[0][1])
    return np.array(out, float)


def open_loop_line(line, control: BSM2Control, KLa4_d: float):
    """The line's parameters with the loop's KLa for a command ``KLa4_d`` [1/d] and the timer's first Q_w:
    the open-loop plant that the closed loop's steady state is."""
    kla = list(line.KLa_d)
    for tank, gain in control.kla_gains:
        kla[tank - 1] = gain * KLa4_d
    return dataclasses.replace(line, KLa_d=tuple(kla), Q_w_m3_d=control.q_w_schedule[0][1])


__all__ = ["BSM2Control", "BSM2_DO_PI", "Q_W_SCHEDULE", "KLA_GAINS", "CL_IDEAL", "CL", "CONTROL_OUTPUT_NAMES",
           "LoopExpressions", "loop_expressions", "loop_steady_state", "open_loop_line", "bsm2_noise"]
