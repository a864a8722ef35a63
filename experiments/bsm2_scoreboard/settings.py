"""The BSM2 scoreboard's settings: its rows (a plant's control: open loop, the ring test's closed loop,
the ammonium cascade with and without feedforward) and the protocol they share.

The protocol (the ring test's closed-loop one): 609 days of the dynamic influent from a steady state on
the constant influent, evaluated over days 245-609 on 15-min samples, ideal sensors (the CL-IDEAL
sheet's loop). The default row is the CL-IDEAL sheet's set-up, compared with its published indices.

Choices made here:
- every closed-loop row starts from the default closed loop's steady state (the ABAC rows with their
  cascade started bumpless at its DO set-point), as the BSM1 scoreboard starts every row from the
  default's; the open loop starts from its own, as the OL sheet does; the 245 days before the
  evaluation leave the start behind;
- the cascade is tuned on BSM2 (``tuning.tune_bsm2_cascade``) and acts on the whole aeration grid (tank
  4's DO set-point, KLa3 = KLa4, KLa5 = KLa4 / 2); its NH4 set-point is an option (default
  ``plant.bsm2.control.BSM2Control``'s), as ABAC's is on BSM1;
- rows with the sensor, actuator and noise models (the CL sheet's), the operator, the NMPC, a user's
  controller and a trained policy are not offered yet: they need the controller interface on BSM2.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from plant.bsm2.control import CL_IDEAL
from plant.instrumentation.loops import AmmoniaCascade

from ..core.paths import DATA
from ..setups.bsm2 import ClosedLoopSettings, OpenLoopSettings

STORE = DATA / "bsm2_scoreboard" / "store"
ROWS = ("open_loop", "default", "abac", "abac_ff")
"""The rows, by name."""
LABELS = {"open_loop": "open loop (OL sheet)", "default": "default closed loop (CL-IDEAL)",
          "abac": "ABAC, tanks 3-5", "abac_ff": "ABAC + FF, tanks 3-5"}
PUBLISHED = {"open_loop": "bsm2_ol_1_year.csv", "default": "bsm2_cl_ideal_1_year.csv"}
"""The sheet each row is the published case of."""


@dataclass(frozen=True)
class BSM2ScoreboardSettings:
    """The BSM2 scoreboard.

    Attributes:
        rows: Names from ``ROWS``.
        days: Simulated days [d] (609: the protocol).
        t_start_d: Start of the evaluation [d] (245: the protocol).
        nh4_setpoint_g_m3: The ABAC rows' tank-5 NH4 set-point [g N/m3].
        cascade: The ABAC rows' cascade (``tuning.tune_bsm2_cascade``; its feedforward gain is the ABAC + FF
            row's, 0 in the ABAC row); None without ABAC rows.
    """

    rows: tuple = ROWS
    days: float = 609.0
    t_start_d: float = 245.0
    nh4_setpoint_g_m3: float = CL_IDEAL.nh4_setpoint_g_m3
    cascade: AmmoniaCascade | None = None

    def __post_init__(self):
        bad = [r for r in self.rows if r not in ROWS]
        if bad or not self.rows:
            raise ValueError(f"--rows: unknown row(s) {bad or list(self.rows)}; expected some of {', '.join(ROWS)}")
        if any(r.startswith("abac") for r in self.rows) and self.cascade is None:
            raise ValueError("BSM2ScoreboardSettings.cascade: the ABAC rows need the tuned cascade "
                             "(experiments.bsm2_scoreboard.tuning.tune_bsm2_cascade)")
        OpenLoopSettings(days=self.days, t_start_d=self.t_start_d)  # the same checks
        if not 0 < self.nh4_setpoint_g_m3 <= 20:
            raise ValueError(f"--nh4-setpoint: expected (0, 20] g N/m3, got {self.nh4_setpoint_g_m3!r}")

    def run(self, row: str):
        """The stored run's settings of ``row``."""
        if row == "open_loop":
            return OpenLoopSettings(days=self.days, t_start_d=self.t_start_d)
        control = CL_IDEAL
        if row.startswith("abac"):
            cascade = self.cascade if row == "abac_ff" else dataclasses.replace(self.cascade, ff_gain_g_m3=0.0)
            control = dataclasses.replace(CL_IDEAL, cascade=cascade, nh4_setpoint_g_m3=self.nh4_setpoint_g_m3)
        return ClosedLoopSettings(control=control, days=self.days, t_start_d=self.t_start_d)


__all__ = ["BSM2ScoreboardSettings", "ROWS", "LABELS", "PUBLISHED", "STORE"]
