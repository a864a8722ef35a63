"""Influent forecasts for the NMPC's horizon: perfect (the true future influent, an upper bound on what
a forecast can give), diurnal (the built-in dry-weather day at the same time of day) and persistence
(the current sample held)."""
from __future__ import annotations

import numpy as np

from plant.inputs.builtin_influent import builtin_influent
from plant.inputs.influent import Influent

from .settings import FORECAST_MODES


class Forecast:
    """Influent rows (n, 14) at future times, given the time and the current sample."""

    mode = "persistence"

    def __call__(self, t_d: float, current: np.ndarray, times_d: np.ndarray) -> np.ndarray:
        return np.repeat(np.asarray(current, float)[None], len(times_d), axis=0)


class PerfectForecast(Forecast):
    """The true future influent (an upper bound on what a forecast can give)."""

    mode = "perfect"

    def __init__(self, influent: Influent):
        self.influent = influent

    def __call__(self, t_d, current, times_d):
        t = np.clip(np.asarray(times_d, float), self.influent.t_d[0], self.influent.t_d[-1])
        return np.column_stack([np.interp(t, self.influent.t_d, self.influent.data[:, j])
                                for j in range(self.influent.data.shape[1])])


class DiurnalForecast(Forecast):
    """The built-in dry-weather day at the same time of day (weekday profile)."""

    mode = "diurnal"

    def __init__(self):
        day = builtin_influent(["dry"])
        self._t = day.t_d
        self._data = day.data

    def __call__(self, t_d, current, times_d):
        phase = np.mod(np.asarray(times_d, float), 1.0)
        return np.column_stack([np.interp(phase, self._t, self._data[:, j], period=1.0)
                                for j in range(self._data.shape[1])])


def make_forecast(mode: str, influent: Influent | None = None) -> Forecast:
    if mode == "perfect":
        if influent is None:
            raise ValueError("the perfect forecast needs the influent the plant will see")
        return PerfectForecast(influent)
    if mode == "diurnal":
        return DiurnalForecast()
    if mode == "persistence":
        return Forecast()
    raise ValueError(f"unknown forecast mode {mode!r}; expected one of {FORECAST_MODES}")


__all__ = ["Forecast", "PerfectForecast", "DiurnalForecast", "make_forecast"]
