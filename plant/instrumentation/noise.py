"""The measurement noise of the BSM1 sensors: a seeded standard-normal sequence per sensor, or the
official BSM1 noise file (``plant.instrumentation.sensors`` describes both and the choices made)."""
from __future__ import annotations

import functools
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from plant.infrastructure import shipped

if TYPE_CHECKING:
    from plant.instrumentation.sensors import Instrumentation

NOISE_SAMPLE_MIN = 1.0
"""The noise is sampled once a minute [min] (BSM1 description)."""


NOISE_SOURCES = ("seeded", "official")
"""Where the standard-normal noise sequence comes from (``Instrumentation.noise_source``)."""


OFFICIAL_NOISE_FILE = shipped.DATA_DIR / "bsm1" / "sensornoise_bsm1.mat"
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


__all__ = ["NOISE_SAMPLE_MIN", "NOISE_SOURCES", "OFFICIAL_NOISE_FILE", "OFFICIAL_NOISE_DAYS",
           "OFFICIAL_NOISE_COLUMN", "NOISE_KNOTS", "NoiseSequence", "read_noise_file", "official_noise_table",
           "OfficialNoise", "noise_for_run"]
