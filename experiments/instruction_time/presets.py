"""Named presets of the study's environment: settings data, so the store keeps their runs apart.

- ``paper``: the ITPI authors' set-up as far as it is public (``../shared/refs/operation_cost.md``
  sections 2 and 3): 14-day weather blocks, each one whole official BSM1 influent file (shipped with
  the package, ``plant/data/bsm1``), after their 112-day warm-up (84 d of the constant influent, then
  28 d of dry files; the random weather starts at day 112); their agent model's cost form (sludge
  from concentrations / 1000, fines / 10, N_tot fine limit 12 g N/m3); the agent's state NH4 and O2
  of tank 5 as the paper's text says; decisions every 15 min.
- ``daily``: the set-up of the first version of this study: one weather label per day on the built-in
  BSM1-calibrated influent, no warm-up, the consistent cost form.

Choices the authors' material leaves open, made here:
- the time axis counts the warm-up: the 730 days of a run start with it, as the paper's "day 406"
  weather change falls on a block boundary only then (406 = 112 + 21 x 14); the instruction time
  counts from day 0, and the operator (and an instructing operator) holds its dry set-point during
  the warm-up, labelled dry;
- every run starts from the steady state of the constant influent with the tank-5 DO loop at
  1.2 g O2/m3 (the operator's dry set-point).

``paper_departures(settings)`` lists what remains different from the authors' public model; the report
prints it.
"""
from __future__ import annotations

from plant.cost import CostParameters
from plant.weather import WeatherSettings

from .settings import StudySettings

PAPER_WARMUP_CONSTANT_D = 84  # 6 blocks of 14 d on the constant influent (the public Python port)
PAPER_WARMUP_DRY_D = 28       # then 2 blocks of dry weather: random weather from day 112

PRESETS = {
    "paper": StudySettings(weather=WeatherSettings(block_days=14), official_influent=True,
                           warmup_constant_d=PAPER_WARMUP_CONSTANT_D, warmup_dry_d=PAPER_WARMUP_DRY_D,
                           cost=CostParameters.of_form("authors_fines_div10"), preset="paper"),
    "daily": StudySettings(preset="daily"),
}
"""The presets by name."""


def paper_departures(settings: StudySettings) -> list[str]:
    """What of ``settings`` remains different from the authors' public model, one sentence each."""
    do = settings.plant.loops.do_tank5
    lines = [
        f"KLa5 limited to {do.u_max:g} 1/d by the DO loop (BSM1: 360); the authors' blower limits it to about "
        "240 1/d.",
        *PAPER_DEPARTURES,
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


PAPER_DEPARTURES = (
    "Aeration energy from the BSM1 KLa formula; the authors compute it from the blower air flow.",
    "The BSM1 DO and nitrate PI tunings on ideal signals; the authors' DO loop acts on a class-A sensor "
    "signal through KLa actuator dynamics, and their agent reads sensors (class A O2, class B nitrate).",
    "Decisions every 15 min (the influent files' grid); the authors' public model samples every 14 min.",
    "The cost is summed per 15-min step (trapezoid of its rates); the authors smooth it with an "
    "exponential moving average before plotting, which changes figures, not totals.",
)


def preset(name: str) -> StudySettings:
    """The ``StudySettings`` of preset ``name``; an unknown name lists the valid ones."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; expected one of {list(PRESETS)}") from None


__all__ = ["PRESETS", "preset", "paper_departures", "PAPER_DEPARTURES", "PAPER_WARMUP_CONSTANT_D", "PAPER_WARMUP_DRY_D"]
