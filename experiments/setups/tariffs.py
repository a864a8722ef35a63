"""The tariffs the studies offer by name (``--tariff NAME``): the energy price in time, beside the cost
form's flat price."""
from __future__ import annotations

from plant.economics.tariff import Band, TimeOfUse, day_ahead_2023

TIME_OF_USE = TimeOfUse((Band("off-peak", 22, 6, 0.06), Band("shoulder", 6, 17, 0.10), Band("peak", 17, 22, 0.20)))
"""A time-of-use tariff of three bands [EUR/kWh]: off-peak 22-6 h 0.06, shoulder 6-17 h 0.10, peak
17-22 h 0.20 (the peak on the day-ahead series' evening peak; the shoulder at the flat 0.1)."""
TARIFFS = {"flat": None, "tou": TIME_OF_USE, "day_ahead": "day_ahead_2023"}
"""``--tariff``: the energy price in time by name. flat: the cost form's flat price (the default);
tou: ``TIME_OF_USE``; day_ahead: the 2023 day-ahead series shipped with the package, repeated by
whole days past its end (a study's random-weather window lies beyond day 364)."""


def tariff(name: str):
    """The tariff of ``--tariff NAME`` (None: flat); an unknown name lists the valid ones."""
    if name not in TARIFFS:
        raise ValueError(f"--tariff: unknown tariff {name!r}; expected one of {', '.join(TARIFFS)}")
    value = TARIFFS[name]
    return day_ahead_2023(beyond_end="wrap") if value == "day_ahead_2023" else value


__all__ = ["TARIFFS", "TIME_OF_USE", "tariff"]
