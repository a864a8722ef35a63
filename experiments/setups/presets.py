"""Named presets of the study's environment: settings data, so the store keeps their runs apart.

- ``paper``: the ITPI authors' set-up as far as it is public (the paper, Hernandez-del-Olmo et al., and
  their public Modelica models of the agent, the operator and the random weather): 14-day weather
  blocks, each one whole official BSM1 influent file (shipped with the package, ``plant/data/bsm1``),
  after their 112-day warm-up (84 d of the constant influent, then
  28 d of dry files; the random weather starts at day 112); their agent model's cost form (sludge
  from concentrations / 1000, fines / 10, N_tot fine limit 12 g N/m3); the agent's state NH4 and O2
  of tank 5 as the paper's text says; decisions every 15 min; their sensors (``AUTHORS_SENSORS``): the
  DO loop and the agent's O2 on a class-A DO sensor in tank 5, the KLa5 actuator dynamics, the
  nitrate loop (and the authors' 'nh' wiring) on a class-B nitrate sensor in tank 2, the agent's
  NH4 on a class-B sensor in tank 5.
- ``daily``: a simpler set-up: one weather label per day on the built-in
  BSM1-calibrated influent, no warm-up, the consistent cost form; the same sensors.
- ``scoreboard``: the BSM1 scoreboard's plant in the ``paper`` preset's weather: the BSM1 sensors and
  KLa5 actuator with seeded noise (``plant.instrumentation.sensors.BSM1``; the scoreboard scores with the
  official noise file), the 14-day blocks of the official files after the same warm-up, the consistent
  cost form: where an agent on every handle trains for the scoreboard (its episodes are the scoreboard's
  three files in random order, as every BSM1 controller is tuned on them; the noise differs).

Choices the authors' material leaves open, made here:
- the time axis counts the warm-up: the 730 days of a run start with it, as the paper's "day 406"
  weather change falls on a block boundary only then (406 = 112 + 21 x 14); the instruction time
  counts from day 0, and the operator (and an instructing operator) holds its dry set-point during
  the warm-up, labelled dry;
- every run starts from the steady state of the constant influent with the tank-5 DO loop at
  1.2 g O2/m3 (the operator's dry set-point);
- the sensors have the BSM1 dynamics (class A: T90 1 min; class B as the continuous BSM1 class B0:
  T90 10 min; ranges 0-10 g O2/m3 and 0-20 g N/m3) but no measurement noise: the authors' public
  material does not say that theirs are noisy, and with the BSM1 noise the plant runs about 5 times
  slower (``--sensors authors_noisy`` adds it; ``--sensors ideal`` is the ideal-signal variant);
- an effluent NH4 sensor (class B0, 0-20 g N/m3) is there too, for the ablation's ``effluent`` state
  cell: a sensor no loop acts on changes no number, and one plant for all state cells lets them share
  their baseline runs.

``paper_departures(settings)`` lists what remains different from the authors' public model; the report
prints it.
"""
from __future__ import annotations

import dataclasses

from plant.bsm1.simulator import PlantSetup
from plant.economics.cost import CostParameters
from plant.inputs.weather import WeatherSettings
from plant.instrumentation.sensors import BSM1, BSM1_NOISE_FREE, IDEAL, Instrumentation, Sensor
from plant.simulation.solver import FixedStep, SolverSettings

from .itpi import ITPIStudySettings

PAPER_WARMUP_CONSTANT_D = 84  # 6 blocks of 14 d on the constant influent (the public Python port)
PAPER_WARMUP_DRY_D = 28       # then 2 blocks of dry weather: random weather from day 112

AUTHORS_SENSORS = Instrumentation(
    sensors=(Sensor("tank5.S_O", "A", 0.0, 10.0),             # the DO loop's and the agent's O2 (class A)
             Sensor("tank2.S_NO", "B0", 0.0, 20.0),           # the nitrate loop's; the authors' 'nh' input
             Sensor("tank5.S_NH", "B0", 0.0, 20.0),           # the agent's NH4, as the paper's text says
             Sensor("settler.layer1.S_NH", "B0", 0.0, 20.0)),  # the ablation's effluent state cell
    kla_actuator_tanks=(5,), noise=False)
"""The sensors and actuator of the authors' set-up (their public Modelica model: a class-A DO sensor,
class-B nitrate and NH4 sensors, the KLa5 actuator), without noise."""
SENSOR_SETS = {"authors": AUTHORS_SENSORS, "authors_noisy": dataclasses.replace(AUTHORS_SENSORS, noise=True),
               "bsm1": BSM1, "bsm1_noise_free": BSM1_NOISE_FREE, "ideal": IDEAL}
"""``--sensors``: a plant's instrumentation by name, for every study. authors (the ITPI presets'): the
authors' sensors without noise; authors_noisy: with the BSM1 noise (2.5 % of the upper range limit);
bsm1 (the controller comparison's default): the BSM1 sensors, KLa5 actuator and noise; bsm1_noise_free:
their dynamics without noise; ideal: every controller reads true values (the BSM1 ideal case)."""
ITPI_SENSOR_SETS = ("authors", "authors_noisy", "ideal")
"""The sets the ITPI studies offer (their agents read the authors' signals)."""
COMPARISON_SENSOR_SETS = ("bsm1", "bsm1_noise_free", "ideal")
"""The sets the controller comparison offers (its supervisory controllers read the BSM1 sensors)."""
STUDY_SOLVER = SolverSettings(fixed_step=FixedStep())
"""How the studies integrate: RK4 with 90 steps per 15-min interval, chosen by measurement
(``python -m experiments.benchmark --noise``): on the authors' sensors about 1.7 times CVODES' speed,
with the BSM1 noise about 9 times, the indices within 3e-5 of CVODES' on every case of the validation
(``tests/test_integration_methods.py``), the steps at half RK4's stability limit
(``python -m experiments.benchmark --stability``). The validation keeps CVODES as its reference."""
SENSORS_PLANT = PlantSetup(instrumentation=AUTHORS_SENSORS, solver=STUDY_SOLVER)

PRESETS = {
    "paper": ITPIStudySettings(weather=WeatherSettings(block_days=14), official_influent=True,
                           warmup_constant_d=PAPER_WARMUP_CONSTANT_D, warmup_dry_d=PAPER_WARMUP_DRY_D,
                           cost=CostParameters.of_form("authors_fines_div10"), plant=SENSORS_PLANT, preset="paper"),
    "daily": ITPIStudySettings(plant=SENSORS_PLANT, preset="daily"),
    "scoreboard": ITPIStudySettings(weather=WeatherSettings(block_days=14), official_influent=True,
                                    warmup_constant_d=PAPER_WARMUP_CONSTANT_D, warmup_dry_d=PAPER_WARMUP_DRY_D,
                                    plant=PlantSetup(instrumentation=BSM1, solver=STUDY_SOLVER), preset="scoreboard"),
}
"""The presets by name."""


def paper_departures(settings: ITPIStudySettings) -> list[str]:
    """What of ``settings`` remains different from the authors' public model, one sentence each."""
    do = settings.plant.loops.do_tank5
    inst = settings.plant.instrumentation
    lines = [
        f"KLa5 limited to {do.u_max:g} 1/d by the DO loop (BSM1: 360); the authors' blower limits it to about "
        "240 1/d.",
        *PAPER_DEPARTURES,
        sensor_departure(inst),
        "The operator follows the paper's weather rule (" + ", ".join(
            f"{w} {sp:.2f}" for w, sp in settings.operator_settings().setpoints_g_m3.items())
        + " g/m3); the authors' committed operator model holds 1.85 g/m3 (its weather rule is commented out)."]
    agent = settings.agent_settings()
    if agent is not None and agent.state != "authors_wiring":
        lines.append(f"The agent reads {agent.location.description} (the paper's text: NH4 and O2); the authors' "
                     "public agent model wires its 'nh' input to the tank-2 nitrate sensor (the ablation runs that "
                     "wiring too).")
    if settings.cost.form != "authors_fines_div10":
        lines.append(f"Cost form {settings.cost.form}, not the authors' agent model's authors_fines_div10.")
    if not settings.official_influent or settings.weather.block_days != 14 or settings.warmup_d != 112:
        lines.append("Weather not in 14-day blocks of whole official files after a 112-day warm-up.")
    return lines


def sensor_departure(inst: Instrumentation) -> str:
    """How the sensors of ``inst`` differ from the authors' (one sentence)."""
    if inst == AUTHORS_SENSORS:
        return ("The authors' sensors with the BSM1 dynamics (class B as the continuous class B0) and without noise: "
                "their material does not say whether theirs are noisy (--sensors authors_noisy adds the BSM1 noise).")
    if inst == SENSOR_SETS["authors_noisy"]:
        return ("The authors' sensors with the BSM1 dynamics (class B as the continuous class B0) and the BSM1 noise "
                "(their material does not say whether theirs are noisy).")
    if inst.ideal:
        return ("Ideal signals: the DO and nitrate loops and the agent read true values; the authors' DO loop acts on "
                "a class-A sensor signal through KLa actuator dynamics, and their agent reads sensors (class A O2, "
                "class B nitrate).")
    return ("Sensors other than the authors' (class A O2 and class B nitrate, KLa actuator dynamics): "
            + inst.describe() + ".")


PAPER_DEPARTURES = (
    "Aeration energy from the BSM1 KLa formula; the authors compute it from the blower air flow.",
    "Decisions every 15 min (the influent files' grid); the authors' public model samples every 14 min.",
    "The cost is summed per 15-min step (trapezoid of its rates); the authors smooth it with an "
    "exponential moving average before plotting, which changes figures, not totals.",
)


def preset(name: str, solver: SolverSettings | None = None) -> ITPIStudySettings:
    """The ``ITPIStudySettings`` of preset ``name``, its plant integrated by ``solver`` where given; an
    unknown name lists the valid ones."""
    try:
        found = PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; expected one of {list(PRESETS)}") from None
    if solver is None:
        return found
    return dataclasses.replace(found, plant=dataclasses.replace(found.plant, solver=solver))


__all__ = ["PRESETS", "preset", "STUDY_SOLVER", "paper_departures", "PAPER_DEPARTURES", "AUTHORS_SENSORS",
           "SENSOR_SETS", "ITPI_SENSOR_SETS", "COMPARISON_SENSOR_SETS", "SENSORS_PLANT", "sensor_departure",
           "PAPER_WARMUP_CONSTANT_D", "PAPER_WARMUP_DRY_D"]
