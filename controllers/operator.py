"""The rule-based operator of the ITPI paper: a DO set-point per weather, nothing else."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from plant.inputs.influent import WEATHERS
from plant.instrumentation.handles import check_do_tanks
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP, Operation
from plant.simulation.contract import Observation


@dataclass(frozen=True)
class OperatorSettings:
    """The DO set-point per weather of tank 5 (the paper's operator) or of every aerated tank; the
    defaults are the paper's 'optimal' ones.

    Attributes:
        dry_g_m3: In dry weather [g O2/m3] (1.20).
        rain_g_m3: In rain [g O2/m3] (1.85).
        storm_g_m3: In a storm [g O2/m3] (1.50).
        tanks: The aerated tanks whose DO loops follow it: (5,), as in the paper (tanks 3 and 4 at the BSM1
            KLa of 240 1/d), or (3, 4, 5).
    """

    dry_g_m3: float = 1.20
    rain_g_m3: float = 1.85
    storm_g_m3: float = 1.50
    tanks: tuple = field(default=(5,), metadata={"store_key": "unless_default"})

    def __post_init__(self):
        object.__setattr__(self, "tanks", check_do_tanks(self.tanks, "OperatorSettings.tanks"))
        for w in WEATHERS:
            sp = getattr(self, f"{w}_g_m3")
            if not (isinstance(sp, (int, float)) and 0 < sp <= 8):
                raise ValueError(f"OperatorSettings.{w}_g_m3 must be in (0, 8] g O2/m3, got {sp!r}")

    def setpoint(self, weather: str) -> float:
        if weather not in WEATHERS:
            raise ValueError(f"Operator: unknown weather {weather!r}; expected one of {list(WEATHERS)}")
        return float(getattr(self, f"{weather}_g_m3"))

    @property
    def setpoints_g_m3(self) -> dict:
        return {w: self.setpoint(w) for w in WEATHERS}


PAPER_SETPOINTS = OperatorSettings()
"""The paper's set-points."""


class Operator:
    """Sets the DO set-point of tank 5 (or of every aerated tank) from the current weather (the only
    controller that sees it).

    settings: ``OperatorSettings`` (or a {weather: set-point [g O2/m3]} dict with all three weathers);
    base: the operation whose DO set-point is replaced (default: BSM1 default control, nitrate loop
    at 1 g N/m3).
    """

    def __init__(self, settings: OperatorSettings | dict | None = None, base: Operation = DEFAULT_CLOSED_LOOP,
                 name: str = "operator"):
        if isinstance(settings, dict):
            missing = set(WEATHERS) - set(settings)
            if missing:
                raise ValueError(f"Operator: set-points missing for weather {sorted(missing)}")
            settings = OperatorSettings(**{f"{w}_g_m3": float(settings[w]) for w in WEATHERS})
        self.settings = settings or OperatorSettings()
        self.setpoints = self.settings.setpoints_g_m3
        self.base = base
        self.name = name
        self._ops = {}
        for w, sp in self.setpoints.items():
            op = base
            for tank in self.settings.tanks:
                op = op.with_do_setpoint(sp, tank)
            self._ops[w] = op
        self.handles = tuple(f"DO{t}" for t in self.settings.tanks)

    def reset(self, *, seed: int | None = None) -> None:
        pass

    def setpoint_for(self, weather: str) -> float:
        return self.settings.setpoint(weather)

    def act(self, obs: Observation) -> tuple[Operation, dict]:
        if obs.weather is None:
            raise ValueError("Operator: the observation carries no weather; give simulate() an "
                             "influent with weather labels (e.g. plant.inputs.weather.weather_influent)")
        sp = self.setpoint_for(obs.weather)
        return self._ops[obs.weather], {"DO_setpoint_g_m3": sp}


def with_setpoints(operator: Operator, **setpoints) -> Operator:
    """A copy of ``operator`` with some weather set-points replaced (e.g. dry=1.0)."""
    changes = {f"{w}_g_m3": float(v) for w, v in setpoints.items()}
    return Operator(dataclasses.replace(operator.settings, **changes), operator.base, operator.name)


__all__ = ["Operator", "OperatorSettings", "PAPER_SETPOINTS", "WEATHERS", "with_setpoints"]
