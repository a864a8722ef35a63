"""Controllers by name: ``make("itpi", instruction_time_d=90)``, ``make("operator")``,
``make("nmpc", forecast="perfect")``, ``make("fixed", do_setpoint_g_m3=1.2)``,
``make("abac", nh4_setpoint_g_m3=1.5)``, ``make("abac_ff", nh4_setpoint_g_m3=1.5)``.

``make("price_rule", share=0.25)`` reads the run's tariff from the context's cost.
``make("deep_rl", algo="sac", instruction_time_d=90)`` learns online (Stable-Baselines3, the extra
``rl``); ``make("sb3", path="policy.pt")`` runs a trained policy, frozen.

A ``ControllerSpec`` is the data that names a controller (registry name or import path, and its
settings); studies store it in their settings, so it is part of every stored run's key. A user's own
controller joins any study by import path, ``make("mypkg.mine:MyController", gain=2)``: the object at
that path is called with the settings as keyword arguments (and ``context=`` if it accepts one) and
must follow ``plant.simulation.contract.Controller``. The key of such a spec includes a hash of the source file
that defines it, so editing the controller recomputes the runs that used it.

Choices made here:
- settings are given and stored as plain keyword values (numbers, strings, booleans, None, lists);
  lists become tuples, so that a spec is hashable and its JSON is canonical;
- controllers that need the plant or the influent (the NMPC: its prediction model and forecast) get
  them from a ``ControllerContext``; without one they build the default BSM1 model.
"""
from __future__ import annotations

import dataclasses
import importlib
import inspect
import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from plant.bsm1.model import build_plant_model
from plant.bsm1.steady_state import steady_state
from plant.economics.cost import CostParameters
from plant.economics.tariff import Flat, mean_price
from plant.infrastructure.keys import left_out
from plant.infrastructure.sources import code_digest, is_installed, module_closure
from plant.inputs.builtin_influent import builtin_influent
from plant.instrumentation.handles import check_do_tanks
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP, OPEN_LOOP
from plant.simulation.contract import Controller, FixedOperation

from .abac import ABACSettings, abac_controller
from .deep_rl import DeepRLSettings
from .estimator import ExtendedKalmanFilter
from .itpi import ITPIAgent, ITPISettings
from .nmpc import EconomicNMPC, NMPCSettings, make_forecast
from .operator import Operator, OperatorSettings
from .policy_files import SB3PolicySettings
from .price_rule import PriceRule, PriceRuleSettings


@dataclass(frozen=True)
class ControllerContext:
    """What a controller may need of the run it joins: the plant model (``plant.bsm1.model.PlantModel``),
    the influent the plant will see (for a perfect forecast), the operation-cost parameters and the
    tunings of the plant's local loops (``plant.instrumentation.loops.LocalLoops``) and the whole plant set-up
    (``plant.bsm1.simulator.PlantSetup``, for a state estimator); ``estimator_start``: where a state estimator
    starts (a system state), e.g. the plant's model run alongside the plant since the run's history
    began, or None for the nominal state."""

    model: Any = None
    influent: Any = None
    cost: Any = None
    loops: Any = None
    plant: Any = None
    estimator_start: Any = None

    @classmethod
    def of_run(cls, sim, influent=None, cost=None, plant=None, estimator_start=None) -> ControllerContext:
        """The context of a run on simulator ``sim`` (``plant.bsm1.simulator.Simulator``): its model and local
        loops, the ``influent`` the plant will see, the operation ``cost``, the ``plant`` set-up
        (``PlantSetup``) and where an estimator starts -- the one way the studies, the benchmark and the
        tests build one."""
        return cls(model=sim.model, influent=influent, cost=cost, loops=sim.loops, plant=plant,
                   estimator_start=estimator_start)

    def plant_model(self):
        if self.model is not None:
            return self.model
        return build_plant_model()


@dataclass(frozen=True)
class FixedSettings:
    """A constant operation.

    Attributes:
        do_setpoint_g_m3: Constant DO set-point of tank 5 [g O2/m3] with the BSM1 default nitrate loop
            (1 g N/m3 in tank 2); None is the BSM1 open loop (manual KLa, Q_a).
        tanks: The aerated tanks whose DO loops hold it: (5,) (the BSM1 default's) or (3, 4, 5).
    """

    do_setpoint_g_m3: float | None = 2.0
    tanks: tuple = dataclasses.field(default=(5,), metadata={"store_key": "unless_default"})

    def __post_init__(self):
        sp = self.do_setpoint_g_m3
        if sp is not None and not (isinstance(sp, (int, float)) and 0 < sp <= 8):
            raise ValueError(f"FixedSettings.do_setpoint_g_m3 must be None (open loop) or in (0, 8] g O2/m3, "
                             f"got {sp!r}")
        tanks = check_do_tanks(self.tanks, "FixedSettings.tanks")
        if sp is None and tanks != (5,):
            raise ValueError(f"FixedSettings.tanks {tanks} needs a DO set-point (do_setpoint_g_m3), not the open loop")
        object.__setattr__(self, "tanks", tanks)


def _fixed(settings: FixedSettings, context: ControllerContext):
    sp = settings.do_setpoint_g_m3
    if sp is None:
        return FixedOperation(OPEN_LOOP, name="open loop")
    op = DEFAULT_CLOSED_LOOP
    for tank in settings.tanks:
        op = op.with_do_setpoint(sp, tank)
    where = "" if settings.tanks == (5,) else " in tanks 3-5"
    return FixedOperation(op, name=f"fixed DO {sp:.2f} g/m3{where}")


def _plant_loops(context: ControllerContext):
    return context.plant.loops if context.plant is not None else context.loops


def _abac(settings: ABACSettings, context: ControllerContext):
    return abac_controller(settings, False, _plant_loops(context))


def _abac_ff(settings: ABACSettings, context: ControllerContext):
    return abac_controller(settings, True, _plant_loops(context))


def _operator(settings: OperatorSettings, context: ControllerContext):
    return Operator(settings)


def _price_rule(settings: PriceRuleSettings, context: ControllerContext):
    return PriceRule(settings, (context.cost or CostParameters()).energy_tariff)


def _itpi(settings: ITPISettings, context: ControllerContext):
    return ITPIAgent(settings)


def _deep_rl(settings: DeepRLSettings, context: ControllerContext):
    from .deep_rl import DeepRLAgent  # needs the optional extra 'rl' (stable-baselines3, torch)
    return DeepRLAgent(settings)


def _sb3_policy(settings: SB3PolicySettings, context: ControllerContext):
    from .policy_files import SB3Policy
    return SB3Policy(settings)


def _nmpc(settings: NMPCSettings, context: ControllerContext):
    forecast = make_forecast(settings.forecast, context.influent)
    estimator = start = None
    if settings.state_source == "ekf":
        if context.plant is None or context.influent is None:
            raise ValueError("nmpc with state_source='ekf' needs the run's plant set-up and influent")
        sim = context.plant.simulator()
        estimator = ExtendedKalmanFilter(sim, settings.ekf)
        start = context.estimator_start
        if start is None:
            # the nominal state, not the plant's: the BSM1 default control's steady state on the mean
            # built-in dry-weather day (what a plant's design state is); the filter has to find the plant
            # from there. (The window's own first-day mean is no prior: a rain day's steady state has its
            # nitrifiers washed out, NH4 18 g/m3 against a true 1.4.)
            start = steady_state(sim, DEFAULT_CLOSED_LOOP, builtin_influent(["dry"]).data.mean(axis=0))
        elif np.shape(start) != (sim.n_states,):
            raise ValueError(f"nmpc: the context's estimator_start has {np.size(start)} entries; the plant's "
                             f"system state has {sim.n_states}")
    # the NLP of more than one handle expanded to SX before IPOPT differentiates it: measured twice as fast
    # per decision (python -m experiments.benchmark --nmpc); the one-handle NLP as it always was
    return EconomicNMPC(context.plant_model(), settings, cost=planning_cost(settings, context), forecast=forecast,
                        loops=context.loops, estimator=estimator, estimator_start=start,
                        expand=len(settings.handles) > 1)


def planning_cost(settings: NMPCSettings, context: ControllerContext) -> CostParameters | None:
    """The cost an NMPC plans with: the run's, or with ``plan_price='flat'`` the run's with its tariff
    replaced by one flat price, the tariff's time-mean over the run's influent (its energy costs the same on
    average; only when it is dear is unknown to the plan). The run is evaluated on its own tariff either way."""
    if settings.plan_price == "tariff" or context.cost is None:
        return context.cost
    if context.influent is None:
        raise ValueError("nmpc with plan_price='flat' needs the run's influent (the time-mean price is over it)")
    t = context.influent.t_d
    flat = mean_price(context.cost.energy_tariff, float(t[0]), float(t[-1]))
    return dataclasses.replace(context.cost, tariff=Flat(flat), price_energy_EUR_kWh=None)


@dataclass(frozen=True)
class _Entry:
    factory: Callable
    settings_cls: type
    doc: str
    version: int


_REGISTRY: dict[str, _Entry] = {}


def register(name: str, factory: Callable, settings_cls: type, doc: str = "", version: int = 1) -> None:
    """Register ``factory(settings, context) -> Controller`` under ``name``; ``settings_cls`` is the
    frozen dataclass of its settings (its fields are the keyword arguments ``make`` accepts).
    ``version``: raise it when a change to the controller's code changes its decisions, so that the
    stored runs it made are recomputed (it is part of every key of a spec naming it)."""
    if ":" in name or not name:
        raise ValueError(f"register: a controller name must be non-empty and without ':', got {name!r}")
    if not (dataclasses.is_dataclass(settings_cls) and isinstance(settings_cls, type)):
        raise TypeError(f"register: settings_cls of {name!r} must be a dataclass type, got {settings_cls!r}")
    _REGISTRY[name] = _Entry(factory, settings_cls, doc, int(version))


register("fixed", _fixed, FixedSettings, "a constant DO set-point in tank 5, or the open loop")
register("abac", _abac, ABACSettings, "ammonia-based aeration control: the plant's tank-5 NH4 cascade on "
         "(the plant needs LocalLoops.nh4_tank5)")
register("abac_ff", _abac_ff, ABACSettings, "ABAC with the influent NH4-load feedforward (the plant needs "
         "LocalLoops.nh4_tank5)")
register("operator", _operator, OperatorSettings, "the rule-based operator: DO set-point from the weather")
register("price_rule", _price_rule, PriceRuleSettings,
         "the price rule: DO set-point lowered in each day's dearest hours of the tariff, raised in its cheapest")
register("itpi", _itpi, ITPISettings, "the ITPI Q-learning agent, instructed by the operator")
register("deep_rl", _deep_rl, DeepRLSettings, "an off-policy deep-RL agent (DQN, SAC, TD3 of Stable-Baselines3) "
         "learning online, optionally instructed by the operator (the extra 'rl')")
register("sb3", _sb3_policy, SB3PolicySettings, "a trained Stable-Baselines3 policy, frozen, from its weights and "
         "sidecar, nothing of the file run (the extra 'rl')")
register("nmpc", _nmpc, NMPCSettings, "the economic NMPC (IPOPT) planning the tank-5 DO set-point (handles= those of "
         "tanks 3-5 and Q_a too)",
         version=4)


def available() -> dict[str, str]:
    """{registered name: one-line description}."""
    return {k: e.doc for k, e in sorted(_REGISTRY.items())}


def _normalise(value):
    if isinstance(value, (list, tuple)):
        return tuple(_normalise(v) for v in value)
    if isinstance(value, dict):
        return tuple(sorted((str(k), _normalise(v)) for k, v in value.items()))
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    # a dataclass: its fields by the key's rule (plant.infrastructure.keys)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return tuple(sorted((f.name, _normalise(getattr(value, f.name))) for f in dataclasses.fields(value)
                            if not left_out(f, getattr(value, f.name))))
    if hasattr(value, "item") and callable(value.item):  # numpy scalar
        return value.item()
    raise TypeError(f"controller setting value {value!r} ({type(value).__name__}) is not plain data "
                    "(number, string, boolean, None or a list of them)")


def _entry(name: str) -> _Entry:
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; registered: {', '.join(sorted(_REGISTRY))}, "
                         "or an import path 'package.module:Object'") from None


def _settings_object(name: str, settings: dict):
    entry = _entry(name)
    fields = {f.name for f in dataclasses.fields(entry.settings_cls)}
    unknown = sorted(set(settings) - fields)
    if unknown:
        raise ValueError(f"controller {name!r}: unknown setting(s) {unknown}; valid: {sorted(fields)}")
    return entry.settings_cls(**settings)


def _import(path: str):
    module_name, _, attr = path.partition(":")
    if not module_name or not attr:
        raise ValueError(f"controller import path {path!r} must look like 'package.module:Object'")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f"controller {path!r}: cannot import module {module_name!r} ({exc})") from None
    obj = module
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ValueError(f"controller {path!r}: module {module_name!r} has no {attr!r}") from None
    return obj


def _source_hash(path: str) -> str:
    """The digest of a user controller's code: the module that defines it and every module of the user's
    it imports, transitively (``plant.infrastructure.sources.module_closure``: outside the standard library
    and the installed packages), so that a change in any of them makes its runs again."""
    obj = _import(path)
    sources = {}
    for module in dict.fromkeys((path.partition(":")[0], getattr(obj, "__module__", None))):
        if module:
            sources.update(module_closure(module, lambda name, file: not is_installed(file)))
    if not sources:
        return "unknown"
    return code_digest(sources, cached=False)[:16]


@dataclass(frozen=True)
class ControllerSpec:
    """A controller as data, so that it is part of a run's store key.

    Attributes:
        name: A registered name or 'package.module:Object'.
        settings: Sorted (key, value) pairs of plain values.
        code: The digest of a user controller's sources (its module and every module of the user's it
            imports), or a registered controller's code version
            beyond the first ('v2', ...), so that a change of the code changes every key that includes
            the spec.
    """

    name: str
    settings: tuple = ()
    code: str = ""

    @property
    def kwargs(self) -> dict:
        return {k: (dict(v) if _is_pairs(v) else v) for k, v in self.settings}

    def build(self, context: ControllerContext | None = None) -> Controller:
        return make(self.name, context=context, **self.kwargs)

    def with_settings(self, **changes) -> ControllerSpec:
        return spec(self.name, **dict(self.kwargs, **changes))

    def describe(self) -> str:
        """'itpi(instruction_time_d=90.0)' -- the spec as a user would type it."""
        return self.name + "(" + ", ".join(f"{k}={json.dumps(v)}" for k, v in self.kwargs.items()) + ")"

    def settings_object(self):
        """The settings dataclass of a registered controller, with this spec's values (else None)."""
        return None if ":" in self.name else _settings_object(self.name, self.kwargs)

    @property
    def do_tanks(self) -> tuple:
        """The aerated tanks whose DO set-points this controller sets, from its settings (``tanks``,
        ``do_tanks`` or the DO handles of ``handles``; (5,) where they say nothing): its plant needs
        their DO loops instrumented as tank 5's (``plant.instrumentation.sensors.Instrumentation.with_do_loops``)."""
        obj = self.settings_object()
        said = dict(self.kwargs) if obj is None else {n: getattr(obj, n, None) for n in ("do_tanks", "tanks",
                                                                                          "handles")}
        tanks = said.get("do_tanks") or said.get("tanks") or [int(h[2:]) for h in said.get("handles") or ()
                                                              if str(h).startswith("DO")]
        return tuple(sorted(int(t) for t in tanks)) or (5,)


def _is_pairs(v) -> bool:
    return isinstance(v, tuple) and bool(v) and all(isinstance(p, tuple) and len(p) == 2
                                                    and isinstance(p[0], str) for p in v)


def spec(name: str, **settings) -> ControllerSpec:
    """A validated ControllerSpec: the settings are checked now (unknown or invalid ones raise
    ValueError naming them), not when a worker builds the controller."""
    settings = {k: _normalise(v) for k, v in settings.items()}
    if ":" in name:
        _check_signature(name, _import(name), settings)
        return ControllerSpec(name, tuple(sorted(settings.items())), _source_hash(name))
    obj = _settings_object(name, {k: (dict(v) if _is_pairs(v) else v) for k, v in settings.items()})
    # canonical: every field, defaults included, so make("itpi") and make("itpi", gamma=<default>) match
    # (a field marked so is left out at its None or default: plant.infrastructure.keys)
    full = {f.name: _normalise(getattr(obj, f.name)) for f in dataclasses.fields(obj)
            if not left_out(f, getattr(obj, f.name))}
    version = _entry(name).version
    return ControllerSpec(name, tuple(sorted(full.items())), "" if version == 1 else f"v{version}")


def _kind(value) -> str | None:
    """'number', 'bool', 'str' or None (any) for a default value or an annotation."""
    if isinstance(value, bool) or value in (bool, "bool"):
        return "bool"
    if isinstance(value, (int, float)) or value in (int, float, "int", "float"):
        return "number"
    if isinstance(value, str) and value not in ("int", "float", "bool", "str") or value in (str, "str"):
        return "str"
    return None


def _check_signature(path: str, obj, settings: dict) -> None:
    """Refuse, naming them, the settings a user controller's constructor does not take, and values
    whose type is not that of its default or annotation (a number, a boolean, a string)."""
    try:
        params = inspect.signature(obj).parameters
    except (TypeError, ValueError):
        return
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        known = None
    else:
        known = [n for n, p in params.items() if n != "context" and p.kind in (
            inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)]
        unknown = sorted(set(settings) - set(known))
        if unknown:
            raise ValueError(f"controller {path!r}: unknown setting(s) {unknown}; it takes {known or 'none'}")
    for key, value in settings.items():
        p = params.get(key)
        if p is None or value is None:
            continue
        want, why = None, ""
        if p.default is not inspect.Parameter.empty:
            want, why = _kind(p.default), f"as its default {p.default!r}"
        if want is None and p.annotation is not inspect.Parameter.empty:
            want, why = _kind(p.annotation), f"as annotated, {p.annotation}"
        if want is not None and _kind(value) != want:
            raise ValueError(f"controller {path!r}: setting {key}={value!r} must be a {want} ({why}), "
                             f"got {type(value).__name__}")


def make(name: str, *, context: ControllerContext | None = None, **settings) -> Controller:
    """A controller by registered name or import path, with its settings as keyword arguments."""
    context = context or ControllerContext()
    if ":" in name:
        obj = _import(name)
        try:
            params = inspect.signature(obj).parameters
        except (TypeError, ValueError):
            params = {}
        kwargs = dict(settings)
        if "context" in params:
            kwargs["context"] = context
        try:
            ctrl = obj(**kwargs)
        except TypeError as exc:
            raise ValueError(f"controller {name!r} does not take the settings {sorted(settings)}: {exc}") from None
    else:
        entry = _entry(name)
        ctrl = entry.factory(_settings_object(name, settings), context)
    missing = [m for m in ("reset", "act") if not callable(getattr(ctrl, m, None))]
    if missing or not isinstance(getattr(ctrl, "name", None), str):
        raise TypeError(f"controller {name!r} does not follow the Controller protocol (needs a str 'name', "
                        f"reset(*, seed) and act(obs)); missing: {missing or ['name']}")
    return ctrl


def parse_settings(items: list[str]) -> dict:
    """CLI settings: one JSON object, or key=value items with JSON values (bare words are strings)."""
    out: dict = {}
    for item in items:
        item = item.strip()
        if item.startswith("{"):
            try:
                obj = json.loads(item)
            except json.JSONDecodeError as exc:
                raise ValueError(f"controller settings {item!r} are not valid JSON: {exc}") from None
            if not isinstance(obj, dict):
                raise ValueError(f"controller settings {item!r} must be a JSON object")
            out.update(obj)
            continue
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"controller setting {item!r} must look like key=value (or be a JSON object)")
        try:
            out[key.strip()] = json.loads(raw)
        except json.JSONDecodeError:
            out[key.strip()] = raw
    return out


__all__ = ["ControllerContext", "ControllerSpec", "FixedSettings", "available", "make", "parse_settings",
           "register", "spec"]
