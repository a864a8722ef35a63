"""The scoreboard's settings: rows (a controller and its plant variant), weathers, sensors, noise
seeds and the cost forms reported; and the runs they make (``ScoreboardSettings.runs``).

The protocol per row (``ScoreboardSettings.dry_run``, ``weather_run``): the steady state of the BSM1
default closed loop on the official constant influent (``core.runs.BenchmarkStart``, one start for
every row), the 14-day official dry file under the row's controller (one stored run), then each
14-day weather file from that run's end state (``FromRun``: the dry run is shared by the row's three
weather runs), evaluated over the weather file's days 7-14.

Choices made here:
- every row starts from the BSM1 default's steady state, not from its own (the published protocol
  for the default; a departure for the others, and the report says so); the ammonium cascade of the
  ABAC rows starts with its integral at zero;
- with the official noise each 14-day run reads the noise file from its own start, as the official
  Simulink runs do (``plant.instrumentation.sensors``); with seeded noise the weather file follows the dry one in time
  (days 14-28 of one seeded sequence, as ``experiments/bsm1_validation/`` runs it);
- the ABAC cascade is tuned once (``controllers.abac.tune_abac``) on the BSM1 sensors without noise
  plus the influent NH4 sensor, whatever ``--sensors`` is (the tuning a plant would get); the ABAC rows'
  plant is the row's sensors plus the influent NH4 sensor;
- the NMPC rows planning from the EKF start it at the protocol's start state (the published steady state
  every row starts from, known to whoever runs the benchmark), and carry it on from the dry run into
  each weather run (``weather_run``'s ``trained_by``), as a plant's estimator runs on; starting it
  afresh at a weather file would lose the biomass it carries by the model;
- the frozen ITPI row is the agent trained in the ``paper`` preset (two years of random weather on
  the authors' sensors), greedy, not learning; the learning row goes on learning from that state;
- the operation cost of every row is charged in each reported cost form (``extra_costs`` of the weather
  runs); the controllers that read a cost (the NMPC's objective) get the consistent form;
- ``days`` scales the protocol down (dry and weather runs of ``days`` [d], evaluated over the second
  half): for tests only; 14 d is the protocol.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field

from controllers.registry import ControllerSpec, spec
from plant.bsm1.simulator import PlantSetup
from plant.economics.cost import COST_FORMS, CostParameters
from plant.inputs.influent import OFFICIAL_DATA_DIR, STEPS_PER_DAY, WEATHERS
from plant.inputs.scenarios import OfficialFile
from plant.instrumentation.sensors import BSM1, BSM1_OFFICIAL_NOISE, IDEAL
from plant.simulation.solver import SolverSettings

from ..core.paths import DATA
from ..core.runs import BenchmarkStart, FromRun, RunSettings
from ..setups.presets import STUDY_SOLVER, preset

STORE = DATA / "bsm1_scoreboard" / "store"
SENSOR_CHOICES = {"bsm1_official": BSM1_OFFICIAL_NOISE, "ideal": IDEAL, "bsm1": BSM1}
"""``--sensors``: bsm1_official (default): the BSM1 sensors and KLa5 actuator with the official noise
file; ideal: true values, no noise (the published ideal case); bsm1: the BSM1 sensors with seeded noise
(``--noise-seeds N`` realisations)."""
PUBLISHED_CASE = {"bsm1_official": "default_with_sensor_noise", "ideal": "ideal_sensors_no_noise"}
"""The published case of the default row per sensor set (``experiments/data/bsm1_reference.json``)."""
DEFAULT_ROW = "default"
TRACES = ("DO5_setpoint_g_m3", "tank5.S_NH", "tank5.S_O")
PROTOCOL_DAYS = 14.0


@dataclass(frozen=True)
class Row:
    """One row of the scoreboard.

    Attributes:
        name: Its name.
        controller: The controller (a registry spec).
        label: How the report names it.
        cascade: Whether its plant has the ammonium cascade (the ABAC rows).
        trained: Whether it starts from the agent trained in the ``paper`` preset.
    """

    name: str
    controller: ControllerSpec
    label: str
    cascade: bool = False
    trained: bool = False
    @property
    def do_tanks(self) -> tuple:
        """The aerated tanks whose DO loops the row's controller sets (``ControllerSpec.do_tanks``): (5,),
        or (3, 4, 5) for the rows on every handle, whose plant then has the DO sensors and KLa actuators
        of tanks 3 and 4 that tank 5 has (``plant.instrumentation.sensors.Instrumentation.with_do_loops``)."""
        return self.controller.do_tanks

    @property
    def estimates(self) -> bool:
        """Whether the controller plans from a state estimator (an NMPC with ``state_source='ekf'``)."""
        return self.controller.name == "nmpc" and self.controller.settings_object().state_source == "ekf"


def _nmpc(forecast: str, state_source: str, **more) -> ControllerSpec:
    return spec("nmpc", forecast=forecast, state_source=state_source, **more)


ALL_TANKS = (3, 4, 5)
MULTI_HANDLES = ("DO3", "DO4", "DO5", "Q_a")
"""The handles of the NMPC rows on every handle it plans: the DO of tanks 3-5 and the internal recycle."""


def _itpi(learning: bool) -> ControllerSpec:
    taught = itpi_training_run().controller
    return taught.with_settings(instruction_time_d=0.0, epsilon=0.0 if not learning else
                                taught.kwargs.get("epsilon", 0.0), learning=learning)


@functools.cache
def itpi_training_run() -> RunSettings:
    """The ITPI agent's training run of the ``paper`` preset (two years of random weather)."""
    return preset("paper").run_settings("itpi_0d", 0)


def row_table() -> dict:
    """Every row the scoreboard knows, by name (the ITPI rows are built when asked for)."""
    return {
        "open_loop": lambda: Row("open_loop", spec("fixed", do_setpoint_g_m3=None), "open loop"),
        "default": lambda: Row("default", spec("fixed", do_setpoint_g_m3=2.0), "BSM1 default (DO 2, NO3 1)"),
        "operator": lambda: Row("operator", spec("operator"), "weather operator"),
        "abac": lambda: Row("abac", spec("abac"), "ABAC", cascade=True),
        "abac_ff": lambda: Row("abac_ff", spec("abac_ff"), "ABAC + FF", cascade=True),
        "itpi_frozen": lambda: Row("itpi_frozen", _itpi(False), "ITPI (paper, frozen)", trained=True),
        "itpi_learning": lambda: Row("itpi_learning", _itpi(True), "ITPI (paper, learning)", trained=True),
        "nmpc_oracle": lambda: Row("nmpc_oracle", _nmpc("perfect", "oracle"), "NMPC perfect (oracle)"),
        "nmpc_ekf": lambda: Row("nmpc_ekf", _nmpc("perfect", "ekf"), "NMPC perfect (EKF)"),
        "nmpc_diurnal_oracle": lambda: Row("nmpc_diurnal_oracle", _nmpc("diurnal", "oracle"), "NMPC diurnal (oracle)"),
        "nmpc_diurnal_ekf": lambda: Row("nmpc_diurnal_ekf", _nmpc("diurnal", "ekf"), "NMPC diurnal (EKF)"),
        # every handle: the DO of tanks 3-5 (and the NMPC's Q_a)
        "default_3": lambda: Row("default_3", spec("fixed", do_setpoint_g_m3=2.0, tanks=ALL_TANKS),
                                 "DO 2 in tanks 3-5 (NO3 1)"),
        "operator_3": lambda: Row("operator_3", spec("operator", tanks=ALL_TANKS), "weather operator, tanks 3-5"),
        "abac_3": lambda: Row("abac_3", spec("abac", tanks=ALL_TANKS), "ABAC, tanks 3-5", cascade=True),
        "abac_ff_3": lambda: Row("abac_ff_3", spec("abac_ff", tanks=ALL_TANKS), "ABAC + FF, tanks 3-5", cascade=True),
        "nmpc_multi_oracle": lambda: Row("nmpc_multi_oracle", _nmpc("perfect", "oracle", handles=MULTI_HANDLES),
                                         "NMPC DO 3-5 + Q_a (oracle)"),
        "nmpc_multi_ekf": lambda: Row("nmpc_multi_ekf", _nmpc("perfect", "ekf", handles=MULTI_HANDLES),
                                      "NMPC DO 3-5 + Q_a (EKF)"),
    }


ROW_NAMES = tuple(row_table())
DEFAULT_ROWS = ("open_loop", "default", "operator", "abac", "abac_ff", "itpi_frozen", "default_3", "operator_3",
                "abac_3", "abac_ff_3")
"""The rows of ``python -m experiments.bsm1_scoreboard``, chosen for at most ~45 min on 2 cores: measured
here, a rule-based row's 14-day run costs 20-30 s of CPU and the ITPI training of the ``paper`` preset
(730 d, made once, borrowed from the ITPI store where held) about 20-25 min, while an NMPC decision
costs 1.4 s of CPU (EKF, official noise; 1.3-2.9 s of wall time each on a loaded machine), about
2 h of CPU per NMPC row (4 runs x 1344 decisions). The NMPC rows and the learning ITPI are optional
(``--rows``, e.g. ``--rows default,nmpc_oracle,nmpc_ekf``)."""


def rows_named(names) -> tuple:
    """The rows of ``names``; an unknown name is a ValueError listing the valid ones."""
    table = row_table()
    unknown = [n for n in names if n not in table]
    if unknown:
        raise ValueError(f"--rows: unknown row(s) {unknown}; expected some of {', '.join(table)}")
    if len(set(names)) != len(names):
        raise ValueError(f"--rows: a row is named twice in {list(names)}")
    return tuple(table[n]() for n in names)


def user_row(name: str, controller: ControllerSpec) -> Row:
    """A row of a user's controller (``--controller mod:Cls --set k=v``)."""
    return Row(name, controller, name)


@dataclass(frozen=True)
class ScoreboardSettings:
    """The scoreboard: its rows on the BSM1 protocol.

    Attributes:
        rows: The ``Row`` s.
        weathers: Some of ``plant.inputs.influent.WEATHERS``.
        sensors: A name of ``SENSOR_CHOICES``.
        noise_seeds: Seeded noise realisations (``sensors='bsm1'`` only; else 1).
        cost_forms: The forms of ``plant.economics.cost.COST_FORMS`` whose cost [EUR/d] is reported.
        cascade: The tuned ammonium cascade of the ABAC rows (``plant.instrumentation.loops.AmmoniaCascade``,
            None without ABAC rows).
        days: Length of the dry and of each weather run [d] (14: the protocol; less only to scale it
            down), evaluated over the second half.
        data_dir: The official files (their content hash is in each scenario's key).
        solver: How every row's plant is integrated (``experiments.setups.presets.STUDY_SOLVER``).
        cascade_3: The cascade of the ABAC rows on tanks 3-5, tuned by stepping their DO set-points together
            (None without such rows).
    """

    rows: tuple
    weathers: tuple = WEATHERS
    sensors: str = "bsm1_official"
    noise_seeds: int = 1
    cost_forms: tuple = tuple(COST_FORMS)
    cascade: object = None
    days: float = PROTOCOL_DAYS
    data_dir: str = field(default=str(OFFICIAL_DATA_DIR), metadata={"store_key": False})
    solver: SolverSettings = STUDY_SOLVER
    cascade_3: object = field(default=None, metadata={"store_key": "unless_none"})

    def __post_init__(self):
        bad = [w for w in self.weathers if w not in WEATHERS]
        if bad or not self.weathers:
            raise ValueError(f"--weathers: unknown weather(s) {bad}; expected some of {', '.join(WEATHERS)}")
        if self.sensors not in SENSOR_CHOICES:
            raise ValueError(f"--sensors: unknown sensor set {self.sensors!r}; expected one of "
                             f"{', '.join(SENSOR_CHOICES)}")
        if not (isinstance(self.noise_seeds, int) and self.noise_seeds >= 1):
            raise ValueError(f"--noise-seeds must be an integer >= 1, got {self.noise_seeds!r}")
        if self.noise_seeds > 1 and self.sensors != "bsm1":
            raise ValueError(f"--noise-seeds {self.noise_seeds}: seeded realisations need --sensors bsm1 (the "
                             f"{self.sensors} sensors have one noise sequence or none)")
        bad = [f for f in self.cost_forms if f not in COST_FORMS]
        if bad or not self.cost_forms:
            raise ValueError(f"--cost-forms: unknown cost form(s) {bad}; expected some of {', '.join(COST_FORMS)}")
        names = [r.name for r in self.rows]
        if not names or len(set(names)) != len(names):
            raise ValueError(f"the rows must be named once each, got {names}")
        for i, r in enumerate(self.rows):  # one controller once: 'sp=2.5' and 'sp=2.50' are the same settings
            for q in self.rows[:i]:
                if (q.controller, q.cascade, q.trained) == (r.controller, r.cascade, r.trained):
                    raise ValueError(f"rows {q.name!r} and {r.name!r} are the same controller with the same settings "
                                     f"({r.controller.describe()}); give each row once")
        if any(r.cascade and r.do_tanks == (5,) for r in self.rows) and self.cascade is None:
            raise ValueError("ScoreboardSettings: the ABAC rows need the tuned cascade "
                             "(cascade=tune_abac(...).cascade)")
        if any(r.cascade and r.do_tanks != (5,) for r in self.rows) and self.cascade_3 is None:
            raise ValueError("ScoreboardSettings: the ABAC rows on tanks 3-5 need their tuned cascade "
                             "(cascade_3=tune_abac(..., ABACTuningSettings(tanks=(3, 4, 5))).cascade)")
        if not (self.days > 0 and abs(self.days * STEPS_PER_DAY - round(self.days * STEPS_PER_DAY)) < 1e-9
                and self.days <= PROTOCOL_DAYS):
            raise ValueError(f"--days must be a whole number of 15-min steps in (0, 14] d, got {self.days!r}")

    @property
    def row_names(self) -> tuple:
        return tuple(r.name for r in self.rows)

    def row(self, name: str) -> Row:
        return next(r for r in self.rows if r.name == name)

    @property
    def seeds(self) -> tuple:
        return tuple(range(self.noise_seeds))

    @property
    def instrumentation(self):
        return SENSOR_CHOICES[self.sensors]

    def plant(self, row: Row) -> PlantSetup:
        """The row's plant: the sensor set, instrumented for the DO loops of the row's tanks (plus the
        influent NH4 sensor and the cascade of its tanks for ABAC)."""
        inst = self.instrumentation.with_do_loops(row.do_tanks)
        if not row.cascade:
            return PlantSetup(instrumentation=inst, solver=self.solver)
        from controllers.abac import INFLUENT_NH4_SENSOR, abac_setup
        if not inst.ideal:
            inst = inst.with_sensor(INFLUENT_NH4_SENSOR)
        cascade = self.cascade if row.do_tanks == (5,) else self.cascade_3
        return abac_setup(PlantSetup(instrumentation=inst, solver=self.solver), cascade)

    def file(self, weather: str, start_d: float = 0.0) -> OfficialFile:
        return OfficialFile(weather, self.data_dir, start_d)

    def decision_every(self, row: Row) -> int:
        """Plant steps per decision: the NMPC's decision interval, else every 15-min step."""
        if row.controller.name != "nmpc":
            return 1
        return int(round(row.controller.settings_object().decision_d * STEPS_PER_DAY))

    def cost_parameters(self) -> tuple:
        return tuple(CostParameters.of_form(f) for f in self.cost_forms)

    def dry_run(self, row: Row, seed: int = 0) -> RunSettings:
        """The row's 14-day dry run from the BSM1 default's steady state on the constant influent."""
        start = BenchmarkStart(self.file("const"))
        return RunSettings(self.plant(row), self.file("dry"), row.controller, CostParameters(),
                           start, seed=seed, days=float(self.days),
                           decision_every=self.decision_every(row),
                           trained_by=itpi_training_run() if row.trained else None, traces=TRACES,
                           label=f"sb-{row.name}-pre-{self.sensors}-s{seed}",
                           estimator_start=start if row.estimates else None)

    def weather_run(self, row: Row, weather: str, seed: int = 0) -> RunSettings:
        """The row's run of the ``weather`` file from the end of its dry run, evaluated over its second half."""
        dry = self.dry_run(row, seed)
        shift = float(self.days) if self.sensors == "bsm1" else 0.0
        return RunSettings(self.plant(row), self.file(weather, shift), row.controller, CostParameters(),
                           FromRun(dry), seed=seed, days=float(self.days), decision_every=self.decision_every(row),
                           trained_by=dry if row.trained or row.estimates else None, traces=TRACES,
                           label=f"sb-{row.name}-{weather}-{self.sensors}-s{seed}",
                           evaluate_from_d=float(self.days) / 2, extra_costs=self.cost_parameters())

    def dry_runs(self) -> list:
        return [self.dry_run(r, s) for r in self.rows for s in self.seeds]

    def runs(self) -> dict:
        """{(row, weather, seed): RunSettings} of every evaluated run."""
        return {(r.name, w, s): self.weather_run(r, w, s) for r in self.rows for w in self.weathers
                for s in self.seeds}

    def departures(self) -> list:
        """Where the runs depart from the published BSM1 protocol, in the report's words."""
        out = []
        if any(r.name != DEFAULT_ROW for r in self.rows):
            out.append("Every row starts from the steady state of the BSM1 default closed loop on the constant "
                       "influent (the published start for the default row; for the other rows a common start, "
                       "the ABAC cascade's integral at zero), not from a steady state under its own controller.")
        if self.days != PROTOCOL_DAYS:
            out.append(f"Scaled down: dry and weather runs of {self.days:g} d (not 14 d), evaluated over their last "
                       f"{self.days / 2:g} d.")
        if self.sensors == "bsm1":
            out.append(f"Seeded noise ({self.noise_seeds} realisation(s)) instead of the official noise file; the "
                       "weather file follows the dry one in time in one noise sequence.")
        if any(r.estimates for r in self.rows):
            out.append("The NMPC rows planning from the EKF start it at the protocol's start state and carry it on "
                       "from the dry run into each weather run, as a plant's estimator runs on.")
        if any(r.trained for r in self.rows):
            out.append("The ITPI rows start from the agent trained in the 'paper' preset (authors' sensors, two years "
                       "of random weather); the learning row goes on learning in the dry and weather runs.")
        return out


def scoreboard_settings(rows=DEFAULT_ROWS, *, extra: tuple = (), weathers=WEATHERS, sensors: str = "bsm1_official",
                        noise_seeds: int = 1, cost_forms=tuple(COST_FORMS), days: float = PROTOCOL_DAYS,
                        data_dir=OFFICIAL_DATA_DIR, cascade=None, cascade_3=None,
                        solver: SolverSettings = STUDY_SOLVER) -> ScoreboardSettings:
    """The settings of named ``rows`` plus ``extra`` user rows; the ABAC cascades tuned where needed."""
    chosen = rows_named(tuple(rows)) + tuple(extra)
    ScoreboardSettings(tuple(r for r in chosen if not r.cascade) or rows_named((DEFAULT_ROW,)), tuple(weathers),
                       sensors, noise_seeds, tuple(cost_forms), None, float(days))  # names checked before tuning
    one = any(r.cascade and r.do_tanks == (5,) for r in chosen)
    three = any(r.cascade and r.do_tanks != (5,) for r in chosen)
    if one and cascade is None:
        cascade = tuned_cascade()
    if three and cascade_3 is None:
        cascade_3 = tuned_cascade(ALL_TANKS)
    return ScoreboardSettings(chosen, tuple(weathers), sensors, noise_seeds, tuple(cost_forms),
                              cascade if one else None, float(days), str(data_dir),
                              cascade_3=cascade_3 if three else None, solver=solver)


@functools.cache
def tuned_cascade(tanks: tuple = (5,)):
    """The ABAC cascade of ``tanks``: ``tune_abac`` on the BSM1 sensors without noise plus the influent NH4
    sensor (instrumented for the DO loops of ``tanks``)."""
    from controllers.abac import ABAC_SENSORS, ABACTuningSettings, tune_abac
    if tanks == (5,):
        return tune_abac(PlantSetup(instrumentation=ABAC_SENSORS)).cascade
    return tune_abac(PlantSetup(instrumentation=ABAC_SENSORS.with_do_loops(tanks)),
                     ABACTuningSettings(tanks=tanks)).cascade


__all__ = ["ScoreboardSettings", "Row", "scoreboard_settings", "rows_named", "user_row", "ROW_NAMES", "DEFAULT_ROWS",
           "WEATHERS", "SENSOR_CHOICES", "STORE", "PUBLISHED_CASE", "DEFAULT_ROW", "itpi_training_run"]
