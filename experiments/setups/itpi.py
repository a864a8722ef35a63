"""The ITPI study's family of settings, shared by the studies built on it (the instruction-time study,
the ablation, the Gymnasium environment): one frozen dataclass of the environment and its arms, and
the reading of its runs back from the store (``load_study``).

A study has *arms* (the paper calls them settings): ``itpi_<d>d`` (the agent with d days of
instruction), ``operator``, and beyond the paper ``fixed_<set-point>`` (a constant DO set-point in
tank 5), a deep-RL agent learning online (``sac_<d>d``, ``td3_<d>d``, ``dqn_<d>d``: d days of
instruction, its replay buffer taking the operator's transitions; ``controllers.deep_rl``) and any user
controller (``user_<name>``). Each arm is a ``ControllerSpec``; each (arm, seed)
is one ``RunSettings``, stored under the hash of all of it.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from controllers.deep_rl import ALGORITHMS as DEEP_ALGORITHMS
from controllers.deep_rl import DeepRLSettings
from controllers.itpi import ITPISettings
from controllers.operator import OperatorSettings
from controllers.registry import ControllerSpec, spec
from plant.bsm1.simulator import PlantSetup
from plant.economics.cost import COST_FORMS, CostParameters, cost_shares
from plant.inputs.influent import OFFICIAL_DATA_DIR, WEATHERS
from plant.inputs.scenarios import RandomWeather
from plant.inputs.weather import WeatherSettings

from ..core.errors import MissingRunError
from ..core.runs import DEFAULT_TRACES, RunSettings, SteadyStart
from ..core.store import Store

INSTRUCTION_DAYS = (0, 30, 90, 180, 270, 365)
PAPER_ARMS = tuple(f"itpi_{d}d" for d in INSTRUCTION_DAYS) + ("operator",)
BASELINE_SETPOINTS_G_M3 = (1.20, 1.85)  # beyond the paper: what the agents' choices are worth
BASELINE_ARMS = tuple(f"fixed_{sp:.2f}" for sp in BASELINE_SETPOINTS_G_M3)
DEFAULT_ARMS = PAPER_ARMS + BASELINE_ARMS
MAX_DAYS = 36500  # a run keeps every 15-min step in memory: 100 years is about 3.5 million steps


def cost_of_form(form: str) -> CostParameters:
    if form not in COST_FORMS:
        raise ValueError(f"instruction_time: cost form {form!r} unknown; expected one of {list(COST_FORMS)}")
    return CostParameters.of_form(form)


def itpi_arm(days: float) -> str:
    return f"itpi_{days:g}d"


def deep_arm_of(arm: str) -> tuple[str, float] | None:
    """(algorithm, instruction days [d]) of a deep-RL arm name '<algo>_<d>d' ('sac_0d', 'dqn_90d'), else None."""
    algo, sep, rest = arm.partition("_")
    if not sep or algo not in DEEP_ALGORITHMS or not rest.endswith("d"):
        return None
    try:
        return algo, float(rest[:-1])
    except ValueError:
        return None


def arm_specs(arms=DEFAULT_ARMS, agent: ITPISettings | None = None, operator: OperatorSettings | None = None,
              user: tuple = ()) -> tuple:
    """((arm, ControllerSpec), ...) for arm names 'itpi_<d>d', 'operator', 'fixed_<sp>' and the
    user's ((name, ControllerSpec), ...) as 'user_<name>'. Names are canonical ('fixed_1.2' is
    'fixed_1.20', 'itpi_90.0d' is 'itpi_90d'); two arms of the same settings are refused naming both."""
    agent, operator = agent or ITPISettings(), operator or OperatorSettings()
    base_agent = {k: v for k, v in dataclasses.asdict(agent).items() if k not in ("instruction_time_d", "operator")}
    ops = dataclasses.asdict(operator)
    out = []
    for arm in arms:
        if arm == "operator":
            out.append((arm, spec("operator", **ops)))
        elif arm.startswith("itpi_") and arm.endswith("d"):
            try:
                d = float(arm[5:-1])
            except ValueError:
                raise ValueError(f"instruction_time: arm {arm!r} must be itpi_<days>d, e.g. itpi_90d") from None
            out.append((itpi_arm(d), spec("itpi", **base_agent, instruction_time_d=d, operator=ops)))
        elif deep_arm_of(arm) is not None:
            algo, d = deep_arm_of(arm)
            out.append((f"{algo}_{d:g}d", spec("deep_rl", algo=algo, instruction_time_d=d, operator=ops,
                                               signals=agent.signals)))
        elif arm.startswith("fixed_"):
            try:
                sp = float(arm[6:])
            except ValueError:
                raise ValueError(f"instruction_time: arm {arm!r} must be fixed_<DO set-point g/m3>, "
                                 "e.g. fixed_1.20") from None
            out.append((f"fixed_{sp:.2f}", spec("fixed", do_setpoint_g_m3=sp)))
        else:
            raise ValueError(f"instruction_time: unknown arm {arm!r}; expected itpi_<days>d, operator, "
                             f"fixed_<set-point> or a deep-RL agent <{'|'.join(DEEP_ALGORITHMS)}>_<days>d "
                             f"(default {', '.join(DEFAULT_ARMS)})")
    for name, s in user:
        out.append((f"user_{name}", s))
    given = [*arms, *(f"user_{name}" for name, _ in user)]
    for i, (arm, s) in enumerate(out):
        for j in range(i):
            if out[j][0] == arm or out[j][1] == s:
                raise ValueError(f"instruction_time: arms {given[j]!r} and {given[i]!r} are the same settings "
                                 f"({arm}); give each arm once")
    return tuple(out)


@dataclass(frozen=True)
class ITPIStudySettings:
    """The ITPI family's environment and arms.

    Attributes:
        days: Simulated days per run [d].
        seeds: Number of seeds 0..seeds-1 (each sets the weather and the controllers' randomness).
        arms: ((name, ControllerSpec), ...).
        plant: The plant (``PlantSetup``: parameters, loop tunings, integrator, sensors).
        cost: ``CostParameters`` (the agent's reward and the cost reported).
        weather: ``WeatherSettings`` of the random weather.
        start_do_setpoint_g_m3: The DO set-point of the steady state every run starts from [g O2/m3], on
            the mean influent of the first ``start_mean_days``.
        start_mean_days: The days of influent that steady state averages [d].
        official_influent: The weather blocks are the official BSM1 files shipped with the package
            (``plant.inputs.influent.OFFICIAL_DATA_DIR``; 14-day blocks), else the built-in influent.
        warmup_constant_d: The warm-up on the official constant influent that ``days`` start with [d].
        warmup_dry_d: Then the warm-up on the dry file [d] (the random weather follows it).
        snapshot_every_d: A learning agent's state is kept every this many days [d] (0: never).
        preset: The name of the preset these settings came from, for reports (``presets.py``).
    """

    days: int = 730
    seeds: int = 5
    arms: tuple = arm_specs()
    plant: PlantSetup = PlantSetup()
    cost: CostParameters = CostParameters()
    weather: WeatherSettings = WeatherSettings()
    start_do_setpoint_g_m3: float = 1.2
    start_mean_days: float = 7.0
    official_influent: bool = False
    warmup_constant_d: int = 0
    warmup_dry_d: int = 0
    snapshot_every_d: int = 365
    preset: str = "daily"

    def __post_init__(self):
        if not (isinstance(self.days, int) and 1 <= self.days <= MAX_DAYS):
            raise ValueError(f"--days / ITPIStudySettings.days must be an integer from 1 to {MAX_DAYS} (100 years), "
                             f"got {self.days!r}")
        if not (isinstance(self.seeds, int) and self.seeds >= 1):
            raise ValueError(f"--seeds / ITPIStudySettings.seeds must be an integer >= 1, got {self.seeds!r}")
        names = [a for a, _ in self.arms]
        if len(set(names)) != len(names):
            raise ValueError(f"ITPIStudySettings.arms: arm names must be unique, got {names}")
        if "operator" not in names:
            raise ValueError("ITPIStudySettings.arms must include 'operator' (every saving is measured against it)")
        for name, s in self.arms:
            if not isinstance(s, ControllerSpec):
                raise ValueError(f"ITPIStudySettings.arms: {name!r} must map to a ControllerSpec, got "
                                 f"{type(s).__name__}")
            obj = s.settings_object()
            measured = self.plant.instrumentation.signals
            agent = isinstance(obj, (ITPISettings, DeepRLSettings))
            missing = [n for n in obj.signals if n not in measured] if agent else []
            if missing:
                raise ValueError(
                    f"instruction_time: arm {name!r} reads {missing}, which no sensor of the plant measures "
                    f"(measured: {', '.join(measured)}); choose a state the sensors cover or add a sensor "
                    "(plant.instrumentation.sensors.Instrumentation.with_sensor)")
            if agent and obj.instruction_time_d > self.days:
                raise ValueError(
                    f"instruction_time: arm {name!r} instructs for {obj.instruction_time_d:g} d, longer than the "
                    f"run ({self.days} d); choose --days >= {obj.instruction_time_d:g} or leave that arm out "
                    "with --settings")
        if self.official_influent and self.weather.block_days != 14:
            raise ValueError("ITPIStudySettings: with official_influent each weather block is one whole 14-day BSM1 "
                             f"file; set weather.block_days = 14 (got {self.weather.block_days})")
        if not (isinstance(self.snapshot_every_d, int) and self.snapshot_every_d >= 0):
            raise ValueError(f"ITPIStudySettings.snapshot_every_d must be an integer >= 0 days, "
                             f"got {self.snapshot_every_d!r}")
        self.scenario(0)  # the weather and its warm-up are checked here, before any work

    @property
    def arm_names(self) -> tuple:
        return tuple(a for a, _ in self.arms)

    def spec_of(self, arm: str) -> ControllerSpec:
        return dict(self.arms)[arm]

    @property
    def warmup_d(self) -> int:
        """The warm-up before the random weather [d]."""
        return self.warmup_constant_d + self.warmup_dry_d

    def scenario(self, seed: int) -> RandomWeather:
        return RandomWeather(self.days, seed, self.weather,
                             official_dir=str(OFFICIAL_DATA_DIR) if self.official_influent else None,
                             warmup_constant_d=self.warmup_constant_d, warmup_dry_d=self.warmup_dry_d)

    @property
    def snapshot_days(self) -> tuple:
        """When a learning agent's state is kept [d]: every ``snapshot_every_d`` days, and at the end."""
        if not self.snapshot_every_d:
            return ()
        return tuple(sorted(set(range(self.snapshot_every_d, self.days + 1, self.snapshot_every_d)) | {self.days}))

    def traces_of(self, arm: str) -> tuple:
        """The series kept for an arm: the default ones and, for an agent, its state signals (so that
        a baseline's run does not depend on where the agents read their state)."""
        obj = self.spec_of(arm).settings_object()
        extra = obj.signals if isinstance(obj, (ITPISettings, DeepRLSettings)) else ()
        return DEFAULT_TRACES + tuple(n for n in extra if n not in DEFAULT_TRACES)

    def run_settings(self, arm: str, seed: int) -> RunSettings:
        """The run of ``arm`` for ``seed``. An instructed arm replays the operator arm's run over its
        instruction (``RunSettings.replay_from``: the same numbers without simulating those days again),
        and the operator arm keeps a tape as long as the longest instruction (``tape_days``)."""
        rs = self._run(arm, seed)
        if arm == "operator":
            longest = max((self.instruction_d(a) for a in self.arm_names if a != "operator"), default=0.0)
            return dataclasses.replace(rs, tape_days=longest)
        if self.instruction_d(arm) > 0 and "operator" in self.arm_names:
            return dataclasses.replace(rs, replay_from=self.run_settings("operator", seed))
        return rs

    def _run(self, arm: str, seed: int) -> RunSettings:
        learns = isinstance(self.spec_of(arm).settings_object(), ITPISettings)
        return RunSettings(self.plant, self.scenario(seed), self.spec_of(arm), self.cost,
                           SteadyStart(self.start_do_setpoint_g_m3, self.start_mean_days), seed=seed,
                           traces=self.traces_of(arm), snapshot_days=self.snapshot_days if learns else (),
                           label=f"{arm}_seed{seed}")

    def instruction_d(self, arm: str) -> float:
        """The days [d] the operator instructs ``arm`` (0 for an arm without instruction)."""
        return float(getattr(self.spec_of(arm).settings_object(), "instruction_time_d", 0.0) or 0.0)

    def all_runs(self) -> list:
        return [self.run_settings(a, s) for s in range(self.seeds) for a in self.arm_names]

    def agent_settings(self) -> ITPISettings | None:
        """The ITPI settings of the agents (the first agent arm's, instruction time aside)."""
        for _, s in self.arms:
            obj = s.settings_object()
            if isinstance(obj, ITPISettings):
                return obj
        return None

    def operator_settings(self) -> OperatorSettings:
        return self.spec_of("operator").settings_object()


WEATHER_CODE = {w: i for i, w in enumerate(WEATHERS)}  # dry 0, rain 1, storm 2 in the arrays


def load_study(settings: ITPIStudySettings, store: Store, seeds=None, command: str = "python -m "
               "experiments.instruction_time") -> dict:
    """{arm: {series: array (n_seeds, n_steps), 'summary': [per-seed evaluation], 'run_settings': [...],
    'compute_s': [per-seed compute time [s], NaN where not recorded]}} read from the store (only runs made
    with exactly these settings), of every seed of the settings (``seeds``: these only). A run missing or
    not trusted (damaged, edited: the store's warning says which) is a ``MissingRunError`` naming every
    one of them: no table is made over fewer seeds than the settings ask."""
    seeds = list(range(settings.seeds)) if seeds is None else list(seeds)
    loaded, missing = {}, []
    for arm in settings.arm_names:
        for seed in seeds:
            res = store.load(settings.run_settings(arm, seed))
            if res is None:
                missing.append(f"{arm} seed {seed}")
            loaded[arm, seed] = res
    if missing:
        shown = ", ".join(missing[:12]) + (f" and {len(missing) - 12} more" if len(missing) > 12 else "")
        raise MissingRunError(
            f"the store {store.root} lacks {len(missing)} of the {len(loaded)} runs of these settings, missing or not "
            f"trusted ({shown}); make them with {command} (the same options, without --plot-only)")
    study = {}
    for arm in settings.arm_names:
        runs = [loaded[arm, seed] for seed in seeds]
        d = {k: np.stack([r.steps[k] for r in runs]) for k in ("cost_EUR", "energy_EUR", "sludge_EUR", "fines_EUR")}
        d["DO_setpoint"] = np.stack([r.trace("DO5_setpoint_g_m3")[:-1] for r in runs])
        d["S_NH5"] = np.stack([r.trace("tank5.S_NH")[:-1] for r in runs])
        d["S_O5"] = np.stack([r.trace("tank5.S_O")[:-1] for r in runs])
        d["traces"] = {name: np.stack([r.trace(name)[:-1] for r in runs]) for name in settings.traces_of(arm)}
        if all("td_error_EUR" in r.infos for r in runs):
            d["td_error_EUR"] = np.stack([r.infos["td_error_EUR"] for r in runs])
        d["snapshots"] = [r.meta.get("controller_snapshots") or {} for r in runs]
        d["weather"] = np.stack([np.array([WEATHER_CODE[w] for w in r.weather[:-1]], np.int8) for r in runs])
        d["summary"] = [_summary(r.meta["evaluation"]) for r in runs]
        d["run_settings"] = [r.meta["settings"] for r in runs]
        d["compute_s"] = [float(r.meta.get("compute_s", np.nan)) for r in runs]
        d["controller_name"] = runs[0].meta.get("controller_name", arm)
        study[arm] = d
    return study


def _summary(ev: dict) -> dict:
    return {"EQI_kgPU_d": ev["EQI_kgPU_d"], "OCI": ev["OCI"],
            "violations_percent": {k: v["percent_of_time"] for k, v in ev["violations"].items()}}


def instruction_days_of(setting: str) -> float | None:
    return float(setting[5:-1]) if setting.startswith("itpi_") else None


def label_of(setting: str) -> str:
    if setting == "operator":
        return "operator"
    if setting.startswith("fixed_"):
        return f"fixed DO {setting[6:]}"
    if setting.startswith("user_"):
        return setting[5:]
    if deep_arm_of(setting) is not None:
        algo, d = deep_arm_of(setting)
        return f"{algo.upper()}, " + ("no instruction" if d == 0 else f"{d:g} d instruction")
    d = instruction_days_of(setting)
    return "no instruction" if d == 0 else f"{d:g} d instruction"


def shares_of(d: dict) -> dict:
    """Shares [-] of energy, sludge and fines in an arm's total cost (all seeds pooled)."""
    return cost_shares(*(float(d[f"{k}_EUR"].sum()) for k in ("energy", "sludge", "fines")))


__all__ = ["ITPIStudySettings", "load_study", "WEATHER_CODE", "label_of",
           "instruction_days_of", "shares_of",
           "arm_specs", "cost_of_form", "itpi_arm", "deep_arm_of", "INSTRUCTION_DAYS", "PAPER_ARMS",
           "BASELINE_ARMS", "DEFAULT_ARMS", "COST_FORMS"]
