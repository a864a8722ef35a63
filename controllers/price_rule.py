"""A price-rule baseline: the tank-5 DO set-point lowered in each day's dearest hours and raised in its
cheapest, from the run's electricity tariff; nothing else is read.

Choices made here:
- a day is [n, n + 1) d of the run's time (t = 0 d at midnight, as the tariffs' time axis,
  ``plant.economics.tariff``), its hours [n + h/24, n + (h + 1)/24) d; an hour's price is the tariff's time-mean
  price over it (for the hourly day-ahead series, the hour's price), rounded to 1e-12 EUR/kWh so that
  equal prices are tied (``PRICE_DECIMALS``). The whole current day's prices are
  read at once: a day-ahead price is known the day before;
- of the day's N priced hours, with k = floor(share N), an hour is dear when at least N - k hours of
  the day are strictly cheaper, and cheap when at least N - k are strictly dearer: with distinct prices
  exactly the k dearest and the k cheapest hours; hours tied at the boundary are neither (so a flat
  tariff gives no dear and no cheap hour, the normal set-point all day). Hours past the end of a price
  series (a run that ends there) are left out of the ranking;
- the set-point of the hour containing the decision time holds until the next decision; the nitrate
  loop stays at the BSM1 default (1 g N/m3 in tank 2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from plant.economics.tariff import mean_price
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP, Operation
from plant.simulation.contract import Observation

HOURS = 24
PRICE_DECIMALS = 12
"""Hourly prices are compared rounded to this many decimals of EUR/kWh: prices equal to 1e-12 EUR/kWh are tied
(an hour's mean price is a sum of pieces and rounds by an ulp or so from hour to hour)."""
TIME_SNAP_D = 1e-9
"""How close to a day's or an hour's start a decision time counts as in it [d] (sample times are sums)."""


@dataclass(frozen=True)
class PriceRuleSettings:
    """The price rule: a lower DO set-point in the dearest hours of each day, a higher one in the cheapest.

    Attributes:
        share: The fraction of each day's hours counted dear (the dearest) and as many counted cheap
            (the cheapest) [-], in (0, 0.5].
        low_g_m3: Tank-5 DO set-point in the dear hours [g O2/m3].
        normal_g_m3: In the other hours [g O2/m3].
        high_g_m3: In the cheap hours [g O2/m3] (low <= normal <= high).
    """

    share: float = 0.25
    low_g_m3: float = 1.5
    normal_g_m3: float = 2.0
    high_g_m3: float = 2.5

    def __post_init__(self):
        s = self.share
        if isinstance(s, bool) or not (isinstance(s, (int, float)) and 0 < s <= 0.5):
            raise ValueError(f"PriceRuleSettings.share must be a fraction of the day's hours in (0, 0.5], got {s!r}")
        for name in ("low_g_m3", "normal_g_m3", "high_g_m3"):
            sp = getattr(self, name)
            if isinstance(sp, bool) or not (isinstance(sp, (int, float)) and 0 < sp <= 8):
                raise ValueError(f"PriceRuleSettings.{name} must be in (0, 8] g O2/m3, got {sp!r}")
        if not self.low_g_m3 <= self.normal_g_m3 <= self.high_g_m3:
            raise ValueError(f"PriceRuleSettings: need low_g_m3 <= normal_g_m3 <= high_g_m3, got {self.low_g_m3!r}, "
                             f"{self.normal_g_m3!r}, {self.high_g_m3!r} g O2/m3")


def hour_classes(tariff, day: int, share: float) -> np.ndarray:
    """Per hour of day ``day`` (24,): +1 dear, -1 cheap, 0 neither (see the module docstring)."""
    prices = np.full(HOURS, np.nan)
    for h in range(HOURS):
        try:
            prices[h] = mean_price(tariff, day + h / HOURS, day + (h + 1) / HOURS)
        except ValueError:  # past the end of a price series: not ranked
            pass
    ok = np.isfinite(prices)
    n = int(ok.sum())
    k = math.floor(share * n + 1e-9)
    out = np.zeros(HOURS, int)
    if k == 0:
        return out
    p = np.round(prices[ok], PRICE_DECIMALS)
    cheaper = (p[None, :] < p[:, None]).sum(axis=1)
    dearer = (p[None, :] > p[:, None]).sum(axis=1)
    cls = np.where(cheaper >= n - k, 1, np.where(dearer >= n - k, -1, 0))
    out[ok] = cls
    return out


class PriceRule:
    """Sets the tank-5 DO set-point from the tariff's prices of the current day.

    settings: ``PriceRuleSettings``; tariff: the run's (``CostParameters.energy_tariff``); base: the
    operation whose DO set-point is replaced (default the BSM1 default control)."""

    def __init__(self, settings: PriceRuleSettings | None = None, tariff=None, base: Operation = DEFAULT_CLOSED_LOOP,
                 name: str = "price rule"):
        if tariff is None or not callable(getattr(tariff, "pieces", None)):
            raise ValueError("PriceRule: needs the run's tariff (plant.economics.tariff: Flat, TimeOfUse, "
                             f"PriceSeries), got {tariff!r}")
        self.settings = settings or PriceRuleSettings()
        self.tariff = tariff
        self.name = name
        s = self.settings
        self._setpoints = {1: float(s.low_g_m3), 0: float(s.normal_g_m3), -1: float(s.high_g_m3)}
        self._ops = {c: base.with_do_setpoint(sp) for c, sp in self._setpoints.items()}
        self._days: dict = {}

    def reset(self, *, seed: int | None = None) -> None:
        pass

    def classes(self, day: int) -> np.ndarray:
        """The hours of day ``day``: +1 dear, -1 cheap, 0 neither (cached per day)."""
        if day not in self._days:
            if len(self._days) > 8:
                self._days.clear()
            self._days[day] = hour_classes(self.tariff, day, self.settings.share)
        return self._days[day]

    def act(self, obs: Observation) -> tuple[Operation, dict]:
        t = float(obs.t_d)
        day = math.floor(t + TIME_SNAP_D)
        hour = min(HOURS - 1, max(0, math.floor((t - day) * HOURS + TIME_SNAP_D * HOURS)))
        c = int(self.classes(day)[hour])
        return self._ops[c], {"DO_setpoint_g_m3": self._setpoints[c], "price_class": float(c)}


__all__ = ["PriceRule", "PriceRuleSettings", "hour_classes"]
