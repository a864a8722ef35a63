"""The built-in influent: BSM1-like dry, rain and storm days for any sequence of day types.

Needs no files. Dry days follow the diurnal and weekly pattern of the BSM1 dry-weather file: Q
and each pollutant load (Q * C) are a weekly mean times a factor per day of the week times a
Fourier series of the daily cycle, fitted once to the official file
(``tools/fit_builtin_influent.py``, coefficients in ``plant/data/builtin_dry_week.json``).
Rain days add a plateau of extra flow that dilutes the dry loads, as the rain file's event does.
Storm days add one short high-flow event carrying a first flush of particulates, shaped after the
first storm event of the storm file. X_BA = X_P = S_O = S_NO = 0 and S_ALK = 7 mol/m3.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from plant.infrastructure import shipped
from plant.infrastructure.checks import check_fields
from plant.inputs.influent import S_ALK_DEFAULT, SAMPLE_INTERVAL_D, WEATHERS, Influent
from plant.units.components import IDX, N_COMP, N_INFLUENT

DRY_COLUMNS = ("S_S", "X_BH", "X_S", "X_I", "S_NH", "S_I", "S_ND", "X_ND")
N_HARMONICS = 10
MODEL_FILE = shipped.DATA_DIR / "builtin_dry_week.json"


@dataclass(frozen=True)
class WeatherEvents:
    """Shape of the rain and storm additions to a dry day.

    Attributes:
        rain_extra_Q_m3_d: Extra flow on rain days [m3/d] (the rain file's plateau is 20000 m3/d).
        rain_ramp_h: Duration of the linear ramps at the start and end of a rain spell [h].
        storm_start_h: Start of the storm event [h after midnight].
        storm_duration_h: Its duration [h].
        storm_peak_extra_Q_m3_d: Its peak extra flow [m3/d].
        storm_taper: Fraction of the event spent in the cosine ramps (Tukey window) [-].
        first_flush_kg: Extra particulate mass per storm [kg] (X_I, X_S, X_BH as COD; X_ND as N).
        first_flush_decay_h: Time constant of the first flush's decay within the event [h].
    """

    rain_extra_Q_m3_d: float = 20000.0
    rain_ramp_h: float = 1.0
    storm_start_h: float = 19.5
    storm_duration_h: float = 2.75
    storm_peak_extra_Q_m3_d: float = 40000.0
    storm_taper: float = 0.6
    first_flush_kg: tuple = (("X_I", 1010.0), ("X_S", 1057.0), ("X_BH", 230.0), ("X_ND", 86.0))
    first_flush_decay_h: float = 0.75

    def __post_init__(self):
        check_fields(self, positive=("rain_ramp_h", "storm_duration_h", "first_flush_decay_h"),
                      nonnegative=("rain_extra_Q_m3_d", "storm_peak_extra_Q_m3_d"),
                      fraction=("storm_taper",))
        if not (0 <= self.storm_start_h and self.storm_start_h + self.storm_duration_h <= 24):
            raise ValueError("WeatherEvents.storm_start_h + storm_duration_h must lie within the "
                             f"day (0-24 h), got {self.storm_start_h} + {self.storm_duration_h}")
        for name, mass in self.first_flush_kg:
            if name not in ("X_I", "X_S", "X_BH", "X_ND") or not mass >= 0:
                raise ValueError(f"WeatherEvents.first_flush_kg: expected (X_I|X_S|X_BH|X_ND, kg >= 0), "
                                 f"got ({name!r}, {mass!r})")


@lru_cache(maxsize=1)
def _dry_model() -> dict:
    try:
        model = json.loads(MODEL_FILE.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise RuntimeError(f"{MODEL_FILE}: cannot read the built-in influent model ({exc})") from None
    missing = [c for c in ("Q",) + DRY_COLUMNS if c not in model.get("columns", {})]
    if missing:
        raise RuntimeError(f"{MODEL_FILE}: columns {missing} missing from the built-in influent model")
    return model


def _dry_column(name: str, t_d: np.ndarray, weekday: np.ndarray) -> np.ndarray:
    col = _dry_model()["columns"][name]
    shape = np.full_like(t_d, col["offset"])
    for h, (a, b) in enumerate(zip(col["cos"], col["sin"], strict=True), start=1):
        shape += a * np.cos(2 * np.pi * h * t_d) + b * np.sin(2 * np.pi * h * t_d)
    return col["mean"] * np.asarray(col["day_factor"])[weekday] * shape


def _tukey(tau: np.ndarray, taper: float) -> np.ndarray:
    """Tukey window on tau in [0, 1] (0 outside)."""
    w = np.where((tau >= 0) & (tau <= 1), 1.0, 0.0)
    if taper > 0:
        edge = taper / 2
        rise = (tau >= 0) & (tau < edge)
        fall = (tau > 1 - edge) & (tau <= 1)
        w[rise] = 0.5 * (1 - np.cos(np.pi * tau[rise] / edge))
        w[fall] = 0.5 * (1 - np.cos(np.pi * (1 - tau[fall]) / edge))
    return w


def builtin_influent(days, *, start_weekday: int = 0, events: WeatherEvents | None = None,
                     dt_d: float = SAMPLE_INTERVAL_D, t0_d: float = 0.0) -> Influent:
    """Influent for a sequence of day types ('dry', 'rain', 'storm'), sampled every ``dt_d`` days.

    ``start_weekday`` is the day of the week of the first day (0 = the first day of the BSM1 dry
    file, a weekday; days 5 and 6 of its week are the weekend).
    """
    events = events or WeatherEvents()
    days = list(days)
    bad = [(i, d) for i, d in enumerate(days) if d not in WEATHERS]
    if bad:
        raise ValueError(f"builtin_influent: day {bad[0][0]} has unknown weather {bad[0][1]!r}; "
                         f"expected one of {WEATHERS}")
    if not days:
        raise ValueError("builtin_influent: no days given")
    if not 0 <= int(start_weekday) <= 6:
        raise ValueError(f"builtin_influent: start_weekday must be 0..6, got {start_weekday!r}")
    per_day = int(round(1.0 / dt_d))
    n = per_day * len(days)
    t = np.arange(n) * dt_d
    day_idx = np.minimum((np.floor(t + 1e-9)).astype(int), len(days) - 1)
    weekday = (day_idx + int(start_weekday)) % 7
    kinds = np.array(days)[day_idx]

    Q_dry = _dry_column("Q", t, weekday)
    loads = {c: _dry_column(c, t, weekday) for c in DRY_COLUMNS}  # g/d

    rain = (kinds == "rain").astype(float)
    ramp = max(1, int(round(events.rain_ramp_h / 24.0 / dt_d)))
    if ramp > 1:  # linear ramps at the edges of rain spells
        rain = np.convolve(np.pad(rain, (ramp // 2, ramp - 1 - ramp // 2), mode="edge"),
                           np.ones(ramp) / ramp, mode="valid")
    Q_extra = events.rain_extra_Q_m3_d * rain

    hour = (t - np.floor(t + 1e-9)) * 24.0
    tau = (hour - events.storm_start_h) / events.storm_duration_h
    storm_day = kinds == "storm"
    window = np.where(storm_day, _tukey(tau, events.storm_taper), 0.0)
    Q_extra = Q_extra + events.storm_peak_extra_Q_m3_d * window
    flush_shape = window * np.exp(-np.clip(tau, 0, None) * events.storm_duration_h
                                  / events.first_flush_decay_h)
    # normalise the flush so that one storm carries first_flush_kg, whatever the sampling
    fine = np.linspace(0, 1, 2001)
    one_event = _tukey(fine, events.storm_taper) * np.exp(
        -fine * events.storm_duration_h / events.first_flush_decay_h)
    event_integral_d = np.trapezoid(one_event, dx=events.storm_duration_h / 24.0 / 2000)
    for name, mass_kg in events.first_flush_kg:
        loads[name] = loads[name] + mass_kg * 1000.0 * flush_shape / event_integral_d

    Q = Q_dry + Q_extra
    data = np.zeros((n, N_INFLUENT))
    for c in DRY_COLUMNS:
        data[:, IDX[c]] = loads[c] / Q
    data[:, IDX["S_ALK"]] = S_ALK_DEFAULT
    data[:, N_COMP] = Q
    return Influent(t0_d + t, data, tuple(kinds.tolist()), source="builtin",
                    meta={"days": days, "start_weekday": int(start_weekday)})


__all__ = ["builtin_influent", "WeatherEvents", "DRY_COLUMNS"]
