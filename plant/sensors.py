"""The BSM1 sensors, actuators and measurement noise: what a real controller sees and moves.

From the BSM1 description (Alex et al. 2008, section on sensors and actuators) and the official
Matlab set-up (``sensorinit.m``):

- a continuous sensor is a chain of ``order`` equal first-order lags 1/(T s + 1)^n whose step
  response reaches 90 % at the class's response time T90: T = T90 / 3.89 for n = 2 (class A) and
  T = T90 / 11.7724 for n = 8 (classes B0, C0) -- the official factors (the exact gamma-quantiles
  are 3.8897 and 11.7709: the official T90 is 0.01 % short of the nominal one, below anything a
  test of this plant can see);
- the measured signal is the filter output plus noise, saturated to the measuring range:
  y = min(max(z_n + e(t) * sd, range_min), range_max), sd = 2.5 % of range_max; e(t) is a
  standard normal sequence sampled once a minute and read linearly between its samples (as the
  official noise file is read by Simulink's From Workspace block);
- a KLa actuator is a chain of 2 lags with T90 = 4 min on the commanded KLa (the BSM1 default has
  one, on KLa5).

Two sources of the standard-normal sequence e(t) (``Instrumentation.noise_source``):
- ``"official"``: the predefined noise file of the official BSM1 package (``OFFICIAL_NOISE_FILE``,
  variable ``SENSORNOISE``, 14 days of 1-min samples); each stateful sensor reads the file's column
  of its class (``OFFICIAL_NOISE_COLUMN``: A column 2, B0 and B1 column 3, C0 column 4, as the
  template lines of the official ``sensorinit.m``), so sensors of one class share one sequence;
- ``"seeded"`` (the default): a seeded generator (``NoiseSequence``), one independent stream per
  sensor and day, so a run's noise does not depend on how it is cut into steps; it has no end and is
  the source for runs longer than the file.

Choices the description leaves open, made here:
- the official file is read from each run's own start (``OfficialNoise``): a simulation starting at
  t0 reads the file's row of time t - t0, as Simulink's From Workspace block reads it from the start
  of every simulation; so each 14-day run of the BSM1 protocol (the dry file, then the weather file)
  reads it from its beginning. A run longer than the file is refused, not wrapped or extended;
- the sensors a supervisory controller may use beyond the two BSM1 loop sensors, and their ranges
  (NH4 0-20 g N/m3 class B0, TSS 0-10000 g SS/m3 class A, influent flow 0-100000 m3/d class A),
  are this package's defaults; every sensor is a ``Sensor`` a study may replace;
- sampled classes (B1, C1, D) are not modelled: their sample-and-hold with a delay of one sample
  cannot be a state of a continuous system integrated over 15-min steps; the continuous classes
  A, B0, C0 are.

An ``ideal`` sensor has no state, no noise and no range: it reads the true value. The ideal
instrumentation (``IDEAL``) is the plant as it was before sensors existed, to the last bit.
"""
from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .components import N_TANKS, state_names


@dataclass(frozen=True)
class SensorClass:
    """A BSM1 sensor class.

    Attributes:
        name: Its name (A, B0, ...).
        T90_min: Response time of its chain of lags [min].
        order: The number of lags in the chain [-].
        t90_factor: The lags' time constant is T90 / this [-].
        noise_fraction: Noise standard deviation as a share of the upper measuring limit [-].
    """

    name: str
    T90_min: float
    order: int
    t90_factor: float
    noise_fraction: float = 0.025

    @property
    def time_constant_d(self) -> float:
        """Time constant T [d] of each lag of the chain."""
        return self.T90_min / (24 * 60) / self.t90_factor


SENSOR_CLASSES = {
    "ideal": SensorClass("ideal", 0.0, 0, 1.0, 0.0),
    "A": SensorClass("A", 1.0, 2, 3.89),
    "B0": SensorClass("B0", 10.0, 8, 11.7724),
    "C0": SensorClass("C0", 20.0, 8, 11.7724),
}
"""The continuous BSM1 sensor classes (and ``ideal``), by name."""

KLA_ACTUATOR = SensorClass("KLa actuator", 4.0, 2, 3.89, 0.0)
"""The BSM1 KLa actuator: T90 = 4 min, two lags (no noise)."""

NOISE_SAMPLE_MIN = 1.0
"""The noise is sampled once a minute [min] (BSM1 description)."""
NOISE_SOURCES = ("seeded", "official")
"""Where the standard-normal noise sequence comes from (``Instrumentation.noise_source``)."""
OFFICIAL_NOISE_FILE = Path(__file__).resolve().parent / "data" / "bsm1" / "sensornoise_bsm1.mat"
"""The official BSM1 noise file, shipped with the package (provenance in ``data/bsm1/README.md``)."""
OFFICIAL_NOISE_VARIABLE = "SENSORNOISE"
OFFICIAL_NOISE_DAYS = 14.0
"""The official noise file covers 14 d [d] in 1-min samples: 20161 rows, time 0 to 14 d."""
OFFICIAL_NOISE_COLUMNS = 26
OFFICIAL_NOISE_COLUMN = {"A": 2, "B0": 3, "C0": 4}
"""The file's column (1-based, column 1 is the time [d]) each modelled sensor class reads (official
``sensorinit.m``; its sampled class B1, not modelled here, would read column 3)."""
NOISE_KNOTS = 15
"""Noise segments per integration step: an in-loop sensor's noise enters the integrator as a
piecewise-linear input with this many equal segments, one minute each for the 15-min BSM1 steps."""


def measurable_signals() -> tuple:
    """Names a sensor may measure: every plant state name, ``tankK.TSS`` [g SS/m3], ``influent.Q``
    [m3/d] and ``influent.S_NH`` [g N/m3] (the ammonium cascade's feedforward reads it)."""
    return (tuple(state_names()) + tuple(f"tank{k}.TSS" for k in range(1, N_TANKS + 1))
            + ("influent.Q", "influent.S_NH"))


@dataclass(frozen=True)
class Sensor:
    """One sensor.

    Attributes:
        signal: A name of ``measurable_signals()``, also the name the controller reads it by.
        sensor_class: A key of ``SENSOR_CLASSES``.
        range_min: Lower end of its measuring range [signal units].
        range_max: Upper end of its measuring range [signal units].
    """

    signal: str
    sensor_class: str = "A"
    range_min: float = 0.0
    range_max: float = 10.0

    def __post_init__(self):
        if self.sensor_class not in SENSOR_CLASSES:
            raise ValueError(f"Sensor({self.signal!r}).sensor_class must be one of {list(SENSOR_CLASSES)}, "
                             f"got {self.sensor_class!r}")
        if self.signal not in measurable_signals():
            raise ValueError(f"Sensor.signal {self.signal!r} is not measurable; expected a plant state name "
                             "(e.g. 'tank5.S_NH'), 'tankK.TSS' or 'influent.Q'")
        if not (np.isfinite(self.range_min) and np.isfinite(self.range_max) and self.range_max > self.range_min):
            raise ValueError(f"Sensor({self.signal!r}): range_max ({self.range_max!r}) must be finite and above "
                             f"range_min ({self.range_min!r})")

    @property
    def cls(self) -> SensorClass:
        return SENSOR_CLASSES[self.sensor_class]

    @property
    def ideal(self) -> bool:
        return self.sensor_class == "ideal"

    @property
    def noise_sd(self) -> float:
        """Noise standard deviation [signal units]: the class's share of the upper measuring limit."""
        return self.cls.noise_fraction * self.range_max

    def describe(self, noise: bool = True) -> str:
        """One line; ``noise``: whether to state the noise sd (False where the noise is off)."""
        if self.ideal:
            return f"{self.signal}: ideal"
        c = self.cls
        return (f"{self.signal}: class {c.name} (T90 {c.T90_min:g} min, {c.order} lags), range "
                f"{self.range_min:g}-{self.range_max:g}" + (f", noise sd {self.noise_sd:g}" if noise else ""))


def _bsm1_sensors() -> tuple:
    return (Sensor("tank5.S_O", "A", 0.0, 10.0),      # the DO loop's sensor (class A, 0-10 g O2/m3)
            Sensor("tank2.S_NO", "B0", 0.0, 20.0),    # the nitrate loop's sensor (class B0, 0-20 g N/m3)
            Sensor("tank5.S_NH", "B0", 0.0, 20.0),    # supervisory: NH4 at the end of the aerated zone
            Sensor("tank5.TSS", "A", 0.0, 10000.0),   # supervisory: MLSS
            Sensor("influent.Q", "A", 0.0, 100000.0))  # supervisory: influent flow


def _ideal_sensors() -> tuple:
    """Ideal sensors on every signal a controller of this package reads: S_O and S_NH of each tank,
    S_NO of tank 2, the effluent (top settler layer) S_NH, the tank-5 TSS and the influent flow."""
    names = [f"tank{k}.{c}" for c in ("S_O", "S_NH") for k in range(1, N_TANKS + 1)]
    names += ["tank2.S_NO", "settler.layer1.S_NH", "tank5.TSS", "influent.Q"]
    return tuple(Sensor(n, "ideal", 0.0, 1.0) for n in names)


@dataclass(frozen=True)
class Instrumentation:
    """The plant's sensors and actuators.

    Attributes:
        sensors: A ``Sensor`` per measured signal (each signal once).
        kla_actuator_tanks: Tanks (1..5) whose KLa goes through the BSM1 actuator dynamics.
        noise: False switches the measurement noise off (the noise-free sensor dynamics).
        noise_source: Where the standard-normal sequence comes from: "seeded" (a generator seeded by the
            run's noise seed, any length) or "official" (the BSM1 noise file, each run read from its
            start, at most 14 d).
    """

    sensors: tuple = field(default_factory=_ideal_sensors)
    kla_actuator_tanks: tuple = ()
    noise: bool = False
    noise_source: str = "seeded"

    def __post_init__(self):
        signals = [s.signal for s in self.sensors]
        if not all(isinstance(s, Sensor) for s in self.sensors):
            raise ValueError("Instrumentation.sensors must be Sensor objects")
        dup = sorted({s for s in signals if signals.count(s) > 1})
        if dup:
            raise ValueError(f"Instrumentation.sensors: signal(s) {dup} measured twice; give each one sensor")
        if not all(isinstance(t, int) and 1 <= t <= N_TANKS for t in self.kla_actuator_tanks) or \
                len(set(self.kla_actuator_tanks)) != len(self.kla_actuator_tanks):
            raise ValueError(f"Instrumentation.kla_actuator_tanks must be distinct tanks 1..{N_TANKS}, "
                             f"got {self.kla_actuator_tanks!r}")
        if not isinstance(self.noise, bool):
            raise ValueError(f"Instrumentation.noise must be True or False, got {self.noise!r}")
        if self.noise_source not in NOISE_SOURCES:
            raise ValueError(f"Instrumentation.noise_source must be one of {list(NOISE_SOURCES)}, "
                             f"got {self.noise_source!r}")

    @property
    def signals(self) -> tuple:
        return tuple(s.signal for s in self.sensors)

    def sensor(self, signal: str) -> Sensor:
        for s in self.sensors:
            if s.signal == signal:
                return s
        raise KeyError(f"no sensor measures {signal!r}; the instrumentation measures {list(self.signals)}")

    def with_sensor(self, sensor: Sensor) -> Instrumentation:
        """A copy with ``sensor`` added (or replacing the one on the same signal)."""
        rest = tuple(s for s in self.sensors if s.signal != sensor.signal)
        return dataclasses.replace(self, sensors=rest + (sensor,))

    def with_do_loops(self, tanks) -> Instrumentation:
        """A copy instrumented for DO loops in ``tanks`` (of 3, 4, 5) as tank 5's is: a DO sensor of the same
        class and range in each tank that lacks one, and the KLa actuator dynamics on each where tank 5 has
        them (an ideal plant stays ideal). Under the official noise file the class-A sensors share its one
        class-A sequence, as in the official package's template."""
        if self.ideal:
            return self
        out = self
        if "tank5.S_O" in self.signals:
            do5 = self.sensor("tank5.S_O")
            for tank in tanks:
                if f"tank{tank}.S_O" not in out.signals:
                    out = out.with_sensor(Sensor(f"tank{tank}.S_O", do5.sensor_class, do5.range_min, do5.range_max))
        if 5 in self.kla_actuator_tanks:
            extra = tuple(t for t in sorted(tanks) if t not in out.kla_actuator_tanks)
            out = dataclasses.replace(out, kla_actuator_tanks=tuple(sorted(out.kla_actuator_tanks + extra)))
        return out

    @property
    def stateful_sensors(self) -> tuple:
        """The non-ideal sensors, in order: each has ``order`` filter states in the system."""
        return tuple(s for s in self.sensors if not s.ideal)

    @property
    def ideal(self) -> bool:
        """True where every sensor and actuator is ideal: the controllers read true values."""
        return not self.stateful_sensors and not self.kla_actuator_tanks

    @property
    def noisy(self) -> bool:
        return self.noise and any(s.noise_sd > 0 for s in self.stateful_sensors)

    def describe(self) -> str:
        acts = (", KLa actuator (T90 4 min) on tank(s) " + ", ".join(map(str, self.kla_actuator_tanks))
                if self.kla_actuator_tanks else ", ideal actuators")
        noise = "no noise"
        if self.noise and self.stateful_sensors:
            noise = "with noise" + (" (the official BSM1 noise file)" if self.noise_source == "official" else "")
        return "; ".join(s.describe(self.noise) for s in self.sensors) + acts + f"; {noise}"


IDEAL = Instrumentation()
"""Ideal sensors and actuators: the controllers read the true values (the BSM1 ideal case)."""
BSM1 = Instrumentation(sensors=_bsm1_sensors(), kla_actuator_tanks=(5,), noise=True)
"""The BSM1 default closed loop with sensors: DO class A, nitrate class B0, the KLa5 actuator,
noise on; and the supervisory NH4, TSS and flow sensors."""
BSM1_NOISE_FREE = dataclasses.replace(BSM1, noise=False)
"""The BSM1 sensor and actuator dynamics without noise."""
BSM1_OFFICIAL_NOISE = dataclasses.replace(BSM1, noise_source="official")
"""``BSM1`` with the noise of the official BSM1 noise file: the published ``default_with_sensor_noise``
case; for runs of at most 14 d (``OFFICIAL_NOISE_DAYS``)."""


class NoiseSequence:
    """Seeded standard-normal noise for each stateful sensor, sampled every ``NOISE_SAMPLE_MIN`` and
    read linearly between samples. ``at(t_d)`` gives one value per sensor; ``knots(t0_d, dt_d)`` the
    values at the ``NOISE_KNOTS + 1`` equally spaced times of a step. Day ``k`` of sensor ``j`` comes
    from its own generator (seed, j, k), so any time can be read in any order."""

    def __init__(self, instrumentation: Instrumentation, seed: int):
        if not (isinstance(seed, (int, np.integer)) and seed >= 0):
            raise ValueError(f"NoiseSequence: seed must be an integer >= 0, got {seed!r}")
        self.sensors = instrumentation.stateful_sensors
        self.on = instrumentation.noise
        self.seed = int(seed)
        self._per_day = int(round(24 * 60 / NOISE_SAMPLE_MIN))
        self._days: dict = {}

    def _day(self, k: int) -> np.ndarray:
        """Samples (n_sensors, per_day + 1) of day k (the last is the next day's first)."""
        block = self._days.get(k)
        if block is None:
            if len(self._days) > 8:
                self._days.clear()
            a = [np.random.default_rng([self.seed, j, k]).standard_normal(self._per_day)
                 for j in range(len(self.sensors))]
            b = [np.random.default_rng([self.seed, j, k + 1]).standard_normal(1) for j in range(len(self.sensors))]
            block = self._days[k] = np.hstack([np.array(a).reshape(len(a), -1), np.array(b).reshape(len(b), -1)])
        return block

    def at(self, t_d) -> np.ndarray:
        """Standard-normal noise (n_sensors,) at time(s) ``t_d`` [d]; zeros with the noise off.
        For an array of times, (n_sensors, len(t_d))."""
        t = np.atleast_1d(np.asarray(t_d, float))
        out = np.zeros((len(self.sensors), t.size))
        if self.on and self.sensors:
            pos = t * self._per_day
            i = np.floor(pos + 1e-9).astype(np.int64)  # sample index; times on the grid are exact
            frac = np.clip(pos - i, 0.0, 1.0)
            days, r = np.divmod(i, self._per_day)
            for day in np.unique(days):  # one block per day read, the times of that day at once
                sel = days == day
                block, rr = self._day(int(day)), r[sel]
                out[:, sel] = block[:, rr] + frac[sel] * (block[:, rr + 1] - block[:, rr])
        return out[:, 0] if np.ndim(t_d) == 0 else out

    def knots(self, t0_d: float, dt_d: float) -> np.ndarray:
        """Noise (n_sensors, NOISE_KNOTS + 1) at the knots of the step [t0, t0 + dt]."""
        return self.at(t0_d + dt_d * np.arange(NOISE_KNOTS + 1) / NOISE_KNOTS)


def read_noise_file(path) -> np.ndarray:
    """The official BSM1 noise table of the MAT-file ``path``: (20161, 26) doubles, column 1 the time
    [d] from 0 to 14 d in steps of 1 min, columns 2-26 finite standard-normal sequences. Anything else
    raises ValueError naming the file and what was expected."""
    from scipy.io import loadmat
    from scipy.io.matlab import MatReadError

    path = Path(path)
    expect = (f"a MAT-file with the variable {OFFICIAL_NOISE_VARIABLE!r}, {_noise_rows()} x {OFFICIAL_NOISE_COLUMNS} "
              f"doubles, column 1 the time 0..{OFFICIAL_NOISE_DAYS:g} d in steps of 1 min")
    if not path.is_file():
        raise ValueError(f"{path}: noise file not found; expected {expect}")
    from . import shipped
    shipped.check(path)  # the shipped official file, edited: warned, naming it
    try:
        mat = loadmat(path)
    except (MatReadError, ValueError, OSError, TypeError) as exc:
        raise ValueError(f"{path}: not a readable MAT-file ({type(exc).__name__}: {exc}); expected {expect}") from None
    if OFFICIAL_NOISE_VARIABLE not in mat:
        names = sorted(k for k in mat if not k.startswith("__"))
        raise ValueError(f"{path}: no variable {OFFICIAL_NOISE_VARIABLE!r} (found {names}); expected {expect}")
    table = np.asarray(mat[OFFICIAL_NOISE_VARIABLE])
    if table.shape != (_noise_rows(), OFFICIAL_NOISE_COLUMNS) or not np.issubdtype(table.dtype, np.number):
        raise ValueError(f"{path}: {OFFICIAL_NOISE_VARIABLE} is {' x '.join(map(str, table.shape))} "
                         f"{table.dtype}; expected {expect}")
    table = table.astype(float)
    grid = np.arange(_noise_rows()) * NOISE_SAMPLE_MIN / (24 * 60)
    off = ~(np.abs(table[:, 0] - grid) <= 1e-9)  # NaN is off the grid too
    if off.any():
        row = int(np.argmax(off))  # the first row off the grid
        raise ValueError(f"{path}: {OFFICIAL_NOISE_VARIABLE} row {row + 1} has time {float(table[row, 0]):.9g} d, "
                         f"expected {float(grid[row]):.9g} d (column 1 must be 0..{OFFICIAL_NOISE_DAYS:g} d in steps "
                         "of 1 min)")
    bad = ~np.isfinite(table[:, 1:])
    if bad.any():
        row, col = (int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"{path}: {OFFICIAL_NOISE_VARIABLE} row {row + 1}, column {col + 2} is "
                         f"{float(table[row, col + 1])}; expected finite noise values")
    return table


def _noise_rows() -> int:
    return int(round(OFFICIAL_NOISE_DAYS * 24 * 60 / NOISE_SAMPLE_MIN)) + 1


@functools.lru_cache(maxsize=4)
def official_noise_table(path=OFFICIAL_NOISE_FILE) -> np.ndarray:
    """``read_noise_file(path)``, read once per process (the array is read-only)."""
    table = read_noise_file(path)
    table.setflags(write=False)
    return table


class OfficialNoise:
    """The official BSM1 noise for each stateful sensor: the file's column of its class, read linearly
    between the 1-min samples from the run's start ``t0_d`` [d] (time t reads the file at t - t0).
    ``at`` and ``knots`` as for ``NoiseSequence``; a time outside [t0, t0 + 14 d] raises ValueError."""

    def __init__(self, instrumentation: Instrumentation, t0_d: float = 0.0, path=OFFICIAL_NOISE_FILE):
        self.sensors = instrumentation.stateful_sensors
        self.on = instrumentation.noise
        self.t0_d = float(t0_d)
        self.path = Path(path)
        self._cols = [OFFICIAL_NOISE_COLUMN[s.sensor_class] - 1 for s in self.sensors]
        self._per_day = int(round(24 * 60 / NOISE_SAMPLE_MIN))
        self._table = official_noise_table(self.path) if self.on and self.sensors else None

    def at(self, t_d) -> np.ndarray:
        """Standard-normal noise (n_sensors,) at time(s) ``t_d`` [d]; zeros with the noise off.
        For an array of times, (n_sensors, len(t_d))."""
        t = np.atleast_1d(np.asarray(t_d, float))
        out = np.zeros((len(self.sensors), t.size))
        if self._table is not None:
            pos = (t - self.t0_d) * self._per_day
            last = self._table.shape[0] - 1
            slack = 1e-6 * self._per_day  # 1e-6 d: a file's rounded time step, summed over a run
            if pos.min() < -slack or pos.max() > last + slack:
                raise ValueError(f"the official BSM1 noise file {self.path} covers {OFFICIAL_NOISE_DAYS:g} d from the "
                                 f"run's start t0 = {self.t0_d:g} d; asked for t = {t.min():g}..{t.max():g} d")
            pos = np.clip(pos, 0.0, last)
            i = np.minimum(np.floor(pos + 1e-9).astype(np.int64), last - 1)  # times on the grid are exact
            frac = np.clip(pos - i, 0.0, 1.0)
            cols = self._table[:, self._cols]
            out[:] = (cols[i] + frac[:, None] * (cols[i + 1] - cols[i])).T
        return out[:, 0] if np.ndim(t_d) == 0 else out

    def knots(self, t0_d: float, dt_d: float) -> np.ndarray:
        """Noise (n_sensors, NOISE_KNOTS + 1) at the knots of the step [t0, t0 + dt]."""
        return self.at(t0_d + dt_d * np.arange(NOISE_KNOTS + 1) / NOISE_KNOTS)


def noise_for_run(instrumentation: Instrumentation, seed: int, t0_d: float, n_steps: int, dt_d: float):
    """The noise of one run of ``n_steps`` steps of ``dt_d`` [d] from ``t0_d`` [d]: a ``NoiseSequence``
    of ``seed`` or, with ``noise_source="official"`` and the noise on, the ``OfficialNoise`` read from t0.
    An official-noise run longer than the file is refused before any step."""
    if instrumentation.noise_source == "official" and instrumentation.noisy:
        if n_steps * dt_d > OFFICIAL_NOISE_DAYS + 1e-6:  # 1e-6 d: the rounding of a file's time step
            raise ValueError(f"simulate: the run lasts {n_steps * dt_d:g} d but the official BSM1 noise file covers "
                             f"{OFFICIAL_NOISE_DAYS:g} d from each run's start; use noise_source='seeded' for longer "
                             "runs")
        return OfficialNoise(instrumentation, t0_d)
    return NoiseSequence(instrumentation, seed)


__all__ = ["SensorClass", "SENSOR_CLASSES", "KLA_ACTUATOR", "Sensor", "Instrumentation", "IDEAL", "BSM1",
           "BSM1_NOISE_FREE", "BSM1_OFFICIAL_NOISE", "NoiseSequence", "OfficialNoise", "NOISE_KNOTS",
           "NOISE_SAMPLE_MIN", "NOISE_SOURCES", "OFFICIAL_NOISE_FILE", "OFFICIAL_NOISE_COLUMN", "OFFICIAL_NOISE_DAYS",
           "read_noise_file", "official_noise_table", "noise_for_run", "measurable_signals"]
