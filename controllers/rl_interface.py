"""The observation and action vectors of a plant ``Observation``: what a Gymnasium agent sees and does.

``Interface`` maps what ``simulate`` hands a controller (``plant.simulation.contract.Observation``) to one flat
float64 observation vector (measured signals, optionally the weather one-hot and the coming hours'
prices) and an action (an index into DO set-points, or the DO set-point itself) to an ``Operation``.
The Gymnasium environment (``experiments.gym``) and the controllers that run a Gymnasium policy (the
adapters, ``controllers.deep_rl``) build their vectors with it, so a policy sees the same numbers in
a study as in the environment made with the same options.

A box action may set more than the tank-5 DO set-point (``handles``, as the BSM1 deep-RL literature's
agents act: the DO set-points of tanks 3-5, the internal recycle Q_a, the return and waste sludge flows
Q_r and Q_w); the observation may add the time of day (``observe_time_of_day``). A ``blind`` interface
observes a constant (1,): the best policy an agent can learn on it is a constant action, the sanity
floor of a deep-RL training (it must find the best constant set-point).

Choices made here:
- an operation the action space cannot express (another loop changed, a set-point not among the
  discrete ones, outside the box) is an error naming it, never rounded to a near action;
- a box action outside its bounds is clipped to them (as Gymnasium's algorithms expect of a Box);
- a box over several handles keeps each in its own unit (DO set-points [g O2/m3], flows [m3/d]) with
  its own bounds: the DO handles share ``setpoint_bounds_g_m3``, the flows go from 0 to the plant's
  actuator limits (``plant.bsm1.parameters.ActuatorLimits``); a handle not in ``handles`` keeps the BSM1
  default loop; Q_a set directly switches the nitrate loop off;
- the time of day is observed as its sine and cosine (a 24-h period, continuous at midnight).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from plant.bsm1.parameters import ActuatorLimits
from plant.inputs.influent import WEATHERS
from plant.instrumentation.handles import DEFAULT_HANDLES, decision_key
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP, DO_SETPOINT_RANGE_G_M3, Operation
from plant.instrumentation.sensors import measurable_signals
from plant.simulation.contract import Observation

from .itpi import ITPISettings

ACTION_KINDS = ("discrete", "box")
BOX_HANDLES = ("DO3", "DO4", "DO5", "Q_a", "Q_r", "Q_w")
"""The handles a box action may set (``plant.instrumentation.handles``)."""
MULTI_HANDLES = ("DO3", "DO4", "DO5", "Q_a")
"""The literature's multi-handle set: the DO of every aerated tank and the internal recycle (the
deep-RL agents of Croll et al. 2023, 2024)."""
_LIMITS = ActuatorLimits()
FLOW_BOUNDS_M3_D = {"Q_a": (0.0, _LIMITS.Q_a_max_m3_d), "Q_r": (0.0, _LIMITS.Q_r_max_m3_d),
                    "Q_w": (0.0, _LIMITS.Q_w_max_m3_d)}
"""The box bounds of the flow handles [m3/d]: 0 to the plant's actuator limits."""




def agent_defaults(agent: ITPISettings | None = None) -> tuple[tuple, tuple]:
    """(signals, DO set-points [g O2/m3]) of the ITPI agent ``agent`` (default settings if None)."""
    agent = agent or ITPISettings()
    signals = getattr(agent, "signals", None) or ("tank5.S_NH", "tank5.S_O")
    return tuple(signals), tuple(float(a) for a in agent.actions_g_m3)


class OptionError(ValueError):
    """An option of ``InterfaceOptions`` (or of the environment) is invalid; ``option`` names it. Its
    message reads "option NAME: what was expected"; the owner of the options is put in front."""

    def __init__(self, option: str, message: str):
        self.option = option
        super().__init__(f"option {option}: {message}")


def _flag(option: str, v) -> bool:
    if not isinstance(v, (bool, np.bool_)):
        raise OptionError(option, f"expected True or False, got {v!r}")
    return bool(v)


def _numbers(option: str, v, what: str) -> tuple:
    try:
        return tuple(float(x) for x in v)
    except (TypeError, ValueError):
        raise OptionError(option, f"expected {what}, got {v!r}") from None


@dataclass(frozen=True)
class InterfaceOptions:
    """What an agent observes and how its action acts on the plant: the options of the Gymnasium
    environment and of the policy adapters that shape their vectors (``Interface``). Every field is
    checked on construction; an invalid one raises ``OptionError`` naming it.

    Attributes:
        signals: The measured signals that form the observation (None: the ITPI agent's, NH4 and O2 of
            its tank), each a name of ``plant.instrumentation.sensors.measurable_signals`` that the
            plant has a sensor on.
        observe_weather: Append the weather label one-hot (dry, rain, storm) [-].
        action_space: 'discrete' (an index into ``setpoints_g_m3``) or 'box' (the values themselves,
            clipped to their bounds).
        setpoints_g_m3: The discrete DO set-points [g O2/m3] (None: the ITPI agent's); discrete only.
        setpoint_bounds_g_m3: The box's DO set-point range (low, high) [g O2/m3] (None:
            ``plant.instrumentation.operation.DO_SETPOINT_RANGE_G_M3``); box only.
        observe_price_hours: Append the tariff's energy price [EUR/kWh] now and at the start of each of
            the next hours, this many values (0-24; a day-ahead price is known a day ahead).
        handles: What a box action sets, one value each in its unit (None: ('DO5',)): some of
            ``BOX_HANDLES``, the DO set-points of tanks 3-5 [g O2/m3] and the flows Q_a, Q_r, Q_w [m3/d].
        observe_time_of_day: Append the sine and cosine of the time of day [-].
        blind: Observe the constant (1,) instead: the sanity floor of a training, whose best policy is
            the best constant action.
        normalized_actions: A box action in [-1, 1] per handle, mapped linearly onto the handle's bounds
            (for an algorithm that samples an unsquashed Gaussian, PPO: its initial mean 0 is then the
            middle of the range, not a bound it clips to); box only.
    """

    signals: tuple | None = None
    observe_weather: bool = False
    action_space: str = "discrete"
    setpoints_g_m3: tuple | None = None
    setpoint_bounds_g_m3: tuple | None = None
    observe_price_hours: int = 0
    handles: tuple | None = None
    observe_time_of_day: bool = False
    blind: bool = False
    normalized_actions: bool = False

    def __post_init__(self):
        put = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen: normalised values)
        if self.signals is not None:
            put("signals", self._signals(self.signals))
        for name in ("observe_weather", "observe_time_of_day", "blind", "normalized_actions"):
            put(name, _flag(name, getattr(self, name)))
        if self.action_space not in ACTION_KINDS:
            raise OptionError("action_space", f"expected one of {list(ACTION_KINDS)}, got {self.action_space!r}")
        h = self.observe_price_hours
        if isinstance(h, bool) or not isinstance(h, (int, np.integer)) or not 0 <= h <= 24:
            raise OptionError("observe_price_hours", f"expected an integer from 0 to 24 (hours of prices), got {h!r}")
        put("observe_price_hours", int(h))
        if self.blind and (self.observe_weather or h or self.observe_time_of_day):
            raise OptionError("blind", "observes nothing: it cannot be combined with observe_weather, "
                              "observe_price_hours or observe_time_of_day")
        put("handles", None if self.handles is None else self._handles(self.handles))
        self._check_actions()

    @staticmethod
    def _signals(signals) -> tuple:
        signals = (signals,) if isinstance(signals, str) else signals
        try:
            signals = tuple(signals)
        except TypeError:
            raise OptionError("signals", f"expected state names, got {signals!r}") from None
        if not signals:
            raise OptionError("signals", "give at least one state name")
        unknown = [s for s in signals if not (isinstance(s, str) and s in measurable_signals())]
        if unknown:
            raise OptionError("signals", f"unknown signal name(s) {unknown}; a signal is measured by a plant sensor: "
                              f"available names: {', '.join(measurable_signals())}")
        if len(set(signals)) != len(signals):
            raise OptionError("signals", f"names repeat in {list(signals)}")
        return signals

    def _handles(self, handles) -> tuple:
        names = (handles,) if isinstance(handles, str) else handles
        try:
            names = tuple(names)
        except TypeError:
            raise OptionError("handles", f"expected handle names, some of {', '.join(BOX_HANDLES)}; got "
                              f"{handles!r}") from None
        bad = [n for n in names if n not in BOX_HANDLES]
        if bad or not names or len(set(names)) != len(names):
            raise OptionError("handles", f"expected distinct handle names, some of {', '.join(BOX_HANDLES)}; got "
                              f"{list(names)}")
        names = tuple(h for h in BOX_HANDLES if h in names)
        if names != DEFAULT_HANDLES and self.action_space != "box":
            raise OptionError("handles", f"{list(names)} needs action_space='box' (one value per handle); the "
                              "discrete actions set the tank-5 DO set-point only")
        return names

    def _check_actions(self) -> None:
        if self.action_space == "discrete":
            if self.normalized_actions:
                raise OptionError("normalized_actions", "is for action_space='box'")
            if self.setpoint_bounds_g_m3 is not None:
                raise OptionError("setpoint_bounds_g_m3", "is for action_space='box'; the discrete actions are "
                                  "setpoints_g_m3")
            if self.setpoints_g_m3 is not None:
                sps = _numbers("setpoints_g_m3", self.setpoints_g_m3, "DO set-points in g O2/m3")
                if len(sps) < 1 or len(set(sps)) != len(sps) or not all(0 < x <= 8 for x in sps):
                    raise OptionError("setpoints_g_m3", f"expected distinct DO set-points in (0, 8] g O2/m3, got "
                                      f"{list(sps)}")
                object.__setattr__(self, "setpoints_g_m3", sps)
            return
        if self.setpoints_g_m3 is not None:
            raise OptionError("setpoints_g_m3", "is for action_space='discrete'; the box's range is "
                              "setpoint_bounds_g_m3")
        if self.setpoint_bounds_g_m3 is not None:
            bounds = _numbers("setpoint_bounds_g_m3", self.setpoint_bounds_g_m3, "(low, high) in g O2/m3")
            if len(bounds) != 2:
                raise OptionError("setpoint_bounds_g_m3", f"expected (low, high) in g O2/m3, got {bounds!r}")
            if not 0 < bounds[0] < bounds[1] <= 8:
                raise OptionError("setpoint_bounds_g_m3", f"expected 0 < low < high <= 8 g O2/m3, got {bounds}")
            object.__setattr__(self, "setpoint_bounds_g_m3", bounds)

    @classmethod
    def of(cls, owner: str, **options) -> InterfaceOptions:
        """The options given by name, each checked; an unknown name or an invalid value raises ValueError
        naming ``owner`` and the option."""
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(options) - set(names))
        if unknown:
            raise ValueError(f"{owner}: unknown option(s) {unknown}; valid: {', '.join(names)}")
        try:
            return cls(**options)
        except OptionError as exc:
            raise ValueError(f"{owner} {exc}") from None

    def plain(self) -> dict:
        """The options as plain data (JSON: saved beside a trained policy), the defaults left out."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v != f.default:
                out[f.name] = list(v) if isinstance(v, tuple) else v
        return out


class Interface:
    """How the plant's observations and operations map to an environment's observation and action
    vectors; no simulator needed (the adapters use it alone). ``options``: an ``InterfaceOptions`` (or its
    fields by name); ``agent``: the ITPI agent whose signals and set-points are the defaults; ``base``: the
    operation whose handles the action sets; ``tariff``: the prices ``observe_price_hours`` reads;
    ``owner``: who the options belong to, in every error."""

    def __init__(self, options: InterfaceOptions | None = None, *, agent: ITPISettings | None = None,
                 base: Operation = DEFAULT_CLOSED_LOOP, tariff=None, owner: str = "the observation interface",
                 **fields):
        from gymnasium import spaces  # the optional extra 'gym': imported only where vectors are made
        if options is not None and fields:
            raise TypeError("Interface: give the InterfaceOptions or its fields, not both")
        self.owner = owner
        opts = options if options is not None else InterfaceOptions.of(owner, **fields)
        self.options_given = opts
        default_signals, default_setpoints = agent_defaults(agent)
        self.signals = default_signals if opts.signals is None else opts.signals
        self.observe_weather, self.kind, self.base = opts.observe_weather, opts.action_space, base
        if opts.observe_price_hours and tariff is None:
            raise self._bad("observe_price_hours", "needs the tariff whose prices to observe")
        self.price_hours, self.tariff = opts.observe_price_hours, tariff
        self.observe_time_of_day, self.blind = opts.observe_time_of_day, opts.blind
        self.handles = DEFAULT_HANDLES if opts.handles is None else opts.handles
        self.observation_names = (("constant",) if self.blind else self.signals) + (
            tuple(f"weather={w}" for w in WEATHERS) if self.observe_weather else ()) + tuple(
            f"price_EUR_kWh+{k}h" for k in range(self.price_hours)) + (
            ("time_of_day_sin", "time_of_day_cos") if self.observe_time_of_day else ())
        self.observation_space = spaces.Box(-np.inf, np.inf, (len(self.observation_names),), np.float64)
        self.setpoints_g_m3, self.bounds_g_m3, self.normalized = (), None, False
        if self.kind == "discrete":
            self.setpoints_g_m3 = default_setpoints if opts.setpoints_g_m3 is None else opts.setpoints_g_m3
            self.action_space = spaces.Discrete(len(self.setpoints_g_m3))
            self._ops = [base.with_do_setpoint(x) for x in self.setpoints_g_m3]
        else:
            lo, hi = self.bounds_g_m3 = (DO_SETPOINT_RANGE_G_M3 if opts.setpoint_bounds_g_m3 is None
                                          else opts.setpoint_bounds_g_m3)
            low = [FLOW_BOUNDS_M3_D[h][0] if h.startswith("Q") else lo for h in self.handles]
            high = [FLOW_BOUNDS_M3_D[h][1] if h.startswith("Q") else hi for h in self.handles]
            self.normalized = opts.normalized_actions
            self.low, self.high = np.array(low, float), np.array(high, float)  # the handles' own bounds
            n = len(self.handles)
            self.action_space = (spaces.Box(-np.ones(n), np.ones(n), (n,), np.float64) if self.normalized
                                 else spaces.Box(self.low, self.high, (n,), np.float64))

    @property
    def multi(self) -> bool:
        """True where the action sets more than the tank-5 DO set-point."""
        return self.handles != DEFAULT_HANDLES

    def _bad(self, option: str, message: str) -> ValueError:
        return ValueError(f"{self.owner} option {option}: {message}")

    def options(self) -> dict:
        """The options that rebuild this interface (plain data: saved beside a trained policy), with the
        defaults it resolved (the signals, the set-points or the bounds) written out."""
        return {"signals": list(self.signals), "observe_weather": self.observe_weather, "action_space": self.kind,
                "setpoints_g_m3": list(self.setpoints_g_m3) if self.kind == "discrete" else None,
                "setpoint_bounds_g_m3": list(self.bounds_g_m3) if self.kind == "box" else None,
                "observe_price_hours": self.price_hours,
                **({"handles": list(self.handles)} if self.multi else {}),
                **({"observe_time_of_day": True} if self.observe_time_of_day else {}),
                **({"blind": True} if self.blind else {}),
                **({"normalized_actions": True} if self.normalized else {})}

    def physical(self, action: np.ndarray) -> np.ndarray:
        """A box action in the handles' units: itself, clipped to the bounds, or a normalised one in [-1, 1]
        (clipped) mapped linearly onto them."""
        if self.normalized:
            a = np.clip(action, -1.0, 1.0)
            return self.low + (a + 1.0) / 2.0 * (self.high - self.low)
        return np.clip(action, self.low, self.high)

    def normalized_of(self, values: np.ndarray) -> np.ndarray:
        """The action of the handles' values (``physical``'s inverse where the action is normalised)."""
        if not self.normalized:
            return np.asarray(values, np.float64)
        return np.asarray(2.0 * (values - self.low) / (self.high - self.low) - 1.0, np.float64)

    def observe(self, obs: Observation) -> np.ndarray:
        """The observation vector of a plant Observation (signals, then the weather one-hot, the prices and
        the time of day; with ``blind`` the constant vector (1,), whatever the plant does)."""
        if self.blind:
            return np.ones(1)
        vec = np.array([obs.measured(s) for s in self.signals], float)
        if self.observe_weather:
            if obs.weather not in WEATHERS:
                raise ValueError(f"{self.owner}: observe_weather=True but the influent has no weather label here "
                                 f"(got {obs.weather!r})")
            vec = np.concatenate([vec, [1.0 if obs.weather == w else 0.0 for w in WEATHERS]])
        if self.price_hours:
            times = float(obs.t_d) + np.arange(self.price_hours) / 24.0
            vec = np.concatenate([vec, np.atleast_1d(self.tariff.price_at(times))])
        if self.observe_time_of_day:
            phase = 2.0 * np.pi * (float(obs.t_d) % 1.0)
            vec = np.concatenate([vec, [np.sin(phase), np.cos(phase)]])
        return vec

    def decide(self, action) -> tuple[Operation, dict]:
        """(Operation, the values it sets by info key) of an action: {'DO_setpoint_g_m3': sp} where the
        action is the tank-5 DO set-point, the value of each handle (``plant.instrumentation.handles.decision_key``)
        where it sets more (with 'DO_setpoint_g_m3' the tank-5 one's where DO5 is among them)."""
        if not self.multi:
            operation, sp = self.operation(action)
            return operation, {"DO_setpoint_g_m3": sp}
        raw = np.asarray(action)
        names = ", ".join(self.handles)
        if raw.dtype.kind not in "iuf":
            raise ValueError(f"{self.owner}: action must be {len(self.handles)} finite numbers ({names}), got "
                             f"{action!r}")
        a = raw.astype(float).reshape(-1)
        if a.size != len(self.handles) or not np.all(np.isfinite(a)):
            raise ValueError(f"{self.owner}: action must be {len(self.handles)} finite numbers ({names}), got "
                             f"{action!r}")
        a = self.physical(a)
        op, info = self.base, {}
        for h, v in zip(self.handles, a, strict=True):
            v = float(v)
            if h.startswith("DO"):
                op = op.with_do_setpoint(v, int(h[2:]))
            elif h == "Q_a":
                op = dataclasses.replace(op, NO_setpoint_g_m3=None, Q_a_m3_d=v)
            else:
                op = dataclasses.replace(op, **{f"{h}_m3_d": v})
            info[decision_key(h)] = v
        if "DO5" in self.handles:
            info["DO_setpoint_g_m3"] = info[decision_key("DO5")]
        return op, info

    def operation(self, action) -> tuple[Operation, float]:
        """(Operation, DO set-point [g O2/m3]) of an action on the tank-5 DO set-point; an invalid action
        raises ValueError (an action on several handles: ``decide``)."""
        if self.multi:
            raise ValueError(f"{self.owner}: the action sets {', '.join(self.handles)}; use decide(action)")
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
        sp = float(self.physical(a[:1])[0])
        return self.base.with_do_setpoint(sp), sp

    def action_of(self, operation: Operation, who: str = "the controller"):
        """The action that makes ``operation``; ValueError where this action space cannot express it."""
        if self.multi:
            return self._multi_action_of(operation, who)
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
        return self.normalized_of(np.array([sp], np.float64))

    def _multi_action_of(self, operation: Operation, who: str) -> np.ndarray:
        values = []
        for h in self.handles:
            if h.startswith("DO"):
                v = operation.DO_setpoints_g_m3[int(h[2:]) - 3]
            elif h == "Q_a":
                v = None if operation.NO_setpoint_g_m3 is not None else operation.Q_a_m3_d
            else:
                v = getattr(operation, f"{h}_m3_d")
            if v is None:
                why = "the nitrate loop sets it" if h == "Q_a" else f"the DO loop of tank {h[2:]} is off"
                raise ValueError(f"{who} returned {operation}, which the action space of {self.owner} cannot "
                                 f"express: {h} is one of its handles but {why}")
            values.append(float(v))
        values = np.array(values, np.float64)
        outside = [h for h, v, lo, hi in zip(self.handles, values, self.low, self.high, strict=True)
                   if not lo <= v <= hi]
        if outside:
            raise ValueError(f"{who} set {', '.join(outside)} outside the action space's bounds "
                             f"(low {self.low.tolist()}, high {self.high.tolist()})")
        action = self.normalized_of(values)
        if self.decide(action)[0] != operation:
            raise ValueError(f"{who} returned {operation}, which the action space of {self.owner} cannot express: it "
                             f"sets only {', '.join(self.handles)} of {self.base}")
        return action


__all__ = ["Interface", "InterfaceOptions", "OptionError", "agent_defaults", "ACTION_KINDS", "BOX_HANDLES",
           "FLOW_BOUNDS_M3_D"]
