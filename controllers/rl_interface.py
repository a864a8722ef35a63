"""The observation and action vectors of a plant ``Observation``: what a Gymnasium agent sees and does.

``Interface`` maps what ``simulate`` hands a controller (``plant.control.Observation``) to one flat
float64 observation vector (measured signals, optionally the weather one-hot and the coming hours'
prices) and an action (an index into DO set-points, or the DO set-point itself) to an ``Operation``.
The Gymnasium environment (``experiments.gym``) and the controllers that run a Gymnasium policy (the
adapters, ``controllers.deep_rl``) build their vectors with it, so a policy sees the same numbers in
a study as in the environment made with the same options.

Choices made here:
- an operation the action space cannot express (another loop changed, a set-point not among the
  discrete ones, outside the box) is an error naming it, never rounded to a near action;
- a box action outside its bounds is clipped to them (as Gymnasium's algorithms expect of a Box).
"""
from __future__ import annotations

import numpy as np

from plant.control import Observation
from plant.influent import WEATHERS
from plant.operation import DEFAULT_CLOSED_LOOP, Operation
from plant.sensors import measurable_signals

from .itpi import ITPISettings
from .nmpc import NMPCSettings

ACTION_KINDS = ("discrete", "box")


def agent_defaults(agent: ITPISettings | None = None) -> tuple[tuple, tuple]:
    """(signals, DO set-points [g O2/m3]) of the ITPI agent ``agent`` (default settings if None)."""
    agent = agent or ITPISettings()
    signals = getattr(agent, "signals", None) or ("tank5.S_NH", "tank5.S_O")
    return tuple(signals), tuple(float(a) for a in agent.actions_g_m3)


class Interface:
    """How the plant's observations and operations map to an environment's observation and action
    vectors; no simulator needed (the adapters use it alone). Arguments are the environment's options
    of the same names; ``base``: the operation whose tank-5 DO set-point the action sets."""

    def __init__(self, signals=None, observe_weather=False, action_space="discrete", setpoints_g_m3=None,
                 setpoint_bounds_g_m3=None, *, agent: ITPISettings | None = None,
                 base: Operation = DEFAULT_CLOSED_LOOP, observe_price_hours: int = 0, tariff=None,
                 owner: str = "the observation interface"):
        self.owner = owner
        from gymnasium import spaces  # the optional extra 'gym': imported only where vectors are made
        default_signals, default_setpoints = agent_defaults(agent)
        signals = default_signals if signals is None else ((signals,) if isinstance(signals, str) else signals)
        try:
            signals = tuple(signals)
        except TypeError:
            raise self._bad("signals", f"expected state names, got {signals!r}") from None
        if not signals:
            raise self._bad("signals", "give at least one state name")
        unknown = [s for s in signals if not (isinstance(s, str) and s in measurable_signals())]
        if unknown:
            raise self._bad("signals", f"unknown signal name(s) {unknown}; a signal is measured by a plant sensor: "
                       f"available names: {', '.join(measurable_signals())}")
        if len(set(signals)) != len(signals):
            raise self._bad("signals", f"names repeat in {list(signals)}")
        if not isinstance(observe_weather, (bool, np.bool_)):
            raise self._bad("observe_weather", f"expected True or False, got {observe_weather!r}")
        if action_space not in ACTION_KINDS:
            raise self._bad("action_space", f"expected one of {list(ACTION_KINDS)}, got {action_space!r}")
        self.signals, self.observe_weather, self.kind, self.base = signals, bool(observe_weather), action_space, base
        h = observe_price_hours
        if isinstance(h, bool) or not isinstance(h, (int, np.integer)) or not 0 <= h <= 24:
            raise self._bad("observe_price_hours", f"expected an integer from 0 to 24 (hours of prices), got {h!r}")
        if h and tariff is None:
            raise self._bad("observe_price_hours", "needs the tariff whose prices to observe")
        self.price_hours, self.tariff = int(h), tariff
        self.observation_names = signals + (tuple(f"weather={w}" for w in WEATHERS) if observe_weather else ())
        self.observation_names += tuple(f"price_EUR_kWh+{k}h" for k in range(self.price_hours))
        self.observation_space = spaces.Box(-np.inf, np.inf, (len(self.observation_names),), np.float64)
        self.setpoints_g_m3, self.bounds_g_m3 = (), None
        if action_space == "discrete":
            if setpoint_bounds_g_m3 is not None:
                raise self._bad("setpoint_bounds_g_m3", "is for action_space='box'; the discrete actions are "
                           "setpoints_g_m3")
            sps = default_setpoints if setpoints_g_m3 is None else setpoints_g_m3
            try:
                sps = tuple(float(x) for x in sps)
            except (TypeError, ValueError):
                raise self._bad("setpoints_g_m3", f"expected DO set-points in g O2/m3, got {sps!r}") from None
            if len(sps) < 1 or len(set(sps)) != len(sps) or not all(0 < x <= 8 for x in sps):
                raise self._bad("setpoints_g_m3", f"expected distinct DO set-points in (0, 8] g O2/m3, got {list(sps)}")
            self.setpoints_g_m3 = sps
            self.action_space = spaces.Discrete(len(sps))
            self._ops = [base.with_do_setpoint(x) for x in sps]
        else:
            if setpoints_g_m3 is not None:
                raise self._bad("setpoints_g_m3",
                                "is for action_space='discrete'; the box's range is setpoint_bounds_g_m3")
            nmpc = NMPCSettings()
            bounds = ((nmpc.setpoint_min_g_m3, nmpc.setpoint_max_g_m3) if setpoint_bounds_g_m3 is None
                      else setpoint_bounds_g_m3)
            try:
                lo, hi = (float(x) for x in bounds)
            except (TypeError, ValueError):
                raise self._bad("setpoint_bounds_g_m3", f"expected (low, high) in g O2/m3, got {bounds!r}") from None
            if not 0 < lo < hi <= 8:
                raise self._bad("setpoint_bounds_g_m3", f"expected 0 < low < high <= 8 g O2/m3, got ({lo}, {hi})")
            self.bounds_g_m3 = (lo, hi)
            self.action_space = spaces.Box(lo, hi, (1,), np.float64)

    def _bad(self, option: str, message: str) -> ValueError:
        return ValueError(f"{self.owner} option {option}: {message}")

    def options(self) -> dict:
        """The options that rebuild this interface (plain data: saved beside a trained policy)."""
        return {"signals": list(self.signals), "observe_weather": self.observe_weather, "action_space": self.kind,
                "setpoints_g_m3": list(self.setpoints_g_m3) if self.kind == "discrete" else None,
                "setpoint_bounds_g_m3": list(self.bounds_g_m3) if self.kind == "box" else None,
                "observe_price_hours": self.price_hours}

    def observe(self, obs: Observation) -> np.ndarray:
        """The observation vector of a plant Observation (signals, then the weather one-hot)."""
        vec = np.array([obs.measured(s) for s in self.signals], float)
        if self.observe_weather:
            if obs.weather not in WEATHERS:
                raise ValueError(f"{self.owner}: observe_weather=True but the influent has no weather label here "
                                 f"(got {obs.weather!r})")
            vec = np.concatenate([vec, [1.0 if obs.weather == w else 0.0 for w in WEATHERS]])
        if self.price_hours:
            times = float(obs.t_d) + np.arange(self.price_hours) / 24.0
            vec = np.concatenate([vec, np.atleast_1d(self.tariff.price_at(times))])
        return vec

    def operation(self, action) -> tuple[Operation, float]:
        """(Operation, DO set-point [g O2/m3]) of an action; an invalid action raises ValueError."""
        if self.kind == "discrete":
            a = np.asarray(action)
            if a.ndim != 0 or not np.issubdtype(a.dtype, np.integer) or not 0 <= int(a) < len(self._ops):
                raise ValueError(f"{self.owner}: action must be an integer 0..{len(self._ops) - 1} (index into "
                                 f"setpoints_g_m3 {list(self.setpoints_g_m3)}), got {action!r}")
            return self._ops[int(a)], self.setpoints_g_m3[int(a)]
        raw = np.asarray(action)
        if raw.dtype.kind not in "iuf":  # a string such as '1.5' is not a set-point
            raise ValueError(f"{self.owner}: action must be one finite DO set-point [g O2/m3] as a number, "
                             f"got {action!r}")
        a = raw.astype(float).reshape(-1)
        if a.size != 1 or not np.isfinite(a[0]):
            raise ValueError(f"{self.owner}: action must be one finite DO set-point [g O2/m3], got {action!r}")
        sp = float(min(max(a[0], self.bounds_g_m3[0]), self.bounds_g_m3[1]))
        return self.base.with_do_setpoint(sp), sp

    def action_of(self, operation: Operation, who: str = "the controller"):
        """The action that makes ``operation``; ValueError where this action space cannot express it."""
        sp = operation.DO_setpoints_g_m3[2]
        if sp is None or operation != self.base.with_do_setpoint(sp):
            raise ValueError(f"{who} returned {operation}, which the action space of {self.owner} cannot express: it "
                             f"sets only the tank-5 DO set-point of {self.base}")
        if self.kind == "discrete":
            if sp not in self.setpoints_g_m3:
                raise ValueError(f"{who} chose the DO set-point {sp} g O2/m3, not one of setpoints_g_m3 "
                                 f"{list(self.setpoints_g_m3)}; make the environment with those set-points or "
                                 "action_space='box'")
            return self.setpoints_g_m3.index(sp)
        lo, hi = self.bounds_g_m3
        if not lo <= sp <= hi:
            raise ValueError(f"{who} chose the DO set-point {sp} g O2/m3, outside setpoint_bounds_g_m3 ({lo}, {hi})")
        return np.array([sp], np.float64)


__all__ = ["Interface", "agent_defaults", "ACTION_KINDS"]
