"""The BSM1 local PI loops (DO in the aerated tanks by KLa, nitrate in tank 2 by Q_a): the plant's
regulatory layer, embedded in the integrated system; and the optional ammonium cascade of tank 5
(ammonia-based aeration control, ABAC), which sets the tank-5 DO set-point.

The loops are continuous PI controllers with back-calculation anti-windup, as in the official BSM1
(reginit.m): they are embedded in the integrated plant system, so they act at the plant's time
scale while supervisory controllers change their set-points once per decision interval.

    e = setpoint - measurement
    u_raw = offset + K e + I,   u = clip(u_raw, u_min, u_max)
    dI/dt = K / Ti * e + (u - u_raw) / Tt

Choices for the ammonium cascade (``AmmoniaCascade``) left open by the ABAC literature, made here:
- it is a local loop like the others (a continuous PI inside the integrated system, read through the
  tank-5 NH4 sensor where the plant has a non-ideal one), not a supervisory decision every 15 min;
- it is reverse acting: e = S_NH,5 (measured) - NH4 set-point, so a positive K raises the DO
  set-point when the ammonium is above its set-point; its output range is the DO set-point range
  (default 0.5 to 3 g O2/m3) and it has the same back-calculation anti-windup (``pi_law``);
- the feedforward is static and additive inside the saturation:
  u_raw += ff_gain_g_m3 * (Q_in * S_NH,in / reference load - 1), with Q_in and S_NH,in read
  through the influent flow and NH4 sensors where the plant has non-ideal ones; a positive gain
  raises the DO set-point when the influent ammonium load is above the reference load.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from plant.infrastructure.checks import check_fields


@dataclass(frozen=True)
class PIParameters:
    """One PI loop with anti-windup.

    Attributes:
        K: Proportional gain [manipulated-variable units per measured units, e.g. (1/d)/(g O2/m3)].
        Ti_d: Integral time [d].
        Tt_d: Anti-windup tracking time [d].
        offset: Bias of the manipulated variable [its units].
        u_min: Lower end of the actuator range [manipulated units].
        u_max: Upper end of the actuator range [manipulated units].
    """

    K: float
    Ti_d: float
    Tt_d: float
    offset: float
    u_min: float
    u_max: float

    def __post_init__(self):
        check_fields(self, positive=("K", "Ti_d", "Tt_d"))
        if not self.u_max > self.u_min:
            raise ValueError(f"PIParameters.u_max ({self.u_max}) must be > u_min ({self.u_min})")


def bsm1_do_pi() -> PIParameters:
    """BSM1 reference DO loop: KLa [1/d] from S_O [g O2/m3] (K 25, Ti 0.002 d, Tt 0.001 d)."""
    return PIParameters(K=25.0, Ti_d=0.002, Tt_d=0.001, offset=144.0, u_min=0.0, u_max=360.0)


def bsm1_nitrate_pi() -> PIParameters:
    """BSM1 reference nitrate loop: Q_a [m3/d] from S_NO,2 [g N/m3] (K 10000, Ti 0.025 d, Tt 0.015 d)."""
    return PIParameters(K=10000.0, Ti_d=0.025, Tt_d=0.015, offset=18500.0, u_min=0.0, u_max=92230.0)


@dataclass(frozen=True)
class AmmoniaCascade:
    """The tank-5 ammonium loop (ABAC): a PI from the NH4 error [g N/m3] of tank 5 to the DO set-point
    [g O2/m3] of its tanks (tank 5, or all three aerated tanks as plants run it: one set-point for the
    aeration grid), cascaded on their DO loops, with an optional static feedforward of the influent load.

    Attributes:
        pi: Its PI (K [(g O2/m3)/(g N/m3)], Ti_d, Tt_d [d], offset, u_min, u_max [g O2/m3]); reverse acting
            (e = measured NH4 - set-point, see the module docstring); u_min, u_max within [0, 8] g O2/m3.
        ff_gain_g_m3: DO set-point [g O2/m3] added per unit of relative influent NH4 load above the
            reference, where an ``Operation`` switches the feedforward on.
        ff_reference_load_kg_d: The reference influent ammonium load Q_in * S_NH,in [kg N/d].
        tanks: The aerated tanks whose DO set-point the cascade sets (their DO loops on): (5,) or a
            subset of (3, 4, 5) holding 5.
    """

    pi: PIParameters
    ff_gain_g_m3: float = 0.0
    ff_reference_load_kg_d: float = 1.0
    tanks: tuple = field(default=(5,), metadata={"store_key": "unless_default"})

    def __post_init__(self):
        if not isinstance(self.pi, PIParameters):
            raise ValueError(f"AmmoniaCascade.pi must be PIParameters, got {type(self.pi).__name__}")
        if not (0.0 <= self.pi.u_min and self.pi.u_max <= 8.0):
            raise ValueError(f"AmmoniaCascade.pi: the DO set-point range [{self.pi.u_min}, {self.pi.u_max}] "
                             "g O2/m3 must lie within [0, 8] g O2/m3")
        check_fields(self, positive=("ff_reference_load_kg_d",))
        g = self.ff_gain_g_m3
        if not (isinstance(g, (int, float)) and np.isfinite(g)):
            raise ValueError(f"AmmoniaCascade.ff_gain_g_m3 must be a finite number (g O2/m3), got {g!r}")
        tanks = tuple(sorted(set(self.tanks))) if isinstance(self.tanks, (tuple, list)) else ()
        if 5 not in tanks or not set(tanks) <= {3, 4, 5}:
            raise ValueError(f"AmmoniaCascade.tanks must be aerated tanks among 3, 4, 5 holding tank 5 (whose NH4 it "
                             f"reads), got {self.tanks!r}")
        object.__setattr__(self, "tanks", tanks)

    def feedforward(self, q_in_m3_d, s_nh_in_g_m3):
        """The feedforward term [g O2/m3] for influent flow [m3/d] and NH4 [g N/m3] (symbolic or numeric)."""
        return self.ff_gain_g_m3 * (q_in_m3_d * s_nh_in_g_m3 / (1000.0 * self.ff_reference_load_kg_d) - 1.0)


@dataclass(frozen=True)
class LocalLoops:
    """Tunings of the plant's local loops.

    Attributes:
        do_tank3: The DO loop of tank 3 (KLa3 [1/d] from S_O,3 [g O2/m3]).
        do_tank4: The DO loop of tank 4.
        do_tank5: The DO loop of tank 5.
        nitrate_tank2: The nitrate loop of tank 2 (Q_a [m3/d] from S_NO,2 [g N/m3]).
        nh4_tank5: The ammonium cascade setting the tank-5 DO set-point (``AmmoniaCascade``), or None for
            a plant without one (its integral is then no state of the system).
    """

    do_tank3: PIParameters = field(default_factory=bsm1_do_pi)
    do_tank4: PIParameters = field(default_factory=bsm1_do_pi)
    do_tank5: PIParameters = field(default_factory=bsm1_do_pi)
    nitrate_tank2: PIParameters = field(default_factory=bsm1_nitrate_pi)

    nh4_tank5: AmmoniaCascade | None = None

    def __post_init__(self):
        if self.nh4_tank5 is not None and not isinstance(self.nh4_tank5, AmmoniaCascade):
            raise ValueError(f"LocalLoops.nh4_tank5 must be None (no ammonium cascade) or an AmmoniaCascade, "
                             f"got {type(self.nh4_tank5).__name__}")

    @property
    def do_loops(self) -> tuple:
        return (self.do_tank3, self.do_tank4, self.do_tank5)


def pi_law(setpoint, measurement, integral, p: PIParameters, feedforward=None):
    """The PI law, symbolic (CasADi) or numeric (floats, numpy arrays): returns (u [saturated], dI/dt).

    The one place the BSM1 PI formula is written; the plant system, the NMPC's prediction model and
    the DO-loop analysis all call it. ``feedforward`` (manipulated units), if given, is added to the
    unsaturated output, so the saturation and the anti-windup see it.
    """
    e = setpoint - measurement
    u_raw = p.offset + p.K * e + integral
    if feedforward is not None:
        u_raw = u_raw + feedforward
    if isinstance(u_raw, (ca.SX, ca.MX, ca.DM)):
        u = ca.fmin(p.u_max, ca.fmax(p.u_min, u_raw))
    else:
        u = np.clip(u_raw, p.u_min, p.u_max)
    d_integral = p.K / p.Ti_d * e + (u - u_raw) / p.Tt_d
    return u, d_integral
