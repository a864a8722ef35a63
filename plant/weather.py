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

from .builtin_influent import WEATHER_TYPES, WeatherEvents, builtin_influent
from .influent import Influent, read_influent

# Day types of a 14-day block of the built-in influent, after the official files:
# week 1 dry; the rain file rains on days 8-10, the storm file storms on days 8 and 10.
_BLOCK_PATTERN = {
    "dry": ["dry"] * 14,
    "rain": ["dry"] * 8 + ["rain"] * 2 + ["dry"] * 4,
    "storm": ["dry"] * 8 + ["storm", "dry", "storm"] + ["dry"] * 3,
}


@dataclass(frozen=True)
class WeatherSettings:
    """Random weather. p_dry, p_rain, p_storm: probabilities of a block, -, summing to 1.
    block_days: length of a block of equal weather, d (integer >= 1)."""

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
    draws = rng.choice(len(WEATHER_TYPES), size=n_blocks, p=settings.probabilities)
    return [WEATHER_TYPES[i] for i in draws]


def daily_weather(n_days: int, settings: WeatherSettings | None = None, seed: int | None = 0) -> list[str]:
    """The weather of each day (blocks expanded), as the operator sees it."""
    settings = settings or WeatherSettings()
    blocks = weather_blocks(n_days, settings, seed)
    return [w for w in blocks for _ in range(settings.block_days)][:n_days]


def weather_influent(n_days: int, settings: WeatherSettings | None = None, seed: int | None = 0, *,
                     official_dir: str | Path | None = None, events: WeatherEvents | None = None,
                     start_weekday: int = 0) -> Influent:
    """Influent over ``n_days`` days of random weather.

    Default: the built-in influent; with 1-day blocks each day is a dry, rain or storm day, with
    14-day blocks each block follows the day pattern of the matching official file. With
    ``official_dir`` (a folder with the BSM1 ``dryinfluent.ascii``, ``raininfluent.ascii``,
    ``storminfluent.ascii``) each 14-day block is one whole official file (block_days must be 14).
    The weather label of every sample is the weather of its block.
    """
    settings = settings or WeatherSettings()
    blocks = weather_blocks(n_days, settings, seed)
    if official_dir is not None:
        if settings.block_days != 14:
            raise ValueError("weather_influent: the official files are 14-day blocks; set "
                             f"WeatherSettings.block_days = 14 (got {settings.block_days})")
        files = {w: read_influent(Path(official_dir) / f"{w}influent.ascii", weather=w)
                 for w in WEATHER_TYPES}
        parts = [files[w] for w in blocks]
        inf = Influent.concatenate(parts, source=f"official files, seed {seed}")
        n = n_days * int(round(1 / inf.dt_d))
        return inf.slice(0, n)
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


__all__ = ["WeatherSettings", "weather_blocks", "daily_weather", "weather_influent"]
