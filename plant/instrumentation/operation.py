"""What the plant's local loops do over one decision interval (``Operation``), and the numeric
operation vector the integrated system takes (``OPERATION_SLOTS``, indexed with ``OP``).

A loop that is off leaves its manipulated variable at the manual value of the ``Operation``; where
the ammonium cascade is on, its output replaces the tank-5 DO set-point.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

DO_TANKS = (3, 4, 5)
"""The aerated tanks with a DO loop."""
DO_SETPOINT_RANGE_G_M3 = (0.5, 3.0)
"""The range [g O2/m3] within which the supervisory controllers move a DO set-point (ABAC, the economic
NMPC, the continuous deep-RL agents): low enough to save aeration, high enough to nitrify."""

OPERATION_SLOTS = (
    *(f"KLa{k}_manual_d" for k in range(1, 6)),           # manual KLa [1/d] where a DO loop is off
    "Q_a_manual_m3_d", "Q_r_m3_d", "Q_w_m3_d",             # flows [m3/d]
    *(f"DO{t}_setpoint_g_m3" for t in DO_TANKS),          # DO set-points [g O2/m3]
    "NO2_setpoint_g_m3",                                   # nitrate set-point of tank 2 [g N/m3]
    *(f"DO{t}_loop_on" for t in DO_TANKS), "NO2_loop_on",  # 1 = loop on, 0 = manual
    "NH5_setpoint_g_m3", "NH5_loop_on", "NH5_feedforward_on",  # the ammonium cascade of tank 5 [g N/m3], 1 = on
)
"""Named slots of the numeric operation vector (``Operation.vector()``); index with ``OP``."""
OP = {name: i for i, name in enumerate(OPERATION_SLOTS)}
N_OPERATION = len(OPERATION_SLOTS)


@dataclass(frozen=True)
class Operation:
    """What the plant's local loops do during one decision interval.

    Attributes:
        KLa_d: Manual KLa of tanks 1-5 [1/d], used where that tank's DO loop is off.
        Q_a_m3_d: Manual internal recycle [m3/d], used where the nitrate loop is off.
        Q_r_m3_d: Return sludge flow [m3/d].
        Q_w_m3_d: Waste sludge flow [m3/d].
        DO_setpoints_g_m3: DO set-points of tanks 3, 4, 5 [g O2/m3]; None switches that loop off.
        NO_setpoint_g_m3: Nitrate set-point of tank 2 [g N/m3]; None switches the loop off.
        NH_setpoint_g_m3: Ammonium set-point of tank 5 [g N/m3] of the ammonium cascade, whose output then
            replaces the tank-5 DO set-point (the tank-5 DO loop must be on; the plant must have the
            cascade, ``LocalLoops.nh4_tank5``); None switches the cascade off.
        NH_feedforward: True adds the cascade's influent-load feedforward (needs NH_setpoint_g_m3).
    """

    KLa_d: tuple = (0.0, 0.0, 240.0, 240.0, 84.0)
    Q_a_m3_d: float = 55338.0
    Q_r_m3_d: float = 18446.0
    Q_w_m3_d: float = 385.0
    DO_setpoints_g_m3: tuple = (None, None, None)
    NO_setpoint_g_m3: float | None = None
    NH_setpoint_g_m3: float | None = None
    NH_feedforward: bool = False

    def __post_init__(self):
        if len(self.KLa_d) != 5 or any(not (0 <= float(k) < np.inf) for k in self.KLa_d):
            raise ValueError(f"Operation.KLa_d must be 5 finite values >= 0 1/d, got {self.KLa_d!r}")
        for name in ("Q_a_m3_d", "Q_r_m3_d", "Q_w_m3_d"):
            if not 0 <= float(getattr(self, name)) < np.inf:
                raise ValueError(f"Operation.{name} must be a finite flow >= 0 m3/d, got {getattr(self, name)!r}")
        if len(self.DO_setpoints_g_m3) != 3:
            raise ValueError("Operation.DO_setpoints_g_m3 must have 3 entries (tanks 3, 4, 5), "
                             f"got {self.DO_setpoints_g_m3!r}")
        for sp in self.DO_setpoints_g_m3:
            if sp is not None and not (0 <= float(sp) <= 8):
                raise ValueError(f"Operation.DO_setpoints_g_m3 entries must be None or in "
                                 f"[0, 8] g O2/m3, got {sp!r}")
        if self.NO_setpoint_g_m3 is not None and not 0 <= float(self.NO_setpoint_g_m3) < np.inf:
            raise ValueError(f"Operation.NO_setpoint_g_m3 must be None or finite and >= 0 g N/m3, "
                             f"got {self.NO_setpoint_g_m3!r}")
        nh = self.NH_setpoint_g_m3
        if nh is not None:
            if not (isinstance(nh, (int, float)) and 0 <= float(nh) <= 20):
                raise ValueError(f"Operation.NH_setpoint_g_m3 must be None or in [0, 20] g N/m3, got {nh!r}")
            if self.DO_setpoints_g_m3[2] is None:
                raise ValueError("Operation.NH_setpoint_g_m3: the ammonium cascade sets the tank-5 DO set-point, "
                                 "so the tank-5 DO loop must be on (DO_setpoints_g_m3[2] not None)")
        if not isinstance(self.NH_feedforward, bool):
            raise ValueError(f"Operation.NH_feedforward must be True or False, got {self.NH_feedforward!r}")
        if self.NH_feedforward and nh is None:
            raise ValueError("Operation.NH_feedforward=True needs the ammonium cascade on (NH_setpoint_g_m3)")

    def with_do_setpoint(self, setpoint_g_m3: float, tank: int = 5) -> Operation:
        """A copy with the DO loop of ``tank`` (3, 4 or 5) on at ``setpoint_g_m3``."""
        sps = list(self.DO_setpoints_g_m3)
        sps[DO_TANKS.index(tank)] = float(setpoint_g_m3)
        return dataclasses.replace(self, DO_setpoints_g_m3=tuple(sps))

    def vector(self) -> np.ndarray:
        """The numeric operation vector the integrated system takes (slots ``OPERATION_SLOTS``)."""
        do_on = [0.0 if sp is None else 1.0 for sp in self.DO_setpoints_g_m3]
        do_sp = [0.0 if sp is None else float(sp) for sp in self.DO_setpoints_g_m3]
        no_on = 0.0 if self.NO_setpoint_g_m3 is None else 1.0
        no_sp = 0.0 if self.NO_setpoint_g_m3 is None else float(self.NO_setpoint_g_m3)
        nh_on = 0.0 if self.NH_setpoint_g_m3 is None else 1.0
        nh_sp = 0.0 if self.NH_setpoint_g_m3 is None else float(self.NH_setpoint_g_m3)
        v = np.array([*map(float, self.KLa_d), float(self.Q_a_m3_d), float(self.Q_r_m3_d),
                      float(self.Q_w_m3_d), *do_sp, no_sp, *do_on, no_on, nh_sp, nh_on, float(self.NH_feedforward)])
        assert v.size == N_OPERATION  # the order above is the order of OPERATION_SLOTS
        return v


OPEN_LOOP = Operation()
"""BSM1 open loop: Q_a = 55338 m3/d, KLa = 0, 0, 240, 240, 84 1/d."""

DEFAULT_CLOSED_LOOP = Operation(DO_setpoints_g_m3=(None, None, 2.0), NO_setpoint_g_m3=1.0)
"""BSM1 default control: DO of tank 5 at 2 g/m3 by KLa5, S_NO of tank 2 at 1 g N/m3 by Q_a."""


__all__ = ["Operation", "OPEN_LOOP", "DEFAULT_CLOSED_LOOP", "OPERATION_SLOTS", "OP", "N_OPERATION", "DO_TANKS"]
