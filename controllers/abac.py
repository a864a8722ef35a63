"""Ammonia-based aeration control (ABAC) of tank 5: the controllers that switch the plant's ammonium
cascade on (``plant.instrumentation.loops.AmmoniaCascade``, a local loop of the integrated system), and its tuning
with the DO-loop study's tools (FOPDT fit, SIMC, margins with python-control).

The cascade: a PI on the tank-5 NH4 sensor sets the tank-5 DO set-point within [0.5, 3] g O2/m3
(back-calculation anti-windup), and the tank-5 DO loop follows it; ABAC+FF adds a static feedforward
of the influent ammonium load Q_in * S_NH,in (influent flow and NH4 sensors). The nitrate loop of
tank 2 keeps its BSM1 default (1 g N/m3).

Choices made here:
- tuning (``tune_abac``): the FOPDT is fitted to the NH4 response, as its sensor reads it, to a DO
  set-point step of +``do_step_g_m3`` with the tank-5 DO loop closed, from the steady state at
  ``operating_do_g_m3`` on the mean of the official dry-weather file; SIMC with tau_c =
  ``tau_c_per_theta`` * theta gives K and Ti, the tracking time is Ti / 2 (``controllers.tuning.simc_pi``);
  the PI's offset is the operating DO, so its integral is zero at the operating point. The margins are
  those of the PI on the fitted FOPDT (its dead time exact in the frequency response);
- the feedforward gain is the DO set-point change [g O2/m3] per unit of relative load that the
  cascade itself (without feedforward) settles at after a step of ``ff_load_step`` in the influent
  NH4 from the operating point, after ``ff_test_d`` days (long for the cascade, short for the
  biomass); the reference load is the flow-weighted mean NH4 load of the dry-weather file [kg N/d];
- the influent NH4 sensor of the sensor case is class B0 (as the plant's other NH4 sensor), range
  0-100 g N/m3 (``INFLUENT_NH4_SENSOR``).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import control
import numpy as np

from plant.bsm1.simulator import PlantSetup
from plant.bsm1.steady_state import steady_state
from plant.infrastructure.checks import check_fields
from plant.inputs.influent import OFFICIAL_DATA_DIR, Influent, read_influent
from plant.instrumentation.handles import check_do_tanks
from plant.instrumentation.loops import AmmoniaCascade, LocalLoops, PIParameters
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP, DO_SETPOINT_RANGE_G_M3, Operation
from plant.instrumentation.sensors import BSM1_NOISE_FREE, Sensor
from plant.simulation.contract import FixedOperation
from plant.simulation.loop import simulate
from plant.units.components import COMPONENTS

from .tuning import FOPDT, fit_fopdt, loop_metrics, pi_tf, simc_pi

INFLUENT_NH4_SENSOR = Sensor("influent.S_NH", "B0", 0.0, 100.0)
"""The influent ammonium sensor of the feedforward (class B0, 0-100 g N/m3)."""
ABAC_SENSORS = BSM1_NOISE_FREE.with_sensor(INFLUENT_NH4_SENSOR)
"""The BSM1 sensors and KLa5 actuator without noise, plus the influent NH4 sensor."""
NH4_SIGNAL = "tank5.S_NH"


@dataclass(frozen=True)
class ABACSettings:
    """The ammonia-based aeration control's set-points.

    Attributes:
        nh4_setpoint_g_m3: The tank-5 ammonium set-point of the cascade [g N/m3] (default 2.5: between the
            set-points measured, 1.5 to 3, where the cascade lowers the aeration energy of the BSM1 default
            in dry weather and storm).
        nitrate_setpoint_g_m3: The tank-2 nitrate loop's set-point [g N/m3] (BSM1 default 1).
        tanks: The aerated tanks whose DO set-point the cascade sets, (5,) or (3, 4, 5): the plant's cascade
            must be for the same tanks (``AmmoniaCascade.tanks``).
    """

    nh4_setpoint_g_m3: float = 2.5
    nitrate_setpoint_g_m3: float = 1.0
    tanks: tuple = field(default=(5,), metadata={"store_key": "unless_default"})

    def __post_init__(self):
        check_fields(self, positive=("nh4_setpoint_g_m3", "nitrate_setpoint_g_m3"))
        object.__setattr__(self, "tanks", check_do_tanks(self.tanks, "ABACSettings.tanks"))
        if self.nh4_setpoint_g_m3 > 20:
            raise ValueError(f"ABACSettings.nh4_setpoint_g_m3 must be in (0, 20] g N/m3, "
                             f"got {self.nh4_setpoint_g_m3!r}")



def abac_operation(nh4_setpoint_g_m3: float, feedforward: bool = False, nitrate_setpoint_g_m3: float = 1.0,
                   base: Operation = DEFAULT_CLOSED_LOOP, tanks: tuple = (5,)) -> Operation:
    """The BSM1 default operation with the ammonium cascade on at ``nh4_setpoint_g_m3`` [g N/m3] and the DO
    loops of its ``tanks`` on (the cascade sets their set-point; the one given here holds where it is off)."""
    op = base
    for tank in tanks:
        if op.DO_setpoints_g_m3[tank - 3] is None:
            op = op.with_do_setpoint(2.0, tank)
    return dataclasses.replace(op, NO_setpoint_g_m3=float(nitrate_setpoint_g_m3),
                               NH_setpoint_g_m3=float(nh4_setpoint_g_m3), NH_feedforward=bool(feedforward))


def abac_controller(settings: ABACSettings, feedforward: bool, loops: LocalLoops | None = None) -> FixedOperation:
    """The ABAC (or ABAC+FF) controller: it returns the cascade's operation every decision. ``loops``, the
    plant's local loops if known, must have the cascade (``LocalLoops.nh4_tank5``); a plant without one is
    refused here, and by the simulator at its first step otherwise."""
    if loops is not None and loops.nh4_tank5 is None:
        raise ValueError("abac: the plant has no ammonium cascade; give its PlantSetup "
                         "loops=LocalLoops(nh4_tank5=...) (e.g. controllers.abac.tune_abac(...).cascade)")
    if loops is not None and loops.nh4_tank5.tanks != settings.tanks:
        raise ValueError(f"abac: the plant's cascade sets the DO of tanks {loops.nh4_tank5.tanks}, these settings "
                         f"of tanks {settings.tanks}; tune the cascade for them (tune_abac with ABACTuningSettings"
                         f"(tanks={settings.tanks}))")
    op = abac_operation(settings.nh4_setpoint_g_m3, feedforward, settings.nitrate_setpoint_g_m3,
                        tanks=settings.tanks)
    label = ("ABAC+FF" if feedforward else "ABAC") + (" tanks 3-5" if settings.tanks == (3, 4, 5) else "")
    return FixedOperation(op, name=f"{label} NH4 {settings.nh4_setpoint_g_m3:.2f} g/m3")


@dataclass(frozen=True)
class ABACTuningSettings:
    """How ``tune_abac`` tunes the cascade. The NH4 response to a DO step has a fast part (tank 5's
    hydraulics and nitrification, within about half an hour) and a slow drift over the day through the
    upstream tanks and the recycles: the FOPDT is fitted to the first 4 h, the loop's time scale.

    Attributes:
        operating_do_g_m3: DO set-point of the operating point [g O2/m3].
        do_step_g_m3: The DO set-point step of the test [g O2/m3].
        step_test_d: Its length [d].
        sample_min: The test's sample interval [min].
        tau_c_per_theta: SIMC's closed-loop time constant as a multiple of the fitted dead time [-].
        do_min_g_m3: Lower end of the cascade's DO set-point range [g O2/m3].
        do_max_g_m3: Upper end of the cascade's DO set-point range [g O2/m3].
        ff_load_step: Relative step of the influent NH4 for the feedforward gain [-].
        ff_test_d: How long the cascade settles after it [d].
        tanks: The tanks whose DO set-points the cascade sets, (5,) or (3, 4, 5): the step test steps them
            together.
    """

    operating_do_g_m3: float = 1.0
    do_step_g_m3: float = 0.25
    step_test_d: float = 1.0 / 6.0
    sample_min: float = 1.0
    tau_c_per_theta: float = 1.0
    do_min_g_m3: float = DO_SETPOINT_RANGE_G_M3[0]
    do_max_g_m3: float = DO_SETPOINT_RANGE_G_M3[1]
    ff_load_step: float = 0.1
    ff_test_d: float = 1.0
    tanks: tuple = field(default=(5,), metadata={"store_key": "unless_default"})

    def __post_init__(self):
        object.__setattr__(self, "tanks", check_do_tanks(self.tanks, "ABACTuningSettings.tanks"))
        check_fields(self, positive=("operating_do_g_m3", "do_step_g_m3", "step_test_d", "sample_min",
                                      "tau_c_per_theta", "ff_load_step", "ff_test_d"),
                      nonnegative=("do_min_g_m3",))
        if not (self.do_min_g_m3 < self.operating_do_g_m3 < self.do_max_g_m3 <= 8):
            raise ValueError(f"ABACTuningSettings: need do_min_g_m3 < operating_do_g_m3 < do_max_g_m3 <= 8 g O2/m3, "
                             f"got {self.do_min_g_m3}, {self.operating_do_g_m3}, {self.do_max_g_m3}")


@dataclass(frozen=True, eq=False)
class ABACTuning:
    """What ``tune_abac`` found: the cascade (``cascade``, for ``LocalLoops.nh4_tank5``), the FOPDT of the
    negated NH4 response to the DO set-point [(g N/m3)/(g O2/m3), d, d], the loop's margins (gain margin
    [-], phase margin [deg], crossovers [rad/d], Ms [-]), the operating point's NH4 [g N/m3], the
    reference load [kg N/d], and the step test (t_d [d], dy: negated NH4 deviation [g N/m3])."""

    cascade: AmmoniaCascade
    fopdt: FOPDT
    margins: dict
    operating_nh4_g_m3: float
    reference_load_kg_d: float
    t_d: np.ndarray
    dy_g_m3: np.ndarray


def _measured(result, sim, signal: str) -> np.ndarray:
    """A signal as the plant's sensor reads it without noise: the last filter state of a non-ideal
    sensor, else the true state."""
    inst = sim.instrumentation
    if signal in inst.signals and not inst.sensor(signal).ideal:
        return result.trace(f"sensor.{signal}.{inst.sensor(signal).cls.order}")
    return result.trace(signal)


def _constant(row: np.ndarray, days: float, sample_min: float) -> Influent:
    n = int(round(days * 1440 / sample_min)) + 1
    return Influent(np.arange(n) * sample_min / 1440, np.tile(row, (n, 1)), source="constant influent")


def dry_weather_influent() -> Influent:
    return read_influent(OFFICIAL_DATA_DIR / "dryinfluent.ascii")


def reference_load_kg_d(influent: Influent) -> float:
    """Flow-weighted mean ammonium load Q_in * S_NH,in of an influent [kg N/d]."""
    return float(np.mean(influent.data[:, -1] * influent.data[:, COMPONENTS.index("S_NH")]) / 1000.0)


def fopdt_loop_metrics(model: FOPDT, pi: PIParameters, w_rad_d: np.ndarray | None = None) -> dict:
    """Margins of the PI on the FOPDT k e^(-theta s) / (tau s + 1), its dead time exact (python-control FRD)."""
    w = np.logspace(-1, 5, 4000) if w_rad_d is None else np.asarray(w_rad_d, float)
    s = 1j * w
    resp = np.asarray(pi_tf(pi)(s)).ravel() * model.gain * np.exp(-model.theta_d * s) / (model.tau_d * s + 1)
    return loop_metrics(control.frd(resp, w))


def cascade_pi_from_step(t_d: np.ndarray, dy_g_m3: np.ndarray, settings: ABACTuningSettings) -> tuple:
    """(FOPDT, PIParameters): the FOPDT fitted to the negated NH4 deviation ``dy_g_m3`` [g N/m3] after the
    DO set-point step ``settings.do_step_g_m3`` at t_d = 0 [d], and the SIMC PI of the cascade on it
    (tau_c = ``tau_c_per_theta`` theta; offset the operating DO; output range the DO set-point range)."""
    s = settings
    model = fit_fopdt(t_d, dy_g_m3, s.do_step_g_m3)
    if not (model.gain > 0 and model.theta_d > 0):
        raise ValueError(f"cascade_pi_from_step: the fitted FOPDT {model} needs a positive gain (more DO, less NH4) "
                         "and a positive dead time for SIMC's tau_c = theta rule; check the step test")
    base = PIParameters(K=1.0, Ti_d=1.0, Tt_d=1.0, offset=s.operating_do_g_m3, u_min=s.do_min_g_m3,
                        u_max=s.do_max_g_m3)
    return model, simc_pi(model, s.tau_c_per_theta * model.theta_d, base)


def tune_abac(setup: PlantSetup | None = None, settings: ABACTuningSettings = ABACTuningSettings(),
              influent: Influent | None = None) -> ABACTuning:
    """Tune the ammonium cascade on ``setup``'s plant (default ``PlantSetup()``; its sensors count, a
    cascade it may have is ignored) from the steady state on the mean of ``influent`` (default the
    official dry-weather file)."""
    setup = setup or PlantSetup()
    influent = influent or dry_weather_influent()
    s = settings
    plain = dataclasses.replace(setup, loops=dataclasses.replace(setup.loops, nh4_tank5=None))
    sim = plain.simulator()
    row = influent.data.mean(axis=0)
    op0, op_step = DEFAULT_CLOSED_LOOP, DEFAULT_CLOSED_LOOP
    for tank in s.tanks:  # every tank of the cascade at the operating DO, then stepped together
        op0 = op0.with_do_setpoint(s.operating_do_g_m3, tank)
        op_step = op_step.with_do_setpoint(s.operating_do_g_m3 + s.do_step_g_m3, tank)
    x0 = steady_state(sim, op0, row)
    test = _constant(row, s.step_test_d, s.sample_min)
    stepped = simulate(sim, FixedOperation(op_step), test, x0)
    y = _measured(stepped, sim, NH4_SIGNAL)
    dy = -(y - y[0])  # reverse acting: more DO, less NH4
    model, pi = cascade_pi_from_step(stepped.t_d - stepped.t_d[0], dy, s)
    ref = reference_load_kg_d(influent)
    nh4_op = float(y[0])
    # the feedforward gain: where the cascade alone settles after a step in the influent NH4 load
    with_cascade = dataclasses.replace(plain, loops=dataclasses.replace(plain.loops, nh4_tank5=AmmoniaCascade(
        pi, 0.0, ref, s.tanks)))
    csim = with_cascade.simulator()
    op = abac_operation(nh4_op, tanks=s.tanks)
    xc = steady_state(csim, op, row, x0=np.r_[x0, 0.0])
    row_up = row.copy()
    row_up[COMPONENTS.index("S_NH")] *= 1.0 + s.ff_load_step
    up = simulate(csim, FixedOperation(op), _constant(row_up, s.ff_test_d, 15.0), xc)
    sp = csim.do5_setpoints(up.states, up.operations, up.influent)
    gain = float((sp[-1] - sp[0]) / s.ff_load_step)
    cascade = AmmoniaCascade(pi, gain, ref, s.tanks)
    return ABACTuning(cascade, model, fopdt_loop_metrics(model, pi), nh4_op, ref, stepped.t_d - stepped.t_d[0], dy)


def abac_setup(setup: PlantSetup, cascade: AmmoniaCascade) -> PlantSetup:
    """``setup`` with the ammonium cascade ``cascade`` among its local loops."""
    return dataclasses.replace(setup, loops=dataclasses.replace(setup.loops, nh4_tank5=cascade))


__all__ = ["ABACSettings", "ABACTuning", "ABACTuningSettings", "ABAC_SENSORS", "INFLUENT_NH4_SENSOR",
           "abac_controller", "abac_operation", "abac_setup", "cascade_pi_from_step", "fopdt_loop_metrics",
           "reference_load_kg_d", "tune_abac"]
