"""Influent time series: the reader for the BSM1 ascii format and the ``Influent`` container.

Two file layouts are read (whitespace separated, no header):
- 10 columns: t [d], S_S, X_BH, X_S, X_I, S_NH, S_I, S_ND, X_ND [g/m3], Q [m3/d] (the BSM1
  dry/rain/storm files); X_BA = X_P = S_O = S_NO = 0 and S_ALK = 7 mol/m3;
- 16 columns: t, S_I, S_S, X_I, X_S, X_BH, X_BA, X_P, S_O, S_NO, S_NH, S_ND, X_ND, S_ALK, TSS, Q
  (the full Matlab order, e.g. constinfluent.ascii; the TSS column is not used).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from plant.infrastructure import shipped
from plant.units.components import COMPONENTS, IDX, INFLUENT_FIELDS, N_COMP, N_INFLUENT, TSS_COMPONENTS, X_TO_TSS

STEPS_PER_DAY = 96
"""Samples (simulation steps) per day of the BSM1 influent files and the built-in influent."""
SAMPLE_INTERVAL_D = 1.0 / STEPS_PER_DAY  # 15 min
_TEN_COLUMN_ORDER = ("S_S", "X_BH", "X_S", "X_I", "S_NH", "S_I", "S_ND", "X_ND")
S_ALK_DEFAULT = 7.0  # mol HCO3-/m3
OFFICIAL_DATA_DIR = shipped.DATA_DIR / "bsm1"
WEATHERS = ("dry", "rain", "storm")
"""The BSM1 weathers: the names of its official 14-day influent files (``<weather>influent.ascii``) and the
weather labels of an influent."""
"""The official BSM1 influent files (dry, rain, storm, constant) shipped with the package; provenance
and hashes in its README.md."""


class InfluentFileError(ValueError):
    """A malformed influent file; the message names the file, the line and what was expected."""


@dataclass(frozen=True)
class Influent:
    """An influent time series sampled on a uniform grid.

    t_d: sample times [d], shape (n,); data: shape (n, 14), the 13 ASM1 concentrations
    (g/m3; S_ALK mol/m3) and Q [m3/d] in ``INFLUENT_FIELDS`` order; weather: optional label per
    sample ('dry', 'rain', 'storm'); source: where it came from.
    """

    t_d: np.ndarray
    data: np.ndarray
    weather: tuple | None = None
    source: str = "unnamed"
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        t, data = np.asarray(self.t_d, float), np.asarray(self.data, float)
        if t.ndim != 1 or data.shape != (t.size, N_INFLUENT):
            raise ValueError(f"Influent {self.source}: data must have shape (n, {N_INFLUENT}) "
                             f"matching t_d (n={t.size}), got {data.shape}")
        if t.size < 1:
            raise ValueError(f"Influent {self.source}: no samples")
        if self.weather is not None and len(self.weather) != t.size:
            raise ValueError(f"Influent {self.source}: weather has {len(self.weather)} labels "
                             f"for {t.size} samples")
        bad = ~np.isfinite(data) | (data < 0)
        if bad.any() or not np.isfinite(t).all():
            if not np.isfinite(t).all():
                i = int(np.flatnonzero(~np.isfinite(t))[0])
                raise ValueError(f"Influent {self.source}: time t_d[{i}] = {t[i]!r} is not a finite number of days")
            i, j = (int(v) for v in np.argwhere(bad)[0])
            raise ValueError(f"Influent {self.source}: {INFLUENT_FIELDS[j]} = {float(data[i, j])!r} at "
                             f"t = {t[i]:.4f} d (sample {i}); influent values must be finite and >= 0 "
                             "(g/m3; S_ALK mol/m3; Q m3/d)")
        if t is self.t_d or data is self.data:  # the caller's arrays: copied, so that they stay the caller's
            t, data = t.copy(), data.copy()
        t.flags.writeable = data.flags.writeable = False  # checked once, then read-only
        object.__setattr__(self, "t_d", t)
        object.__setattr__(self, "data", data)

    def __len__(self) -> int:
        return self.t_d.size

    @property
    def Q(self) -> np.ndarray:
        """Influent flow [m3/d]."""
        return self.data[:, N_COMP]

    def column(self, name: str) -> np.ndarray:
        """One column by name (a component, 'Q', or 'TSS' [g SS/m3])."""
        if name == "TSS":
            return X_TO_TSS * sum(self.data[:, IDX[c]] for c in TSS_COMPONENTS)
        return self.data[:, INFLUENT_FIELDS.index(name)]

    @property
    def dt_d(self) -> float:
        """Sample interval [d]; raises if the grid is not uniform (to 1e-6 d)."""
        if self.t_d.size < 2:
            return SAMPLE_INTERVAL_D
        steps = np.diff(self.t_d)
        dt = float(np.median(steps))
        bad = np.flatnonzero(np.abs(steps - dt) > 1e-6)
        if bad.size:
            raise ValueError(f"Influent {self.source}: samples not uniformly spaced: step "
                             f"{steps[bad[0]]:.9g} d after t = {self.t_d[bad[0]]:.9g} d, "
                             f"expected {dt:.9g} d")
        return dt

    def slice(self, start: int, stop: int) -> Influent:
        w = None if self.weather is None else self.weather[start:stop]
        return Influent(self.t_d[start:stop], self.data[start:stop], w, self.source, self.meta)

    @staticmethod
    def concatenate(parts: list[Influent], source: str | None = None) -> Influent:
        """Join series end to end on one uniform time axis starting at the first part's t0."""
        if not parts:
            raise ValueError("Influent.concatenate: no parts")
        dt = parts[0].dt_d
        data = np.vstack([p.data for p in parts])
        t = parts[0].t_d[0] + dt * np.arange(data.shape[0])
        weather = None
        if all(p.weather is not None for p in parts):
            weather = tuple(w for p in parts for w in p.weather)
        return Influent(t, data, weather, source or "+".join(p.source for p in parts))

    @staticmethod
    def constant(values: dict, t_end_d: float = 1.0, dt_d: float = SAMPLE_INTERVAL_D,
                 source: str = "constant") -> Influent:
        """A constant influent from a dict of the 13 components and Q."""
        missing = [f for f in INFLUENT_FIELDS if f not in values]
        if missing:
            raise ValueError(f"Influent.constant: missing fields {missing}")
        n = int(round(t_end_d / dt_d)) + 1
        row = np.array([float(values[f]) for f in INFLUENT_FIELDS])
        return Influent(dt_d * np.arange(n), np.tile(row, (n, 1)), source=source)


def _parse_line(path: Path, lineno: int, line: str, ncols_expected):
    fields = line.split()
    if ncols_expected is not None and len(fields) != ncols_expected:
        raise InfluentFileError(f"{path}:{lineno}: expected {ncols_expected} columns like the "
                                f"lines before, got {len(fields)}")
    if len(fields) not in (10, 16):
        raise InfluentFileError(f"{path}:{lineno}: expected 10 columns (t, S_S, X_BH, X_S, X_I, "
                                f"S_NH, S_I, S_ND, X_ND, Q) or 16 columns (full Matlab order), "
                                f"got {len(fields)}")
    values = []
    for col, text in enumerate(fields, start=1):
        try:
            v = float(text)
        except ValueError:
            raise InfluentFileError(f"{path}:{lineno}: column {col} is not a number: {text!r}") from None
        if not np.isfinite(v):
            raise InfluentFileError(f"{path}:{lineno}: column {col} is not finite: {text!r}")
        values.append(v)
    return values


MAX_LINE_CHARS = 1000
"""Longest line the reader takes (a BSM1 line has about 100 characters): a longer one is not an
influent file, and reading it whole could take any amount of memory."""
BSM1_WASTE_FLOW_M3_D = 385.0
"""The BSM1 waste-sludge flow [m3/d]: an influent below it would give a negative effluent flow."""
MAX_FLOW_M3_D = 1.0e7
"""The largest influent flow [m3/d] the reader takes: 500 times the BSM1's mean dry flow (18446 m3/d), a
plant for a city of tens of millions; a larger one is a unit error (m3/s read as m3/d: x 86400 is
about 1.6e9 for BSM1) and would leave the plant nothing a steady state could settle on."""
MAX_CONCENTRATION_G_M3 = 1.0e6
"""The largest concentration [g/m3] the reader takes (1000 kg/m3: denser than water)."""
GRID_TOLERANCE_D = 1e-6
"""How far a time step may differ from the file's step [d] (the official files round their times)."""


def _lines(path: Path):
    """(line number, text) of a text file, each line read with a bounded length; binary content and
    over-long lines raise InfluentFileError naming the file and the line."""
    try:
        f = path.open("rb")
    except OSError as exc:
        raise InfluentFileError(f"{path}: cannot read influent file: {exc.strerror}") from None
    with f:
        lineno = 0
        while True:
            raw = f.readline(MAX_LINE_CHARS + 2)
            if not raw:
                return
            lineno += 1
            if len(raw.rstrip(b"\r\n")) > MAX_LINE_CHARS:
                raise InfluentFileError(f"{path}:{lineno}: line longer than {MAX_LINE_CHARS} characters; expected "
                                        "rows of 10 or 16 numbers (is this an influent file?)")
            if b"\x00" in raw:
                raise InfluentFileError(f"{path}:{lineno}: binary content (a NUL byte); expected a text file of "
                                        "rows of 10 or 16 numbers")
            try:
                yield lineno, raw.decode("ascii")
            except UnicodeDecodeError as exc:
                raise InfluentFileError(f"{path}:{lineno}: byte {exc.object[exc.start]:#04x} at column {exc.start + 1} "
                                        "is not plain text; expected rows of 10 or 16 numbers") from None


def read_influent(path, weather: str | None = None) -> Influent:
    """Read a BSM1 influent file (10- or 16-column layout, see the module docstring).

    Raises InfluentFileError naming the file and line for: binary content, an over-long line, an
    empty file, a wrong or changing column count, a non-numeric field, a negative concentration or
    flow, a flow above ``MAX_FLOW_M3_D`` or a concentration above ``MAX_CONCENTRATION_G_M3``,
    non-increasing time, a time grid that is not uniform. Warns (file and line) where the flow
    drops below the BSM1 waste flow, and (``plant.infrastructure.shipped``) where a shipped official file is not the
    one its provenance records.
    """
    path = Path(path)
    shipped.check(path)  # a shipped official file that was edited: warned, naming it
    rows, linenos, ncols, prev_t = [], [], None, None
    for lineno, line in _lines(path):
        if not line.strip() or line.lstrip().startswith(("#", "%")):
            continue
        values = _parse_line(path, lineno, line, ncols)
        ncols = len(values)
        t = values[0]
        if prev_t is not None and not t > prev_t:
            raise InfluentFileError(f"{path}:{lineno}: time {t!r} d does not increase "
                                    f"(previous line has t = {prev_t!r} d)")
        names = ("t",) + (_TEN_COLUMN_ORDER + ("Q",) if ncols == 10 else
                          COMPONENTS + ("TSS", "Q"))
        for name, v in zip(names[1:], values[1:], strict=True):
            what = "flow Q [m3/d]" if name == "Q" else f"concentration {name} [g/m3]"
            if v < 0:
                raise InfluentFileError(f"{path}:{lineno}: negative {what}: {v!r}; expected >= 0")
            top = MAX_FLOW_M3_D if name == "Q" else MAX_CONCENTRATION_G_M3
            if v > top:
                raise InfluentFileError(f"{path}:{lineno}: {what} = {v:g} is above {top:g}, not a plausible influent "
                                        "(a unit error? flows in m3/d, concentrations in g/m3)")
        prev_t = t
        rows.append((names, values))
        linenos.append(lineno)
    if not rows:
        raise InfluentFileError(f"{path}: empty influent file; expected rows of 10 or 16 columns")
    n = len(rows)
    t = np.empty(n)
    data = np.zeros((n, N_INFLUENT))
    for i, (names, values) in enumerate(rows):
        t[i] = values[0]
        rec = dict(zip(names, values, strict=True))
        for k, c in enumerate(COMPONENTS):
            data[i, k] = rec.get(c, S_ALK_DEFAULT if c == "S_ALK" else 0.0)
        data[i, N_COMP] = rec["Q"]
    if n > 2:
        steps = np.diff(t)
        dt = float(np.median(steps))
        bad = np.flatnonzero(np.abs(steps - dt) > GRID_TOLERANCE_D)
        if bad.size:
            k = int(bad[0]) + 1
            raise InfluentFileError(
                f"{path}:{linenos[k]}: time step {steps[k - 1]:.9g} d from the previous row (t = {t[k - 1]:.9g} d) "
                f"differs from the file's step {dt:.9g} d; expected a uniform time grid ({bad.size} such rows)")
    low = np.flatnonzero(data[:, N_COMP] < BSM1_WASTE_FLOW_M3_D)
    if low.size:
        k = int(low[0])
        warnings.warn(f"{path}:{linenos[k]}: influent flow Q = {data[k, N_COMP]:g} m3/d is below the BSM1 waste "
                      f"flow {BSM1_WASTE_FLOW_M3_D:g} m3/d ({low.size} rows): the plant will refuse to run there, "
                      "since the effluent flow Q - Q_w would be negative", RuntimeWarning, stacklevel=2)
    labels = None if weather is None else (weather,) * n
    return Influent(t, data, labels, source=path.name)


__all__ = ["Influent", "InfluentFileError", "read_influent", "SAMPLE_INTERVAL_D"]
