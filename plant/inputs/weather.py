"""Seeded random weather and the multi-year influent built from it.

Each block of ``block_days`` days (default 1, as in the ITPI paper's day-by-day weather plot;
14 for the authors' public model, one whole BSM1 influent file per block) is dry, rain or storm
with probabilities 0.7 / 0.2 / 0.1, drawn independently.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from plant.inputs.builtin_influent import WeatherEvents, builtin_influent
from plant.inputs.influent import STEPS_PER_DAY, WEATHERS, Influent, read_influent

# Day types of a 14-day block of the built-in influent, after the official files:
# week 1 dry; the rain file rains on days 8-10, the storm file storms on days 8 and 10.
_BLOCK_PATTERN = {
    "dry": ["dry"] * 14,
    "rain": ["dry"] * 8 + ["rain"] * 2 + ["dry"] * 4,
    "storm": ["dry"] * 8 + ["storm", "dry", "storm"] + ["dry"] * 3,
}


@dataclass(frozen=True)
class WeatherSettings:
    """Random weather in blocks of equal weather.

    Attributes:
        p_dry: Probability of a dry block [-].
        p_rain: Probability of a rain block [-].
        p_storm: Probability of a storm block [-] (the three sum to 1).
        block_days: Length of a block [d] (an integer >= 1).
    """

    p_dry: float = 0.7
    p_rain: float = 0.2
    p_storm: float = 0.1
    block_days: int = 1

    def __post_init__(self):
        for name in ("p_dry", "p_rain", "p_storm"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0 <= v <= 1):
                raise ValueError(f"WeatherSettings.{name} must be a probability in [0, 1], got {v!r}")
        total = self.p_dry + self.p_rain + self.p_storm
        if not math.isclose(total, 1.0, abs_tol=1e-9):
            raise ValueError(f"WeatherSettings: p_dry + p_rain + p_storm must sum to 1, got {total:.6g}")
        if not (isinstance(self.block_days, int) and self.block_days >= 1):
            raise ValueError(f"WeatherSettings.block_days must be an integer >= 1 (days), "
                             f"got {self.block_days!r}")

    @property
    def probabilities(self) -> tuple:
        return (self.p_dry, self.p_rain, self.p_storm)


def weather_blocks(n_days: int, settings: WeatherSettings | None = None,
                   seed: int | None = 0) -> list[str]:
    """Weather of each block covering ``n_days`` days, drawn with ``seed``."""
    settings = settings or WeatherSettings()
    if not (isinstance(n_days, int) and n_days >= 1):
        raise ValueError(f"weather_blocks: n_days must be an integer >= 1, got {n_days!r}")
    n_blocks = -(-n_days // settings.block_days)
    rng = np.random.default_rng(seed)
    draws = rng.choice(len(WEATHERS), size=n_blocks, p=settings.probabilities)
    return [WEATHERS[i] for i in draws]


def daily_weather(n_days: int, settings: WeatherSettings | None = None, seed: int | None = 0) -> list[str]:
    """The weather of each day (blocks expanded), as the operator sees it."""
    settings = settings or WeatherSettings()
    blocks = weather_blocks(n_days, settings, seed)
    return [w for w in blocks for _ in range(settings.block_days)][:n_days]


def warmup_influent(constant_d: int, dry_d: int, official_dir: str | Path) -> Influent:
    """The warm-up of the ITPI authors' public set-up: ``constant_d`` days [d] of the official
    constant influent, then ``dry_d`` days of whole official dry files (the authors: 84 + 28 d), on
    the 15-min grid, labelled dry (the operator holds its dry set-point)."""
    for name, v in (("constant_d", constant_d), ("dry_d", dry_d)):
        if not (isinstance(v, int) and v >= 0):
            raise ValueError(f"warmup_influent: {name} must be an integer >= 0 days, got {v!r}")
    if official_dir is None:
        raise ValueError("warmup_influent: the warm-up runs on the official constant and dry influent files; "
                         "give official_dir (e.g. plant.inputs.influent.OFFICIAL_DATA_DIR, shipped with the package)")
    dry = read_influent(Path(official_dir) / "dryinfluent.ascii", weather="dry")
    const = read_influent(Path(official_dir) / "constinfluent.ascii")
    per_day = STEPS_PER_DAY  # the files' grid; their time column is rounded (1.041667e-2 d)
    parts = []
    if constant_d:
        n = constant_d * per_day
        parts.append(Influent(np.arange(n) / per_day, np.tile(const.data[0], (n, 1)), ("dry",) * n,
                              source="official constant influent"))
    if dry_d:
        n_files = -(-dry_d * per_day // len(dry))
        parts.append(Influent.concatenate([dry] * n_files).slice(0, dry_d * per_day))
    if not parts:
        raise ValueError("warmup_influent: a warm-up of 0 days has no samples")
    return Influent.concatenate(parts, source=f"warm-up: {constant_d} d constant, {dry_d} d dry")


def weather_influent(n_days: int, settings: WeatherSettings | None = None, seed: int | None = 0, *,
                     official_dir: str | Path | None = None, events: WeatherEvents | None = None,
                     start_weekday: int = 0, warmup_constant_d: int = 0, warmup_dry_d: int = 0) -> Influent:
    """Influent over ``n_days`` days of random weather.

    Default: the built-in influent; with 1-day blocks each day is a dry, rain or storm day, with
    14-day blocks each block follows the day pattern of the matching official file. With
    ``official_dir`` (a folder with the BSM1 ``dryinfluent.ascii``, ``raininfluent.ascii``,
    ``storminfluent.ascii``) each 14-day block is one whole official file (block_days must be 14).
    The weather label of every sample is the weather of its block.

    With a warm-up (``warmup_constant_d`` + ``warmup_dry_d`` days, official files only, see
    ``warmup_influent``) the ``n_days`` start with it and the random blocks follow it, as in the
    authors' public model (random weather from day 112).
    """
    settings = settings or WeatherSettings()
    warm = warmup_constant_d + warmup_dry_d
    if warm:
        if warm >= n_days:
            raise ValueError(f"weather_influent: the warm-up ({warm} d) must be shorter than the {n_days} d "
                             "of the scenario")
        head = warmup_influent(warmup_constant_d, warmup_dry_d, official_dir)
        rest = weather_influent(n_days - warm, settings, seed, official_dir=official_dir)
        inf = Influent.concatenate([head, rest], source=f"{head.source}, then {rest.source}")
        return Influent(inf.t_d, inf.data, inf.weather, inf.source,
                        meta={"warmup_d": warm, "block_days": settings.block_days,
                              "weather_blocks": rest.meta["weather_blocks"]})
    blocks = weather_blocks(n_days, settings, seed)
    if official_dir is not None:
        if settings.block_days != 14:
            raise ValueError("weather_influent: the official files are 14-day blocks; set "
                             f"WeatherSettings.block_days = 14 (got {settings.block_days})")
        files = {w: read_influent(Path(official_dir) / f"{w}influent.ascii", weather=w)
                 for w in WEATHERS}
        parts = [files[w] for w in blocks]
        inf = Influent.concatenate(parts, source=f"official files, seed {seed}")
        n = n_days * STEPS_PER_DAY
        inf = inf.slice(0, n)  # on the exact 15-min grid: the files' time column is rounded (1.041667e-2 d)
        return Influent(np.arange(n) / STEPS_PER_DAY, inf.data, inf.weather, inf.source,
                        meta={"block_days": settings.block_days, "weather_blocks": blocks})
    if settings.block_days == 14:
        days = [d for w in blocks for d in _BLOCK_PATTERN[w]][:n_days]
    else:
        days = [w for w in blocks for _ in range(settings.block_days)][:n_days]
    inf = builtin_influent(days, start_weekday=start_weekday, events=events)
    labels = [w for w in blocks for _ in range(settings.block_days)][:n_days]
    per_day = len(inf) // n_days
    sample_labels = tuple(labels[i // per_day] for i in range(len(inf)))
    return Influent(inf.t_d, inf.data, sample_labels, source=f"built-in, seed {seed}",
                    meta={"days": days, "weather_blocks": blocks, "block_days": settings.block_days})


__all__ = ["WeatherSettings", "weather_blocks", "daily_weather", "weather_influent", "warmup_influent"]
