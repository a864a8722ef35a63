"""The rule-based operator of the ITPI paper: a DO set-point per weather, nothing else."""
from __future__ import annotations


from plant.system import DEFAULT_CLOSED_LOOP, Operation

from .base import Observation

PAPER_SETPOINTS_G_M3 = (("dry", 1.20), ("rain", 1.85), ("storm", 1.50))
"""The paper's 'optimal' DO set-points of tank 5 per weather, g O2/m3."""


class Operator:
    """Sets the DO set-point of tank 5 from the current weather (the only controller that sees it).

    setpoints_g_m3: (weather, set-point [g O2/m3]) pairs; base: the operation whose DO set-point
    is replaced (default: BSM1 default control, nitrate loop at 1 g N/m3).
    """

    def __init__(self, setpoints_g_m3=PAPER_SETPOINTS_G_M3, base: Operation = DEFAULT_CLOSED_LOOP,
                 name: str = "operator"):
        self.setpoints = dict(setpoints_g_m3)
        missing = {"dry", "rain", "storm"} - set(self.setpoints)
        if missing:
            raise ValueError(f"Operator: set-points missing for weather {sorted(missing)}")
        for w, sp in self.setpoints.items():
            if not 0 < float(sp) <= 8:
                raise ValueError(f"Operator: set-point for {w!r} must be in (0, 8] g O2/m3, got {sp!r}")
        self.base = base
        self.name = name
        self._ops = {w: base.with_do_setpoint(sp) for w, sp in self.setpoints.items()}

    def reset(self, *, seed: int | None = None) -> None:
        pass

    def setpoint_for(self, weather: str) -> float:
        try:
            return self.setpoints[weather]
        except KeyError:
            raise ValueError(f"Operator: unknown weather {weather!r}; expected one of "
                             f"{sorted(self.setpoints)}") from None

    def act(self, obs: Observation) -> tuple[Operation, dict]:
        if obs.weather is None:
            raise ValueError("Operator: the observation carries no weather; give simulate() an "
                             "influent with weather labels (e.g. plant.weather.weather_influent)")
        self.setpoint_for(obs.weather)
        return self._ops[obs.weather], {"DO_setpoint_g_m3": self.setpoints[obs.weather]}


def with_setpoints(operator: Operator, **setpoints) -> Operator:
    """A copy of ``operator`` with some weather set-points replaced (e.g. dry=1.0)."""
    return Operator(dict(operator.setpoints, **setpoints), operator.base, operator.name)


__all__ = ["Operator", "PAPER_SETPOINTS_G_M3", "with_setpoints"]
