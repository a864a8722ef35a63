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
instrumentation (``IDEAL``) is the plain BSM1 system, its state and numbers to the last bit.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from plant.bsm1.layout import N_TANKS, state_names
from plant.instrumentation.noise import NOISE_SOURCES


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


__all__ = ["SensorClass", "SENSOR_CLASSES", "KLA_ACTUATOR", "Sensor", "Instrumentation", "IDEAL", "BSM1",
           "BSM1_NOISE_FREE", "BSM1_OFFICIAL_NOISE", "measurable_signals"]
