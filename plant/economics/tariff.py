"""Electricity tariffs: the energy price [EUR/kWh] at each instant, as frozen settings.

- ``Flat(price_EUR_kWh)``: one price at all times (what ``CostParameters.price_energy_EUR_kWh`` alone gives);
- ``TimeOfUse(bands)``: named ``Band``s of hours of the day, each with its price, repeated every day;
- ``PriceSeries(path)``: a price series read from a file (``read_prices``), e.g. the 2023 day-ahead
  series shipped in ``plant/data/prices/`` (``day_ahead_2023()``).

Every tariff answers ``price_at(t_d)`` [EUR/kWh] and ``pieces(t0_d, t1_d)``: the interval cut where the
price changes, with the (constant) price of each piece. ``step_weights`` turns the pieces of one step
into the two weights with which the step cost charges the energy rates at the step's start and end.

Choices made here:
- the time axis is the run's own time t [d]; t = 0 d is midnight (of 1 January for the 2023 series), so
  the hour of the day is 24 (t mod 1). A time-of-use tariff has no weekdays or seasons;
- a price is piecewise constant in time; it holds from a change time up to the next one (a file row's
  price from its time until the next row's);
- the energy cost of one step [t0, t0 + dt] is the exact integral of the piecewise-constant price times
  the power of the trapezoid rule, linear in time from its value at the start, E0, to its value at the
  end, E1 [kWh/d]. With s = (t - t0)/dt and a piece [s_a, s_b] at price p, the piece contributes
  p dt (E0 ((s_b - s_a) - (s_b^2 - s_a^2)/2) + E1 (s_b^2 - s_a^2)/2): ``step_weights`` sums these
  to w0, w1 [EUR/kWh], and the step's energy cost is (w0 E0 + w1 E1) dt. Under one price p over the whole
  step w0 = w1 = p/2: the trapezoid. A change time closer than ``SNAP_D`` to a step's end counts as at
  that end (the 2023 file writes its times to 1e-7 d);
- a price file is a uniform time grid whose step divides a day; a row missing from the grid (a gap),
  a time that does not increase, a non-numeric or non-finite field, a wrong number of fields are
  errors naming the file and line (``PriceFileError``). Negative prices are valid (wholesale markets
  have them);
- a run beyond the end of a price series is refused by default (``beyond_end="refuse"``); with
  ``beyond_end="wrap"`` the series repeats with a period of the D whole days it covers, its own
  prices used wherever it has them: a time t past the end takes the price of t - m D for the smallest
  m that lands inside the series (for the 2023 series D = 364 d, 52 weeks, so weekdays stay aligned),
  and ``check_span`` says so in one warning line;
- a ``PriceSeries`` enters a store key by the SHA-256 of its file's contents (``data_hash``), not by its
  location; the file is read and checked when the settings are made, before any run starts. The shipped
  file's SHA-256 is recorded (``SHIPPED_PRICE_FILES``); reading it with another content warns naming it.
"""
from __future__ import annotations

import bisect
import hashlib
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from plant.infrastructure import shipped as shipped_data

PRICES_DIR = shipped_data.DATA_DIR / "prices"
"""The price series shipped with the package; provenance in its README.md."""
SHIPPED_PRICE_FILES = {Path(name).name: digest for name, digest in shipped_data.recorded().items()
                       if name.startswith("prices/")}
"""SHA-256 of each shipped price file as shipped (``plant/data/SHA256SUMS``; provenance in
``plant/data/prices/README.md``)."""
PRICE_UNITS = {"EUR/MWh": 1000.0, "EUR/kWh": 1.0}
"""The units a price file may be in, with what divides its prices to give EUR/kWh."""
PLAUSIBLE_PRICE_EUR_KWH = (0.005, 2.0)
"""The mean electricity price a series or a flat price may have [EUR/kWh] unless its plausibility check is
switched off: a file in EUR/kWh read as EUR/MWh gives a thousandth of this (0.0001), one in EUR/MWh read
as EUR/kWh a thousand times (95)."""


def implausible_price(mean_EUR_kWh: float, what: str) -> str | None:
    """Why ``mean_EUR_kWh`` is no plausible electricity price (``PLAUSIBLE_PRICE_EUR_KWH``), naming the likely
    unit error, or None where it is plausible."""
    lo, hi = PLAUSIBLE_PRICE_EUR_KWH
    if lo <= mean_EUR_kWh <= hi:
        return None
    if mean_EUR_kWh > hi:
        guess = f"did you mean {mean_EUR_kWh / 1000:.4g} EUR/kWh, i.e. {mean_EUR_kWh:.4g} EUR/MWh?"
    else:
        guess = f"is it in EUR/kWh, read as EUR/MWh ({mean_EUR_kWh * 1000:.4g} EUR/kWh)?"
    return (f"{what} averages {mean_EUR_kWh:.4g} EUR/kWh, not a plausible electricity price ({lo:g}-{hi:g} "
            f"EUR/kWh); {guess}")
SNAP_D = 1e-6
"""A price change closer than this to a step's start or end [d] (0.09 s) counts as at that end."""
GRID_TOLERANCE_D = 1e-6
"""How far a price file's time may be off its uniform grid [d]."""
BEYOND_END = ("refuse", "wrap")
HOURS_PER_DAY = 24.0


class PriceFileError(ValueError):
    """A malformed price file; the message names the file, the line and what was expected."""


def _finite(obj, name: str) -> float:
    v = getattr(obj, name)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"{type(obj).__name__}.{name} must be a finite number, got {v!r}")
    return float(v)


@dataclass(frozen=True)
class Flat:
    """One energy price at all times.

    Attributes:
        price_EUR_kWh: The price [EUR/kWh].
    """

    price_EUR_kWh: float = 0.1

    def __post_init__(self):
        _finite(self, "price_EUR_kWh")

    def price_at(self, t_d):
        """The price [EUR/kWh] at time(s) t_d [d]."""
        return np.full(np.shape(t_d), float(self.price_EUR_kWh)) if np.ndim(t_d) else float(self.price_EUR_kWh)

    def pieces(self, t0_d: float, t1_d: float):
        """Edges [d] of [t0_d, t1_d] cut where the price changes, and the price [EUR/kWh] of each piece."""
        return [t0_d, t1_d], [float(self.price_EUR_kWh)]

    def check_span(self, t0_d: float, t1_d: float) -> None:
        pass

    def describe(self) -> str:
        return f"flat tariff {self.price_EUR_kWh:g} EUR/kWh"


@dataclass(frozen=True)
class Band:
    """A named band of a time-of-use tariff; a band with start_h > end_h runs over midnight (e.g. 22 to 6).

    Attributes:
        name: Its name (off-peak, ...).
        start_h: Where it starts [h of the day, 0-24].
        end_h: Where it ends [h of the day, 0-24].
        price_EUR_kWh: Its price [EUR/kWh].
    """

    name: str
    start_h: float
    end_h: float
    price_EUR_kWh: float

    def __post_init__(self):
        if not (isinstance(self.name, str) and self.name):
            raise ValueError(f"Band.name must be a non-empty string, got {self.name!r}")
        for f in ("start_h", "end_h"):
            v = _finite(self, f)
            if not 0 <= v <= HOURS_PER_DAY:
                raise ValueError(f"Band {self.name!r}: {f} must be an hour of the day in [0, 24], got {v!r}")
        _finite(self, "price_EUR_kWh")
        if self.start_h == self.end_h:
            raise ValueError(f"Band {self.name!r}: start_h and end_h are both {self.start_h:g} h; a band must "
                             "cover some hours (a band of the whole day: start_h=0, end_h=24)")

    def spans(self) -> list:
        """The band's hours as one or two intervals [a, b) within [0, 24] h."""
        if self.start_h < self.end_h:
            return [(float(self.start_h), float(self.end_h))]
        return [(float(self.start_h), HOURS_PER_DAY), (0.0, float(self.end_h))]


@dataclass(frozen=True)
class TimeOfUse:
    """A time-of-use tariff; bands that overlap or leave hours uncovered are refused naming the band.

    Attributes:
        bands: The ``Band`` s, which cover the 24 hours of every day once, without overlap.
    """

    bands: tuple

    def __post_init__(self):
        object.__setattr__(self, "bands", tuple(self.bands))
        if not self.bands or not all(isinstance(b, Band) for b in self.bands):
            raise ValueError(f"TimeOfUse.bands must be one or more Band, got {self.bands!r}")
        names = [b.name for b in self.bands]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"TimeOfUse: band name(s) {dup} given more than once")
        spans = sorted(((a, b, band) for band in self.bands for a, b in band.spans() if b > a),
                       key=lambda span: (span[0], span[1]))
        at, last = 0.0, None
        for a, b, band in spans:
            if a < at:
                raise ValueError(f"TimeOfUse: band {band.name!r} ({band.start_h:g}-{band.end_h:g} h) overlaps band "
                                 f"{last.name!r} ({last.start_h:g}-{last.end_h:g} h)")
            if a > at:
                after = f"after band {last.name!r}" if last is not None else "from midnight"
                raise ValueError(f"TimeOfUse: no band covers the hours {at:g}-{a:g} h ({after}, before band "
                                 f"{band.name!r}); the bands must cover the 24 hours of the day")
            at, last = b, band
        if at < HOURS_PER_DAY:
            raise ValueError(f"TimeOfUse: no band covers the hours {at:g}-24 h (after band {last.name!r}); the "
                             "bands must cover the 24 hours of the day")
        edges = [a for a, _, _ in spans] + [HOURS_PER_DAY]
        object.__setattr__(self, "_edges_h", np.array(edges))
        object.__setattr__(self, "_span_bands", tuple(band for _, _, band in spans))
        object.__setattr__(self, "_prices", np.array([band.price_EUR_kWh for band in self._span_bands], float))
        object.__setattr__(self, "_edges_list", [float(e) for e in edges])
        object.__setattr__(self, "_prices_list", self._prices.tolist())

    def band_at(self, t_d: float) -> Band:
        """The band in effect at time t_d [d]."""
        h = (float(t_d) % 1.0) * HOURS_PER_DAY
        i = int(np.searchsorted(self._edges_h, h, side="right")) - 1
        return self._span_bands[min(i, len(self._span_bands) - 1)]

    def price_at(self, t_d):
        """The price [EUR/kWh] at time(s) t_d [d]."""
        h = (np.asarray(t_d, float) % 1.0) * HOURS_PER_DAY
        i = np.minimum(np.searchsorted(self._edges_h, h, side="right") - 1, self._prices.size - 1)
        p = self._prices[i]
        return float(p) if np.ndim(t_d) == 0 else p

    def _price1(self, t_d: float) -> float:
        h = (t_d % 1.0) * HOURS_PER_DAY
        return self._prices_list[min(bisect.bisect_right(self._edges_list, h) - 1, len(self._prices_list) - 1)]

    def pieces(self, t0_d: float, t1_d: float):
        """Edges [d] of [t0_d, t1_d] cut where the price changes, and the price [EUR/kWh] of each piece."""
        day0, day1 = math.floor(t0_d), math.floor(t1_d)
        changes = [d + h / HOURS_PER_DAY for d in range(day0, day1 + 2) for h in self._edges_list[:-1]]
        return _cut(t0_d, t1_d, changes, self._price1)

    def check_span(self, t0_d: float, t1_d: float) -> None:
        pass

    def describe(self) -> str:
        parts = ", ".join(f"{b.name} {b.start_h:g}-{b.end_h:g} h {b.price_EUR_kWh:g}" for b in self.bands)
        return f"time-of-use tariff ({parts} EUR/kWh)"


def _cut(t0_d: float, t1_d: float, changes, price1):
    """Edges of [t0_d, t1_d] cut at the change times inside it (ends snapped, ``SNAP_D``) and the price
    of each piece (``price1`` at its middle), as lists."""
    edges = [t0_d, *sorted(c for c in changes if t0_d + SNAP_D < c < t1_d - SNAP_D), t1_d]
    return edges, [price1(0.5 * (a + b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]


@dataclass(frozen=True)
class PriceTable:
    """A price series as read (``read_prices``): t0_d, the first row's time [d]; dt_d, the grid step [d];
    prices_EUR_kWh (n,); source: the file's name."""

    t0_d: float
    dt_d: float
    prices_EUR_kWh: np.ndarray
    source: str

    def __post_init__(self):
        object.__setattr__(self, "prices_list", self.prices_EUR_kWh.tolist())  # for scalar look-ups

    @property
    def n_rows(self) -> int:
        return len(self.prices_list)

    @property
    def end_d(self) -> float:
        """Where the series ends [d]: the last row's price holds for one step."""
        return self.t0_d + self.dt_d * self.prices_EUR_kWh.size

    @property
    def whole_days(self) -> int:
        return int(math.floor((self.end_d - self.t0_d) + SNAP_D))


def read_prices(path, unit: str = "EUR/MWh", sha256: str | None = None) -> PriceTable:
    """Read a price file: comma-separated rows 'time [d], price [unit]', no header (a UTF-8 byte-order
    mark and CRLF line ends are accepted; blank lines and lines starting with '#' are skipped).

    Raises PriceFileError naming the file and line for: a line without two fields, a non-numeric or
    non-finite field, a time that does not increase, a row off the file's uniform grid (a gap or a
    misplaced time), a grid step that does not divide a day or is a day or longer (a tariff's prices
    change within a day; a time column in hours reads as a step of 1 d), fewer than two rows. The prices are
    returned in EUR/kWh (``PRICE_UNITS``). ``sha256``: the first 16 hex digits of the SHA-256 the file must
    have (its bytes are hashed as they are read: a file edited since is a PriceFileError, in any process).
    """
    path = Path(path)
    if unit not in PRICE_UNITS:
        raise ValueError(f"read_prices: unknown unit {unit!r}; expected one of {list(PRICE_UNITS)}")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise PriceFileError(f"{path}: cannot read price file: {exc.strerror or exc}") from None
    digest = hashlib.sha256(raw).hexdigest()[:16]
    if sha256 is not None and digest != sha256:
        raise PriceFileError(f"{path}: the file's content (SHA-256 {digest}...) is not the one these settings were "
                             f"made with ({sha256}...): it changed since; make the settings again from the file as it "
                             "is now")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise PriceFileError(f"{path}: byte {exc.object[exc.start]:#04x} at offset {exc.start} is not text; "
                             "expected rows 'time [d], price'") from None
    times, prices, linenos = [], [], []
    for lineno, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        fields = [f.strip() for f in s.split(",")]
        if len(fields) != 2:
            raise PriceFileError(f"{path}:{lineno}: expected 2 comma-separated fields (time [d], price [{unit}]), "
                                 f"got {len(fields)}")
        values = []
        for col, (what, f) in enumerate(zip(("time", "price"), fields, strict=True), start=1):
            try:
                v = float(f)
            except ValueError:
                raise PriceFileError(f"{path}:{lineno}: field {col} ({what}) is not a number: {f!r}") from None
            if not math.isfinite(v):
                raise PriceFileError(f"{path}:{lineno}: field {col} ({what}) is not finite: {f!r}")
            values.append(v)
        if times and not values[0] > times[-1]:
            raise PriceFileError(f"{path}:{lineno}: time {values[0]!r} d does not increase (previous row has "
                                 f"t = {times[-1]!r} d)")
        times.append(values[0])
        prices.append(values[1])
        linenos.append(lineno)
    if len(times) < 2:
        raise PriceFileError(f"{path}: {len(times)} price row(s); expected at least two rows 'time [d], price'")
    t = np.array(times)
    steps = np.diff(t)
    k_min = int(np.argmin(steps))  # the grid's step: a gap only makes a step longer
    step = float(steps[k_min])
    per_day = round(1.0 / step)
    if per_day < 1 or abs(1.0 / step - per_day) > 1e-4 * per_day:
        raise PriceFileError(f"{path}:{linenos[k_min + 1]}: time step {step:.9g} d does not divide a day; expected "
                             "a uniform grid of e.g. 1/96 d (15 min) or 1/24 d (1 h)")
    if per_day <= 1:
        raise PriceFileError(f"{path}:{linenos[k_min + 1]}: time step {step:.9g} d: the prices must change within a "
                             f"day (a grid of e.g. 1/24 d); times spanning {t[-1] - t[0]:.9g} d at a step of 1 look "
                             "like hours: give the time column in days (hours / 24)")
    dt = 1.0 / per_day
    grid = t[0] + dt * np.arange(t.size)
    off = np.flatnonzero(np.abs(t - grid) > GRID_TOLERANCE_D)
    if off.size:
        k = int(off[0])
        gap = t[k] - t[k - 1]
        what = (f"a gap: {gap:.9g} d after the previous row (t = {t[k - 1]:.9g} d), {round(gap / dt) - 1} row(s) "
                "missing" if gap > dt + GRID_TOLERANCE_D else f"off the grid t0 + k {dt:.9g} d (expected "
                f"{grid[k]:.9g} d)")
        raise PriceFileError(f"{path}:{linenos[k]}: time {t[k]:.9g} d is {what}; expected a uniform grid of step "
                             f"{dt:.9g} d")
    return PriceTable(float(t[0]), dt, np.array(prices) / PRICE_UNITS[unit], path.name)


_TABLES: dict = {}


def _sha256(path: Path) -> str:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as exc:
        raise PriceFileError(f"{path}: cannot read price file: {exc.strerror or exc}") from None


@dataclass(frozen=True)
class PriceSeries:
    """Prices from a file (``read_prices``).

    Attributes:
        path: The file (its location is not part of a store key; its content is, as ``data_hash``).
        unit: The unit of its prices, 'EUR/MWh' or 'EUR/kWh'.
        beyond_end: What a run past the series' end does: 'refuse', or 'wrap' (the series repeats by the
            whole days it covers).
        data_hash: The SHA-256 of the file, set when made; wherever the file is read (another process, a
            Dask worker), its bytes are hashed again and must match.
        check_unit: Refuse prices whose mean is no plausible electricity price in ``unit``
            (``PLAUSIBLE_PRICE_EUR_KWH``: a file in the other unit); False uses them as they are (not part of
            the store key: it changes no number).
    """

    path: str = field(metadata={"store_key": False})
    unit: str = "EUR/MWh"
    beyond_end: str = "refuse"
    data_hash: str = ""
    check_unit: bool = field(default=True, metadata={"store_key": False})

    def __post_init__(self):
        object.__setattr__(self, "path", str(self.path))
        if self.unit not in PRICE_UNITS:
            raise ValueError(f"PriceSeries.unit: unknown unit {self.unit!r}; expected one of {list(PRICE_UNITS)}")
        if self.beyond_end not in BEYOND_END:
            raise ValueError(f"PriceSeries.beyond_end must be one of {list(BEYOND_END)}, got {self.beyond_end!r}")
        path = Path(self.path)
        digest = _sha256(path)
        shipped = SHIPPED_PRICE_FILES.get(path.name)
        if shipped is not None and path.resolve().parent == PRICES_DIR and digest != shipped:
            warnings.warn(f"price file {path} differs from the file shipped (SHA-256 {digest}, recorded "
                          f"{shipped} in plant/data/prices/README.md)", RuntimeWarning, stacklevel=3)
        if self.data_hash and self.data_hash != digest[:16]:
            raise PriceFileError(f"{path}: the file's content (SHA-256 {digest[:16]}...) is not the one these "
                                 f"settings were made with ({self.data_hash}...)")
        object.__setattr__(self, "data_hash", digest[:16])
        tab = self.table()  # read and check the file now, before any run
        why = implausible_price(float(np.mean(tab.prices_EUR_kWh)), f"{path} (read in {self.unit})")
        if why is not None and self.check_unit:
            other = next(u for u in PRICE_UNITS if u != self.unit)
            raise PriceFileError(f"{why} Give unit='{other}' if the file is in {other}, or check_unit=False to use "
                                 "the prices as they are")
        if self.beyond_end == "wrap" and tab.whole_days < 1:
            raise ValueError(f"PriceSeries: {path} covers {tab.end_d - tab.t0_d:g} d, less than the whole day that "
                             "beyond_end='wrap' repeats")

    def table(self) -> PriceTable:
        key = (self.path, self.unit, self.data_hash)
        if key not in _TABLES:
            _TABLES[key] = read_prices(self.path, self.unit, sha256=self.data_hash or None)
        return _TABLES[key]

    def _index(self, t_d):
        tab = self.table()
        t = np.asarray(t_d, float) - tab.t0_d
        if self.beyond_end == "wrap":  # past the end: back by as many whole-day periods as it takes
            past = t + SNAP_D - (tab.end_d - tab.t0_d)
            t = t - np.where(past >= 0, np.floor(past / tab.whole_days) + 1, 0) * tab.whole_days
        i = np.floor((t + SNAP_D) / tab.dt_d).astype(int)
        bad = (i < 0) | (i >= tab.prices_EUR_kWh.size)
        if np.any(bad):
            first = float(np.asarray(t_d, float).reshape(-1)[np.flatnonzero(np.ravel(bad))[0]])
            raise ValueError(f"price series {tab.source} covers t = {tab.t0_d:g} to {tab.end_d:g} d; no price at "
                             f"t = {first:g} d (beyond_end={self.beyond_end!r})")
        return i

    def price_at(self, t_d):
        """The price [EUR/kWh] at time(s) t_d [d]."""
        p = self.table().prices_EUR_kWh[self._index(t_d)]
        return float(p) if np.ndim(t_d) == 0 else p

    def _price1(self, t_d: float) -> float:
        tab = self.table()
        t = t_d - tab.t0_d
        if self.beyond_end == "wrap":
            past = t + SNAP_D - (tab.end_d - tab.t0_d)
            if past >= 0:
                t -= (math.floor(past / tab.whole_days) + 1) * tab.whole_days
        i = math.floor((t + SNAP_D) / tab.dt_d)
        if not 0 <= i < tab.n_rows:
            self._index(t_d)  # raises, naming the series and the time
        return tab.prices_list[i]

    def pieces(self, t0_d: float, t1_d: float):
        """Edges [d] of [t0_d, t1_d] cut where the price changes, and the price [EUR/kWh] of each piece."""
        tab = self.table()
        j0 = math.floor((t0_d - tab.t0_d) / tab.dt_d)
        j1 = math.ceil((t1_d - tab.t0_d) / tab.dt_d)
        changes = [tab.t0_d + j * tab.dt_d for j in range(j0, j1 + 1)]
        return _cut(t0_d, t1_d, changes, self._price1)

    def check_span(self, t0_d: float, t1_d: float) -> None:
        """Refuse (ValueError) a run from t0_d to t1_d [d] that the series does not cover under 'refuse';
        under 'wrap' say in one warning line that the series repeats."""
        tab = self.table()
        if t0_d < tab.t0_d - SNAP_D:
            raise ValueError(f"price series {tab.source} starts at t = {tab.t0_d:g} d; the run starts before it, at "
                             f"t = {t0_d:g} d")
        if t1_d <= tab.end_d + SNAP_D:
            return
        if self.beyond_end == "refuse":
            raise ValueError(f"price series {tab.source} has {tab.prices_EUR_kWh.size} rows, t = {tab.t0_d:g} to "
                             f"{tab.end_d:g} d; the run needs prices up to t = {t1_d:g} d: give a longer series, "
                             "a shorter run, or PriceSeries(..., beyond_end='wrap')")
        warnings.warn(f"price series {tab.source} ends at t = {tab.end_d:g} d; the run to t = {t1_d:g} d repeats it "
                      f"every {tab.whole_days} whole days (beyond_end='wrap')", RuntimeWarning, stacklevel=2)

    def describe(self) -> str:
        tab = self.table()
        return (f"price series {tab.source} (SHA-256 {self.data_hash}..., {tab.prices_EUR_kWh.size} rows of "
                f"{tab.dt_d * 24 * 60:g} min, mean {tab.prices_EUR_kWh.mean():.4f} EUR/kWh; beyond its end: "
                f"{self.beyond_end})")


def day_ahead_2023(beyond_end: str = "refuse") -> PriceSeries:
    """The 2023 day-ahead prices shipped with the package (``plant/data/prices/README.md``)."""
    return PriceSeries(str(PRICES_DIR / "electricity_prices_2023.csv"), beyond_end=beyond_end)


Tariff = Flat | TimeOfUse | PriceSeries


def step_weights(tariff, t0_d: float, dt_d: float) -> tuple[float, float]:
    """Weights (w0, w1) [EUR/kWh] of the energy rates at a step's start and end: the step's energy cost
    is (w0 E0 + w1 E1) dt, the exact integral of the tariff's price times the power linear from E0 to E1
    over [t0_d, t0_d + dt_d] (see the module docstring)."""
    edges, prices = tariff.pieces(t0_d, t0_d + dt_d)
    if len(prices) == 1:  # one price over the step: the trapezoid
        return 0.5 * prices[0], 0.5 * prices[0]
    s = [0.0, *((e - t0_d) / dt_d for e in edges[1:-1]), 1.0]
    w0 = w1 = 0.0
    for a, b, p in zip(s[:-1], s[1:], prices, strict=True):
        half_sq = 0.5 * (b * b - a * a)
        w0 += p * ((b - a) - half_sq)
        w1 += p * half_sq
    return w0, w1


def mean_price(tariff, t0_d: float, t1_d: float) -> float:
    """Time-mean price [EUR/kWh] of the tariff over [t0_d, t1_d] [d]."""
    edges, prices = tariff.pieces(t0_d, t1_d)
    return float(np.dot(prices, np.diff(edges)) / (t1_d - t0_d))


__all__ = ["Band", "Flat", "PriceFileError", "PriceSeries", "PriceTable", "PRICES_DIR", "SHIPPED_PRICE_FILES",
           "Tariff", "TimeOfUse", "day_ahead_2023", "mean_price", "read_prices", "step_weights"]
