"""The BSM1 local PI loops (DO in the aerated tanks by KLa, nitrate in tank 2 by Q_a): the plant's
regulatory layer, embedded in the integrated system.

The loops are continuous PI controllers with back-calculation anti-windup, as in the official BSM1
(reginit.m): they are embedded in the integrated plant system, so they act at the plant's time
scale while supervisory controllers change their set-points once per decision interval.

    e = setpoint - measurement
    u_raw = offset + K e + I,   u = clip(u_raw, u_min, u_max)
    dI/dt = K / Ti * e + (u - u_raw) / Tt
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .parameters import _check_fields


@dataclass(frozen=True)
class PIParameters:
    """One PI loop with anti-windup.

    K: proportional gain, manipulated-variable units per measured units (e.g. (1/d)/(g O2/m3)).
    Ti_d: integral time, d.  Tt_d: anti-windup tracking time, d.  offset: bias of the
    manipulated variable (its units).  u_min, u_max: actuator range (manipulated units).
    """

    K: float
    Ti_d: float
    Tt_d: float
    offset: float
    u_min: float
    u_max: float

    def __post_init__(self):
        _check_fields(self, positive=("K", "Ti_d", "Tt_d"))
        if not self.u_max > self.u_min:
            raise ValueError(f"PIParameters.u_max ({self.u_max}) must be > u_min ({self.u_min})")


def bsm1_do_pi() -> PIParameters:
    """BSM1 reference DO loop: KLa [1/d] from S_O [g O2/m3] (K 25, Ti 0.002 d, Tt 0.001 d)."""
    return PIParameters(K=25.0, Ti_d=0.002, Tt_d=0.001, offset=144.0, u_min=0.0, u_max=360.0)


def bsm1_nitrate_pi() -> PIParameters:
    """BSM1 reference nitrate loop: Q_a [m3/d] from S_NO,2 [g N/m3] (K 10000, Ti 0.025 d, Tt 0.015 d)."""
    return PIParameters(K=10000.0, Ti_d=0.025, Tt_d=0.015, offset=18500.0, u_min=0.0, u_max=92230.0)


@dataclass(frozen=True)
class LocalLoops:
    """Tunings of the plant's local loops: DO in tanks 3, 4, 5 and nitrate in tank 2."""

    do_tank3: PIParameters = field(default_factory=bsm1_do_pi)
    do_tank4: PIParameters = field(default_factory=bsm1_do_pi)
    do_tank5: PIParameters = field(default_factory=bsm1_do_pi)
    nitrate_tank2: PIParameters = field(default_factory=bsm1_nitrate_pi)

    @property
    def do_loops(self) -> tuple:
        return (self.do_tank3, self.do_tank4, self.do_tank5)


def pi_law(setpoint, measurement, integral, p: PIParameters):
    """The PI law, symbolic (CasADi) or numeric (floats, numpy arrays): returns (u [saturated], dI/dt).

    The one place the BSM1 PI formula is written; the plant system, the NMPC's prediction model and
    the DO-loop analysis all call it.
    """
    e = setpoint - measurement
    u_raw = p.offset + p.K * e + integral
    if isinstance(u_raw, (ca.SX, ca.MX, ca.DM)):
        u = ca.fmin(p.u_max, ca.fmax(p.u_min, u_raw))
    else:
        u = np.clip(u_raw, p.u_min, p.u_max)
    d_integral = p.K / p.Ti_d * e + (u - u_raw) / p.Tt_d
    return u, d_integral
