"""The settings of the controller comparison: one frozen ``ComparisonSettings`` that the command line
builds and everything downstream reads.

``ComparisonSettings()`` is the main job: the BSM1 dry, rain and storm weeks (days 7-14 evaluated)
and days 400-428 of the ITPI study's random weather (seed 0, built-in influent); the controllers
fixed DO 2.0, the operator, the ITPI agent (90 days of instruction and its own learning over days
0-365 of the random weather, then frozen), the economic NMPC with each forecast planning from the
true plant state (named "oracle" in every label), and the perfect-forecast NMPC planning from an
extended Kalman filter of the measured signals ("EKF").

What the controllers see: the plant has the BSM1 sensors, KLa5 actuator and measurement noise
(``DEFAULT_PLANT``; ``SENSOR_SETS`` names the variants, ``--sensors ideal`` the BSM1 ideal case). The
local PI loops act on their sensors, the operator sees the weather label, the ITPI agent and the EKF
read the sensors; only the oracle NMPCs read the true state. The noise seed is the run's seed, so
every controller of a window meets the same noise sequence.

Every run is a ``RunSettings`` (``experiments.core.runs``), stored under the hash of all of it:
- the start of each evaluated window is a ``FromRun`` of one pre-run per scenario (the BSM1 default
  control, DO 2 g/m3, from a steady start until day 7 of a week; the operator until day 400 of the
  random weather from the steady state at DO 1.2 g/m3), made once and shared by every controller;
- the frozen ITPI agent starts from the final state of its training run (``trained_by``);
- the influent source is part of each scenario object (the official files' content hash), so runs
  on different influents never share a store entry.
"""
from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from pathlib import Path

from controllers.nmpc import ESTIMATED_SIGNALS, FORECAST_MODES, NMPCSettings
from controllers.registry import ControllerSpec, spec
from plant.bsm1.simulator import PlantSetup
from plant.economics.cost import CostParameters
from plant.inputs.influent import STEPS_PER_DAY, WEATHERS
from plant.inputs.scenarios import RandomWeather, WeatherWeek, Window
from plant.instrumentation.sensors import BSM1

from ..core.cli import default_out as study_default_out
from ..core.paths import DATA
from ..core.runs import DEFAULT_TRACES, FromRun, RunSettings, SteadyStart
from ..setups.presets import COMPARISON_SENSOR_SETS, STUDY_SOLVER
from ..setups.presets import SENSOR_SETS as ALL_SENSOR_SETS
from ..setups.sweep import SweepSettings, sweep_settings

WEEKS = WEATHERS
"""The BSM1 weeks of the comparison, one per weather (``plant.inputs.influent.WEATHERS``)."""
RANDOM = "random"
SCENARIO_KEYS = WEEKS + (RANDOM,)
NMPC_KEYS = tuple(f"nmpc_{m}" for m in FORECAST_MODES)
"""The NMPCs planning from the true plant state (the oracle), one per forecast."""
NMPC_EKF_KEYS = tuple(f"nmpc_{m}_ekf" for m in FORECAST_MODES)
"""The NMPCs planning from the extended Kalman filter of the measured signals, one per forecast."""
MULTI_HANDLES = ("DO3", "DO4", "DO5", "Q_a")
"""The handles of the NMPC on every handle it plans: the DO set-points of tanks 3-5 and the internal recycle."""
NMPC_MULTI_KEYS = ("nmpc_multi", "nmpc_multi_ekf")
FLAT_PLAN_KEYS = {"nmpc_perfect_flatplan": "nmpc_perfect", "nmpc_multi_flatplan": "nmpc_multi"}
"""The NMPCs planning with a flat price (the tariff's time-mean over the run), each beside the same NMPC
planning with the tariff: what the price information is worth to it."""
"""The perfect-forecast NMPC on ``MULTI_HANDLES``, from the true state and from the EKF."""
CONTROLLER_KEYS = ("fixed_2.0", "operator", "itpi", "itpi_hour", "price_rule") + NMPC_KEYS + NMPC_EKF_KEYS \
    + NMPC_MULTI_KEYS + tuple(FLAT_PLAN_KEYS)
ITPI_KEYS = ("itpi", "itpi_hour")
"""The ITPI agents, each trained before the comparison freezes it: the paper's state, and ``itpi_hour``
with the hour of day in its state (``ITPISettings.hour_of_day = 1``), the agent that can learn a tariff's
daily pattern."""
"""The comparison's own controllers (``--controllers`` chooses among them; ``--controller`` adds others)."""
DEFAULT_CONTROLLER_KEYS = ("fixed_2.0", "operator", "itpi") + NMPC_KEYS + ("nmpc_perfect_ekf",)
"""The main job's controllers: every oracle NMPC, and the perfect-forecast one again with the estimator,
so that the estimator's effect is the difference of two runs that differ in nothing else."""
SENSOR_SETS = {name: ALL_SENSOR_SETS[name] for name in COMPARISON_SENSOR_SETS}
"""``--sensors``: the comparison's sets of ``experiments.setups.presets.SENSOR_SETS`` (bsm1 the default)."""
DEFAULT_PLANT = PlantSetup(instrumentation=BSM1, solver=STUDY_SOLVER)
"""The comparison's plant: the BSM1 sensors, KLa5 actuator and noise, integrated as the studies are."""
TRACES = DEFAULT_TRACES + tuple(n for n in ESTIMATED_SIGNALS if n not in DEFAULT_TRACES)
"""The series every evaluated run keeps: the defaults and the true values of the states an estimating
NMPC reports its estimates of (its estimation error is their difference)."""
STORE = DATA / "controller_comparison" / "store"
BSM1_DEFAULT_CONTROL = spec("fixed", do_setpoint_g_m3=2.0)


@dataclass(frozen=True)
class ScenarioWindow:
    """One scenario: days ``t0_d``-``t1_d`` of ``source`` are evaluated. Every controller starts them from
    the state at ``t0_d`` that ``pre_controller`` reaches from ``pre_start`` (one pre-run).

    Attributes:
        source: The influent scenario.
        t0_d: Start of the evaluated window [d].
        t1_d: Its end [d].
        pre_controller: The controller of the pre-run (a registry spec).
        pre_start: Where the pre-run starts.
    """

    source: WeatherWeek | RandomWeather
    t0_d: float
    t1_d: float
    pre_controller: ControllerSpec = BSM1_DEFAULT_CONTROL
    pre_start: SteadyStart = SteadyStart(2.0)

    def __post_init__(self):
        if not (0 < self.t0_d < self.t1_d):
            raise ValueError(f"ScenarioWindow: need 0 < t0_d < t1_d, got {self.t0_d}, {self.t1_d} d")

    @property
    def days(self) -> float:
        return self.t1_d - self.t0_d

    def window(self) -> Window:
        """The influent of the evaluated days. A source ends with its last sample (a 14-day week at
        14 d - 15 min); a window to its end takes the samples up to there, and the run (``days``)
        holds the last one over the last step."""
        return Window(self.source, self.t0_d, min(self.t1_d, last_sample_d(self.source)))

    def pre_run(self, plant: PlantSetup, seed: int = 0) -> RunSettings:
        """The run that makes the start state. Its cost parameters are the defaults: the state does not
        depend on them (the pre-controllers do not use the cost), so a price change reuses it."""
        return RunSettings(plant, self.source, self.pre_controller, CostParameters(), self.pre_start, seed=seed,
                           days=self.t0_d, traces=(), label=f"cc-pre-{source_name(self.source)}-{self.t0_d:g}d")

    def twin_pre_run(self, plant: PlantSetup, seed: int = 0) -> RunSettings:
        """The pre-run on the plant's noise-free model: the state the estimator's own model reaches when it
        runs alongside the plant from the pre-run's start, with the same influent and controller and no
        measurements (a digital twin started with the plant); the estimator starts the window there."""
        model = dataclasses.replace(plant, instrumentation=dataclasses.replace(plant.instrumentation, noise=False))
        label = f"cc-twin-{source_name(self.source)}-{self.t0_d:g}d"
        return dataclasses.replace(self.pre_run(model, seed), label=label)


@functools.cache
def last_sample_d(source) -> float:
    """The time of the last influent sample of a scenario [d] (built once per source and process)."""
    return float(source.influent().t_d[-1])


def source_name(source) -> str:
    """A short file-name part for an influent source (file names only; the key is the settings')."""
    if isinstance(source, WeatherWeek):
        return f"{source.weather}_week" + ("_official" if source.data_hash else "")
    return f"random{source.days}d_seed{source.seed}" + ("_official" if source.data_hash else "")


@dataclass(frozen=True)
class Training:
    """How a learning controller is taught before the comparison freezes it; the frozen controller starts
    from that run's final controller state.

    Attributes:
        controller: The learning spec.
        days: Its run over random weather [d] (built-in influent).
        seed: The weather's seed.
        start: The steady state it starts from.
    """

    controller: ControllerSpec = spec("itpi", instruction_time_d=90.0)
    days: int = 365
    seed: int = 0
    start: SteadyStart = SteadyStart(1.2)

    def __post_init__(self):
        if not (isinstance(self.days, int) and self.days >= 1):
            raise ValueError(f"Training.days must be an integer >= 1, got {self.days!r}")
        obj = self.controller.settings_object()
        if obj is not None and getattr(obj, "instruction_time_d", 0) > self.days:
            raise ValueError(f"Training: {self.controller.describe()} instructs for longer than the training "
                             f"({self.days} d)")

    def frozen(self) -> ControllerSpec:
        """The trained controller as the comparison runs it: greedy, no learning, no instruction."""
        return self.controller.with_settings(instruction_time_d=0.0, epsilon=0.0, learning=False)

    def run_settings(self, plant: PlantSetup, cost: CostParameters, key: str) -> RunSettings:
        return RunSettings(plant, RandomWeather(self.days, self.seed), self.controller, cost, self.start,
                           seed=self.seed, traces=(), label=f"cc-train-{key}-{self.days}d")


@dataclass(frozen=True)
class PredictionCheck:
    """The NMPC's prediction model against the full plant: at each time, the NMPC of the comparison with the
    perfect forecast plans; the full plant follows the plan over one horizon with its DO loop.

    Attributes:
        scenario: The scenario (reached from its start with its pre-controller).
        times_d: The times of the plans [d].
    """

    scenario: ScenarioWindow
    times_d: tuple = (7.25, 8.0, 9.5, 10.75)

    def __post_init__(self):
        if not self.times_d or not all(self.scenario.t0_d <= t for t in self.times_d):
            raise ValueError(f"PredictionCheck.times_d must be times >= the scenario's start "
                             f"{self.scenario.t0_d:g} d, got {self.times_d!r}")

    def state_run(self, plant: PlantSetup, t_d: float, seed: int = 0) -> RunSettings:
        """The run that brings the plant from the scenario's start to ``t_d`` (its pre-controller)."""
        sw = self.scenario
        if t_d == sw.t0_d:
            return sw.pre_run(plant, seed)
        return RunSettings(plant, Window(sw.source, sw.t0_d, t_d), sw.pre_controller, CostParameters(),
                           FromRun(sw.pre_run(plant, seed)), seed=seed, days=t_d - sw.t0_d, traces=(),
                           label=f"cc-pcheck-{source_name(sw.source)}-{t_d:g}d")


def week(weather: str, data: str | Path | None = None, days: float | None = None) -> ScenarioWindow:
    """The BSM1 week of ``weather`` (built in, or the official files in ``data``), days 7-14 (or the
    first ``days`` of them) evaluated, from the BSM1 default control's state at day 7."""
    src = WeatherWeek(weather, None if data is None else str(data))
    _check_days(days, 7.0, f"the {weather} week")
    return ScenarioWindow(src, 7.0, 7.0 + days if days else 14.0)


def _check_days(days, longest_d: float, what: str) -> None:
    if days is not None and days > longest_d:
        raise ValueError(f"days: {days:g} d is longer than the evaluated window of {what} ({longest_d:g} d); "
                         f"choose --days <= {longest_d:g} (or leave it out for the whole window)")


def random_window(days: float | None = None) -> ScenarioWindow:
    """Days 400-428 (or the first ``days`` of them) of the ITPI study's random weather (seed 0, built-in
    influent), from the operator's state at day 400 (after a steady start at DO 1.2 g/m3)."""
    _check_days(days, 28.0, "the random-weather window")
    return ScenarioWindow(RandomWeather(428, 0), 400.0, 400.0 + days if days else 428.0,
                          spec("operator"), SteadyStart(1.2))


def scenario_windows(keys=SCENARIO_KEYS, data: str | Path | None = None, days: float | None = None) -> tuple:
    """((key, ScenarioWindow), ...) of the scenario keys (weeks from ``data`` if given; the random
    window always on the built-in influent, as in the ITPI study)."""
    bad = [k for k in keys if k not in SCENARIO_KEYS]
    if bad or not keys:
        raise ValueError(f"unknown scenario(s) {bad or list(keys)}; expected some of {','.join(SCENARIO_KEYS)}")
    if days is not None and not (isinstance(days, (int, float)) and days * STEPS_PER_DAY >= 1):
        raise ValueError(f"days must be at least one 15-min step ({1 / STEPS_PER_DAY:.4f} d), got {days!r}")
    return tuple((k, random_window(days) if k == RANDOM else week(k, data, days)) for k in dict.fromkeys(keys))


def nmpc_spec(nmpc: NMPCSettings, forecast: str, state_source: str = "oracle") -> ControllerSpec:
    return spec("nmpc", **dict(_fields(nmpc), forecast=forecast, state_source=state_source))


def _fields(obj) -> dict:
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}


def itpi_training(key: str, training: Training) -> Training:
    """The training of the ITPI controller ``key`` (``ITPI_KEYS``): ``training`` itself for the paper's
    agent, with the hour of day in the agent's state for ``itpi_hour``."""
    if key == "itpi_hour":
        return dataclasses.replace(training, controller=training.controller.with_settings(hour_of_day=1))
    return training


def controller_specs(keys=DEFAULT_CONTROLLER_KEYS, nmpc: NMPCSettings | None = None, training: Training = Training(),
                     extra: tuple = ()) -> tuple:
    """((key, ControllerSpec), ...) of the comparison's controller keys, then the ``extra`` ones
    (((key, ControllerSpec), ...), e.g. a user's controller by import path); ``nmpc`` default
    ``NMPCSettings()``."""
    nmpc = nmpc or NMPCSettings()
    bad = [k for k in keys if k not in CONTROLLER_KEYS]
    if bad:
        raise ValueError(f"unknown controller(s) {bad}; expected some of {','.join(CONTROLLER_KEYS)} "
                         "(add others with --controller NAME_OR_IMPORT_PATH)")
    own = {"fixed_2.0": BSM1_DEFAULT_CONTROL, "operator": spec("operator"), "itpi": training.frozen(),
           "itpi_hour": itpi_training("itpi_hour", training).frozen(),
           "price_rule": spec("price_rule"),
           **{f"nmpc_{m}": nmpc_spec(nmpc, m) for m in FORECAST_MODES},
           **{f"nmpc_{m}_ekf": nmpc_spec(nmpc, m, "ekf") for m in FORECAST_MODES},
           "nmpc_multi": nmpc_spec(dataclasses.replace(nmpc, handles=MULTI_HANDLES), "perfect"),
           "nmpc_multi_ekf": nmpc_spec(dataclasses.replace(nmpc, handles=MULTI_HANDLES), "perfect", "ekf"),
           "nmpc_perfect_flatplan": nmpc_spec(dataclasses.replace(nmpc, plan_price="flat"), "perfect"),
           "nmpc_multi_flatplan": nmpc_spec(dataclasses.replace(nmpc, handles=MULTI_HANDLES, plan_price="flat"),
                                            "perfect")}
    return tuple((k, own[k]) for k in dict.fromkeys(keys)) + tuple(extra)


ESTIMATOR_STARTS = ("twin", "nominal")
"""Where the NMPC's estimator starts a window (``ComparisonSettings.estimator_start``)."""

DEFAULT_SCENARIOS = scenario_windows()
DEFAULT_CONTROLLERS = controller_specs()


@dataclass(frozen=True)
class ComparisonSettings:
    """The controller comparison.

    Attributes:
        plant: ``PlantSetup`` (parameters, loop tunings, integrator, sensors).
        cost: ``CostParameters`` of every run's cost (and the ITPI agent's reward in training).
        scenarios: ((key, ``ScenarioWindow``), ...).
        controllers: ((key, ``ControllerSpec``), ...).
        training: ((controller key, ``Training``), ...): the controllers that start from a training run.
        nmpc: The ``NMPCSettings`` of the NMPC controllers (their forecast aside, which is per controller)
            and of the prediction check.
        seed: The controllers' seed.
        reference: The controller the figure's bars are relative to.
        baseline: The one the findings compare against.
        prediction: The ``PredictionCheck`` or None.
        sweep: The set-point sweep (``experiments.setups.sweep.SweepSettings``) shown in the report, or None.
        estimator_start: Where the NMPC's estimator starts each window: 'twin' (the plant's noise-free model
            run alongside the plant over the window's pre-run, ``ScenarioWindow.twin_pre_run``) or 'nominal'
            (the BSM1 default's steady state on the mean dry day, whatever the plant went through).
    """

    plant: PlantSetup = DEFAULT_PLANT
    cost: CostParameters = CostParameters()
    scenarios: tuple = DEFAULT_SCENARIOS
    controllers: tuple = DEFAULT_CONTROLLERS
    training: tuple = (("itpi", Training()),)
    nmpc: NMPCSettings = NMPCSettings()
    seed: int = 0
    reference: str = "fixed_2.0"
    baseline: str = "operator"
    prediction: PredictionCheck | None = PredictionCheck(week("rain"))
    sweep: SweepSettings | None = sweep_settings()
    estimator_start: str = "twin"

    def __post_init__(self):
        for what, pairs in (("scenarios", self.scenarios), ("controllers", self.controllers)):
            keys = [k for k, _ in pairs]
            if not keys or len(set(keys)) != len(keys):
                raise ValueError(f"ComparisonSettings.{what}: need at least one, with unique keys; got {keys}")
        for k, sw in self.scenarios:
            if not isinstance(sw, ScenarioWindow):
                raise ValueError(f"ComparisonSettings.scenarios: {k!r} must be a ScenarioWindow, got {sw!r}")
        for k, s in self.controllers:
            if not isinstance(s, ControllerSpec):
                raise ValueError(f"ComparisonSettings.controllers: {k!r} must be a ControllerSpec, got {s!r}")
            if k in NMPC_KEYS + NMPC_EKF_KEYS + NMPC_MULTI_KEYS + tuple(FLAT_PLAN_KEYS):  # they share its nmpc
                per = ("forecast", "state_source", "handles", "plan_price")
                mine = {n: v for n, v in s.kwargs.items() if n not in per}
                want = {n: v for n, v in spec("nmpc", **_fields(self.nmpc)).kwargs.items() if n not in per}
                if mine != want:
                    diff = sorted(n for n in want if mine.get(n) != want[n])
                    raise ValueError(f"ComparisonSettings: controller {k!r} has other NMPC settings ({diff}) than "
                                     "ComparisonSettings.nmpc; build the controllers with controller_specs(nmpc=...)")
            self.decision_every(k)
        for k, t in self.training:
            if k not in self.controller_keys or not isinstance(t, Training):
                raise ValueError(f"ComparisonSettings.training: {k!r} must be a controller key with a Training")
        if self.estimator_start not in ESTIMATOR_STARTS:
            raise ValueError(f"ComparisonSettings.estimator_start must be one of {list(ESTIMATOR_STARTS)}, got "
                             f"{self.estimator_start!r}")
        for name in ("reference", "baseline"):
            if getattr(self, name) not in self.controller_keys:
                raise ValueError(f"ComparisonSettings.{name} {getattr(self, name)!r} is not one of the controllers "
                                 f"{list(self.controller_keys)}")

    @property
    def scenario_keys(self) -> tuple:
        return tuple(k for k, _ in self.scenarios)

    @property
    def controller_keys(self) -> tuple:
        return tuple(k for k, _ in self.controllers)

    def scenario(self, key: str) -> ScenarioWindow:
        return dict(self.scenarios)[key]

    def controller(self, key: str) -> ControllerSpec:
        return dict(self.controllers)[key]

    def is_nmpc(self, key: str) -> bool:
        return self.controller(key).name == "nmpc"

    def decision_every(self, key: str) -> int:
        """Plant steps per decision: the NMPC's decision interval, else every 15-min step."""
        s = self.controller(key)
        if s.name != "nmpc":
            return 1
        d = s.settings_object().decision_d * STEPS_PER_DAY
        if abs(d - round(d)) > 1e-6 or round(d) < 1:
            raise ValueError(f"NMPC decision_d must be a whole number of 15-min steps (k/{STEPS_PER_DAY} d), "
                             f"got {s.settings_object().decision_d!r} d")
        return int(round(d))

    def training_run(self, key: str) -> RunSettings | None:
        t = dict(self.training).get(key)
        return None if t is None else t.run_settings(self.plant, self.cost, key)

    def plant_for(self, key: str | None = None) -> PlantSetup:
        """The plant of controller ``key``: ``plant``, with the DO loops of the tanks it sets instrumented as
        tank 5's where it sets more than tank 5's (``Instrumentation.with_do_loops``); its window starts
        from a pre-run on that plant, so the controllers of tank 5 alone share the pre-runs they always had."""
        tanks = (5,) if key is None else self.controller(key).do_tanks
        if tanks == (5,):
            return self.plant
        return dataclasses.replace(self.plant, instrumentation=self.plant.instrumentation.with_do_loops(tanks))

    def traces(self, key: str) -> tuple:
        """The series the runs of controller ``key`` keep: ``TRACES``, and the DO set-point of each other
        tank it sets."""
        return TRACES + tuple(f"DO{t}_setpoint_g_m3" for t in self.controller(key).do_tanks if t != 5)

    def pre_run(self, scenario: str, controller: str | None = None) -> RunSettings:
        """The pre-run that starts ``scenario``'s window, on the plant of ``controller`` (``plant_for``)."""
        return self.scenario(scenario).pre_run(self.plant_for(controller), self.seed)

    def run_settings(self, scenario: str, controller: str) -> RunSettings:
        """The run of ``controller`` over the evaluated window of ``scenario``."""
        sw = self.scenario(scenario)
        return RunSettings(self.plant_for(controller), sw.window(), self.controller(controller), self.cost,
                           FromRun(self.pre_run(scenario, controller)), seed=self.seed, days=sw.days,
                           decision_every=self.decision_every(controller), trained_by=self.training_run(controller),
                           traces=self.traces(controller), label=f"cc-{scenario}-{controller}",
                           estimator_start=self.estimator_run(scenario, controller))

    def runs(self) -> dict:
        """{(scenario, controller): RunSettings} of every evaluated run."""
        return {(s, c): self.run_settings(s, c) for s in self.scenario_keys for c in self.controller_keys}

    def uses_estimator(self, key: str) -> bool:
        s = self.controller(key)
        return s.name == "nmpc" and s.kwargs.get("state_source") == "ekf"

    def estimator_run(self, scenario: str, controller: str) -> FromRun | None:
        """The run the estimator of ``controller`` starts ``scenario``'s window from (``estimator_start``)."""
        if not self.uses_estimator(controller) or self.estimator_start != "twin":
            return None
        return FromRun(self.scenario(scenario).twin_pre_run(self.plant_for(controller), self.seed))

    def prerequisites(self) -> list:
        """The runs the evaluated ones build on: the pre-runs, the estimators' twin pre-runs and the trainings."""
        pre = [self.pre_run(s, c) for s in self.scenario_keys for c in self.controller_keys]
        pre += [self.estimator_run(s, c).run for s in self.scenario_keys for c in self.controller_keys
                if self.estimator_run(s, c) is not None]
        train = [self.training_run(c) for c in self.controller_keys if self.training_run(c) is not None]
        return list(dict.fromkeys(pre + train))

    def nmpc_check_spec(self) -> ControllerSpec:
        """The NMPC of the prediction check: the comparison's NMPC settings with the perfect forecast."""
        return nmpc_spec(self.nmpc, "perfect")

    def label(self, key: str) -> str:
        """A short name of a controller for tables and legends, from its spec."""
        s = self.controller(key)
        kw = s.kwargs
        if s.name == "fixed":
            sp = kw.get("do_setpoint_g_m3")
            return "open loop" if sp is None else f"fixed DO {float(sp)!r}"
        if s.name == "price_rule" and key == "price_rule":
            return "price rule"
        if s.name == "nmpc":
            state = "EKF" if kw.get("state_source") == "ekf" else "oracle"
            flat = ", flat-price plan" if kw.get("plan_price") == "flat" else ""
            if key in NMPC_MULTI_KEYS or key == "nmpc_multi_flatplan":
                return f"NMPC DO 3-5 + Q_a ({state}{flat})"
            if key in FLAT_PLAN_KEYS:
                return f"NMPC {kw['forecast']} ({state}{flat})"
            return f"NMPC {kw['forecast']} ({state})" if key in NMPC_KEYS + NMPC_EKF_KEYS else f"{key} ({state})"
        if s.name == "itpi" and key in dict(self.training):
            t = dict(self.training)[key]
            d = t.controller.kwargs.get("instruction_time_d", 0.0)
            hour = ", hour of day" if t.controller.kwargs.get("hour_of_day") else ""
            return f"ITPI ({float(d):g} d{hour}, frozen)"
        return key


def comparison_settings(*, data: str | Path | None = None, scenarios=SCENARIO_KEYS,
                        controllers=DEFAULT_CONTROLLER_KEYS,
                        extra: tuple = (), nmpc: NMPCSettings | None = None, plant: PlantSetup | None = None,
                        cost: CostParameters | None = None, days: float | None = None,
                        training: Training = Training(), prediction: bool = True, sweep: bool = True,
                        seed: int = 0, estimator_start: str = "twin") -> ComparisonSettings:
    """ComparisonSettings from options (the command line's): ``data`` the official BSM1 weeks (files
    hashed now; a missing one is a FileNotFoundError naming it), ``scenarios`` and ``controllers`` keys,
    ``extra`` more ((key, ControllerSpec), ...), ``nmpc`` the NMPC settings, ``days`` evaluate only
    the first days of each window (a scaled-down comparison), ``estimator_start`` where the NMPC's estimator
    starts a window ('twin' or 'nominal'), ``prediction``/``sweep`` whether the
    report includes the prediction check (if there is an NMPC) and the set-point sweep (of the
    scenarios' weeks). ``nmpc``, ``plant``, ``cost`` default to ``NMPCSettings()``, ``DEFAULT_PLANT``
    (the BSM1 sensors, actuator and noise), ``CostParameters()``."""
    plant, cost = plant or DEFAULT_PLANT, cost or CostParameters()
    # the forecast and the state source are per controller
    nmpc = dataclasses.replace(nmpc or NMPCSettings(), forecast="perfect", state_source="oracle")
    scen = scenario_windows(tuple(scenarios), data, days)
    ctrls = controller_specs(tuple(controllers), nmpc, training, tuple(extra))
    keys = [k for k, _ in ctrls]
    if not keys:
        raise ValueError(f"no controllers; choose some of {','.join(CONTROLLER_KEYS)} or add one with --controller")
    trained = tuple((k, itpi_training(k, training)) for k in keys if k in ITPI_KEYS)
    weeks = [k for k in dict(scen) if k in WEEKS]
    has_nmpc = any(s.name == "nmpc" for _, s in ctrls)
    reference = "fixed_2.0" if "fixed_2.0" in keys else keys[0]
    # the check's week: rain if it is compared, else a compared week, else the built-in rain week
    check = week("rain" if "rain" in weeks or not weeks else weeks[0], data if weeks else None)
    return ComparisonSettings(
        plant=plant, cost=cost, scenarios=scen, controllers=ctrls, training=trained, nmpc=nmpc, seed=seed,
        reference=reference, baseline="operator" if "operator" in keys else reference,
        prediction=PredictionCheck(check) if prediction and has_nmpc else None,
        sweep=sweep_settings(data, weeks, plant=plant, cost=cost) if sweep and weeks else None,
        estimator_start=estimator_start)


def default_out(settings: ComparisonSettings, store_dir: Path) -> Path:
    """Where the outputs of ``settings`` stored in ``store_dir`` go by default
    (``experiments.core.cli.default_out``)."""
    return study_default_out(settings, ComparisonSettings(), store_dir, STORE)


__all__ = ["ComparisonSettings", "ScenarioWindow", "Training", "PredictionCheck", "comparison_settings",
           "controller_specs", "scenario_windows", "week", "random_window", "nmpc_spec", "default_out",
           "source_name", "SCENARIO_KEYS", "CONTROLLER_KEYS",
           "ITPI_KEYS", "itpi_training", "DEFAULT_CONTROLLER_KEYS", "NMPC_KEYS", "NMPC_EKF_KEYS",
           "SENSOR_SETS", "DEFAULT_PLANT", "TRACES", "WEEKS", "RANDOM", "STORE", "NMPC_MULTI_KEYS", "MULTI_HANDLES",
           "FLAT_PLAN_KEYS"]
