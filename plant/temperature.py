"""The BSM2 temperature dependence of the activated sludge: ASM1 kinetics, oxygen saturation, KLa.

As the BSM2 sets them (Jeppsson et al. 2007; the Lund implementation's ASM1 block): each of the six
temperature-sensitive rates moves exponentially through its 15 degC (BSM1) value and a 10 degC
value, ``k(T) = k15 * exp(ln(k15 / k10) / 5 * (T - 15))``; the oxygen saturation follows the
van 't Hoff form scaled to the BSM1's 8 g O2/m3 at 15 degC (the conversion factor 8/10.5 *
0.9997743214); KLa grows by 2.4 % per degC. At 15 degC every value is the BSM1's.
"""
from __future__ import annotations

import dataclasses
import math

from .parameters import ASM1Parameters

# The 10 degC values of the temperature-sensitive ASM1 parameters [1/d; k_a m3/(g COD d)].
AT_10_C = {"mu_H": 3.0, "b_H": 0.2, "mu_A": 0.3, "b_A": 0.03, "k_h": 2.5, "k_a": 0.04}
KLA_THETA = 1.024  # [-] per degC
SO_SAT_FACTOR = 8.0 / 10.5 * 0.9997743214  # scales the saturation formula to 8 g O2/m3 at 15 degC


def asm1_at(T_C: float, base: ASM1Parameters | None = None) -> ASM1Parameters:
    """``base`` (its rates at 15 degC; default the BSM1's) moved to ``T_C`` [deg C]."""
    base = ASM1Parameters() if base is None else base
    if not math.isfinite(T_C) or not -5.0 <= T_C <= 45.0:
        raise ValueError(f"temperature must be within -5..45 deg C, got {T_C!r}")
    moved = {name: getattr(base, name) * math.exp(math.log(getattr(base, name) / k10) / 5.0 * (T_C - 15.0))
             for name, k10 in AT_10_C.items()}
    return dataclasses.replace(base, **moved)


def S_O_sat_at(T_C: float) -> float:
    """The oxygen saturation concentration [g O2/m3] at ``T_C`` [deg C]."""
    T = (T_C + 273.15) / 100.0
    return SO_SAT_FACTOR * 56.12 * 6791.5 * math.exp(-66.7354 + 87.4755 / T + 24.4526 * math.log(T))


def kla_factor(T_C: float) -> float:
    """KLa at ``T_C`` over KLa at 15 degC [-]."""
    return KLA_THETA ** (T_C - 15.0)
