"""The BSM2 temperature dependence of the activated sludge: ASM1 kinetics, oxygen saturation, KLa.

As the BSM2 sets them (Jeppsson et al. 2007; the Lund implementation's ASM1 block): each of the six
temperature-sensitive rates moves exponentially through its 15 degC (BSM1) value and a 10 degC
value, ``k(T) = k15 * exp(ln(k15 / k10) / 5 * (T - 15))``; the oxygen saturation follows the
van 't Hoff form scaled to the BSM1's 8 g O2/m3 at 15 degC (the conversion factor 8/10.5 *
0.9997743214); KLa grows by 2.4 % per degC. At 15 degC every value is the BSM1's.

Each law is written once, for a temperature that is a number (the steady states) or a CasADi
expression (the plant in time, whose reactors carry their temperature as a state).
"""
from __future__ import annotations

import dataclasses
import math
import types

import casadi as ca

from plant.units.asm1 import ASM1Parameters

AT_10_C = {"mu_H": 3.0, "b_H": 0.2, "mu_A": 0.3, "b_A": 0.03, "k_h": 2.5, "k_a": 0.04}
"""The 10 degC values of the temperature-sensitive ASM1 parameters [1/d; k_a m3/(g COD d)]."""
KLA_THETA = 1.024
"""KLa's temperature factor [-] per degC."""
SO_SAT_FACTOR = 8.0 / 10.5 * 0.9997743214
"""Scales the saturation formula to 8 g O2/m3 at 15 degC [-]."""
T_RANGE_C = (-5.0, 45.0)
"""The temperatures [deg C] the laws are used at."""


def _symbolic(T) -> bool:
    return isinstance(T, (ca.SX, ca.MX))


def rate_at(k15: float, k10: float, T_C):
    """A rate [its units] with the value ``k15`` at 15 degC and ``k10`` at 10 degC, at ``T_C`` [deg C]."""
    exp = ca.exp if _symbolic(T_C) else math.exp
    return k15 * exp(math.log(k15 / k10) / 5.0 * (T_C - 15.0))


def asm1_at(T_C, base: ASM1Parameters | None = None):
    """``base`` (its rates at 15 degC; default the BSM1's) moved to ``T_C`` [deg C]: an
    ``ASM1Parameters`` for a number, a namespace of the same fields for a CasADi expression."""
    base = ASM1Parameters() if base is None else base
    if not _symbolic(T_C) and not (math.isfinite(T_C) and T_RANGE_C[0] <= T_C <= T_RANGE_C[1]):
        raise ValueError(f"temperature must be within {T_RANGE_C[0]:g}..{T_RANGE_C[1]:g} deg C, got {T_C!r}")
    moved = {name: rate_at(getattr(base, name), k10, T_C) for name, k10 in AT_10_C.items()}
    if _symbolic(T_C):
        return types.SimpleNamespace(**{**{f.name: getattr(base, f.name) for f in dataclasses.fields(base)},
                                        **moved})
    return dataclasses.replace(base, **moved)


def S_O_sat_at(T_C):
    """The oxygen saturation concentration [g O2/m3] at ``T_C`` [deg C]."""
    exp, log = (ca.exp, ca.log) if _symbolic(T_C) else (math.exp, math.log)
    T = (T_C + 273.15) / 100.0
    return SO_SAT_FACTOR * 56.12 * 6791.5 * exp(-66.7354 + 87.4755 / T + 24.4526 * log(T))


def kla_factor(T_C):
    """KLa at ``T_C`` [deg C] over KLa at 15 degC [-]."""
    return KLA_THETA ** (T_C - 15.0)


__all__ = ["AT_10_C", "KLA_THETA", "SO_SAT_FACTOR", "T_RANGE_C", "rate_at", "asm1_at", "S_O_sat_at", "kla_factor"]
