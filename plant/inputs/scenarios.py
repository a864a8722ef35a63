"""Influent scenarios as data: frozen settings that build an ``Influent`` and can be part of a
store key.

- ``RandomWeather``: ``days`` of seeded random weather (``plant.inputs.weather``), on the built-in
  influent or, with ``official_dir``, whole official BSM1 files as 14-day blocks;
- ``WeatherWeek``: the BSM1 protocol week of one weather (7 dry days, then days 7-14 of the dry,
  rain or storm file), built in or from the official files;
- ``Window``: the samples of another scenario between two times;
- ``OfficialFile``: one whole official BSM1 file (14 d of dry, rain or storm weather, or the
  constant influent), its time axis moved to start at ``start_d``.

Where a scenario reads files, the SHA-256 of their contents is part of its settings
(``data_hash``) and the folder's location is not: the same files elsewhere are the same scenario,
an edited file is another one.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

from plant.inputs.builtin_influent import builtin_influent
from plant.inputs.influent import STEPS_PER_DAY, WEATHERS, Influent, read_influent
from plant.inputs.weather import WeatherSettings, weather_influent

OFFICIAL_FILES = {w: f"{w}influent.ascii" for w in WEATHERS}


def files_hash(folder, names) -> str:
    """SHA-256 (16 hex digits) of the contents of ``names`` in ``folder``; a missing file is an error
    naming it."""
    h = hashlib.sha256()
    for name in sorted(names):
        path = Path(folder) / name
        if not path.is_file():
            raise FileNotFoundError(f"influent file {path} not found (expected the official BSM1 file {name} "
                                    f"in {folder})")
        h.update(name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _hash_official(obj, names) -> None:
    if obj.official_dir is not None and not obj.data_hash:
        object.__setattr__(obj, "data_hash", files_hash(obj.official_dir, names))


@dataclass(frozen=True)
class RandomWeather:
    """Random weather over a run.

    Attributes:
        days: Length [d].
        seed: The seed of the weather draw.
        weather: The block probabilities and length (``plant.inputs.weather.WeatherSettings``).
        official_dir: A folder of the official files (None: the built-in influent).
        data_hash: The SHA-256 of the official files used (set when made; the folder's location is not
            part of a key, their content is).
        warmup_constant_d: A warm-up on the official constant influent that ``days`` start with [d].
        warmup_dry_d: Then a warm-up on the official dry file [d] (the random blocks follow; official
            files only).
    """

    days: int
    seed: int
    weather: WeatherSettings = WeatherSettings()
    official_dir: str | None = field(default=None, metadata={"store_key": False})
    data_hash: str = ""
    warmup_constant_d: int = 0
    warmup_dry_d: int = 0

    def __post_init__(self):
        if not (isinstance(self.days, int) and self.days >= 1):
            raise ValueError(f"RandomWeather.days must be an integer >= 1, got {self.days!r}")
        if not isinstance(self.seed, int):
            raise ValueError(f"RandomWeather.seed must be an integer, got {self.seed!r}")
        for name in ("warmup_constant_d", "warmup_dry_d"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 0):
                raise ValueError(f"RandomWeather.{name} must be an integer >= 0 (days), got {v!r}")
        if self.warmup_d and self.official_dir is None and not self.data_hash:
            raise ValueError("RandomWeather: a warm-up (warmup_constant_d, warmup_dry_d) runs on the official "
                             "constant and dry files; give official_dir (plant.inputs.influent.OFFICIAL_DATA_DIR)")
        if self.warmup_d >= self.days:
            raise ValueError(f"RandomWeather: the warm-up ({self.warmup_d} d) must be shorter than days "
                             f"({self.days} d)")
        names = set(OFFICIAL_FILES.values()) | ({"constinfluent.ascii"} if self.warmup_constant_d else set())
        _hash_official(self, names)

    @property
    def warmup_d(self) -> int:
        """Length of the warm-up before the random weather [d]."""
        return self.warmup_constant_d + self.warmup_dry_d

    @property
    def duration_d(self) -> float:
        """How long the scenario's influent lasts [d]."""
        return float(self.days)

    def influent(self) -> Influent:
        return weather_influent(self.days, self.weather, seed=self.seed, official_dir=self.official_dir,
                                warmup_constant_d=self.warmup_constant_d, warmup_dry_d=self.warmup_dry_d)

    def describe(self) -> str:
        w = self.weather
        src = ("official BSM1 files, each block one whole file" if self.official_dir and w.block_days == 14
               else "official BSM1 files" if self.official_dir else "built-in influent")
        warm = (f"a {self.warmup_d}-d warm-up ({self.warmup_constant_d} d constant influent, {self.warmup_dry_d} d "
                "dry files), then " if self.warmup_d else "")
        return (f"{self.days} d: {warm}random weather (seed {self.seed}; {w.block_days}-day blocks, dry {w.p_dry:.0%}, "
                f"rain {w.p_rain:.0%}, storm {w.p_storm:.0%}; {src})")


@dataclass(frozen=True)
class WeatherWeek:
    """The BSM1 protocol of one weather: 7 dry days, then days 7-14 of that weather's file.

    Attributes:
        weather: One of ``plant.inputs.influent.WEATHERS``.
        official_dir: A folder of the official files (None: the built-in influent).
        data_hash: The SHA-256 of the files used (set when made).
    """

    weather: str
    official_dir: str | None = field(default=None, metadata={"store_key": False})
    data_hash: str = ""

    def __post_init__(self):
        if self.weather not in WEATHERS:
            raise ValueError(f"WeatherWeek.weather must be one of {WEATHERS}, got {self.weather!r}")
        _hash_official(self, {OFFICIAL_FILES["dry"], OFFICIAL_FILES[self.weather]})

    @property
    def duration_d(self) -> float:
        """How long the scenario's influent lasts [d]: the two weeks of the BSM1 protocol."""
        return 14.0

    def influent(self) -> Influent:
        if self.official_dir is None:
            inf = builtin_influent(["dry"] * 7 + [self.weather] * 7)
            labels = tuple("dry" if t < 7 else self.weather for t in inf.t_d)
            return Influent(inf.t_d, inf.data, labels, source=f"built-in {self.weather} week")
        folder = Path(self.official_dir)
        dry = read_influent(folder / OFFICIAL_FILES["dry"], weather="dry")
        week = read_influent(folder / OFFICIAL_FILES[self.weather], weather=self.weather)
        return Influent.concatenate([dry.slice(0, 7 * STEPS_PER_DAY),
                                     week.slice(7 * STEPS_PER_DAY, 14 * STEPS_PER_DAY + 1)],
                                    source=f"official BSM1 {self.weather} week")

    def describe(self) -> str:
        src = "official BSM1 files" if self.official_dir else "built-in influent"
        return f"BSM1 {self.weather} week (7 dry days, then days 7-14 of the {self.weather} file; {src})"


@dataclass(frozen=True)
class Window:
    """The samples of another scenario in a window of time.

    Attributes:
        source: The scenario.
        t0_d: Start of the window [d].
        t1_d: End of the window [d].
    """

    source: RandomWeather | WeatherWeek
    t0_d: float
    t1_d: float

    def __post_init__(self):
        if not (0 <= self.t0_d < self.t1_d):
            raise ValueError(f"Window: need 0 <= t0_d < t1_d, got {self.t0_d}, {self.t1_d} d")

    @property
    def duration_d(self) -> float:
        return float(self.t1_d - self.t0_d)

    def influent(self) -> Influent:
        inf = self.source.influent()
        a, b = int(round(self.t0_d * STEPS_PER_DAY)), int(round(self.t1_d * STEPS_PER_DAY)) + 1
        if b > len(inf):
            raise ValueError(f"Window: {self.source.describe()} has {len(inf)} samples "
                             f"({(len(inf) - 1) / STEPS_PER_DAY:g} d); the window needs up to t = {self.t1_d} d")
        return inf.slice(a, b)

    def describe(self) -> str:
        return f"days {self.t0_d:g}-{self.t1_d:g} of {self.source.describe()}"


OFFICIAL_FILE_NAMES = {**OFFICIAL_FILES, "const": "constinfluent.ascii"}


@dataclass(frozen=True)
class OfficialFile:
    """One official BSM1 file, whole, its time moved (the file starts at 0 d: a weather file that follows the
    14-day dry file in one noise sequence starts at 14 d).

    Attributes:
        weather: dry, rain, storm or const.
        official_dir: The folder of the files (their content hash counts, not its location).
        start_d: Where its time starts [d].
        data_hash: The SHA-256 of the file (set when made).
    """

    weather: str
    official_dir: str = field(default=None, metadata={"store_key": False})
    start_d: float = 0.0
    data_hash: str = ""

    def __post_init__(self):
        if self.weather not in OFFICIAL_FILE_NAMES:
            raise ValueError(f"OfficialFile.weather must be one of {list(OFFICIAL_FILE_NAMES)}, got {self.weather!r}")
        if self.official_dir is None and not self.data_hash:
            raise ValueError("OfficialFile: give official_dir, the folder of the official BSM1 files "
                             "(plant.inputs.influent.OFFICIAL_DATA_DIR)")
        if not (isinstance(self.start_d, (int, float)) and self.start_d >= 0):
            raise ValueError(f"OfficialFile.start_d must be a time >= 0 d, got {self.start_d!r}")
        _hash_official(self, {OFFICIAL_FILE_NAMES[self.weather]})

    @property
    def duration_d(self) -> float:
        """How long the file lasts [d]: 14 d."""
        return 14.0

    def influent(self) -> Influent:
        f = read_influent(Path(self.official_dir) / OFFICIAL_FILE_NAMES[self.weather],
                          weather=None if self.weather == "const" else self.weather)
        if self.start_d == 0:
            return f
        return Influent(f.t_d + self.start_d, f.data, f.weather, f.source, f.meta)

    def describe(self) -> str:
        at = f", from t = {self.start_d:g} d" if self.start_d else ""
        return f"the official BSM1 {self.weather} file (14 d{at})"


Scenario = RandomWeather | WeatherWeek | Window | OfficialFile

__all__ = ["RandomWeather", "WeatherWeek", "Window", "OfficialFile", "OFFICIAL_FILE_NAMES", "Scenario", "files_hash",
           "OFFICIAL_FILES"]
