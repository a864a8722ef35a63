"""The NMPC's settings (``NMPCSettings``): horizon, moves, collocation, bounds, objective weights,
forecast and state source, each with its unit; part of every stored run's key through the spec."""
from __future__ import annotations

from dataclasses import dataclass

from ..estimator import EKFSettings

ESTIMATED_SIGNALS = ("tank5.S_NH", "tank5.S_NO", "tank5.S_O", "settler.layer1.S_NH", "settler.layer1.S_NO",
                     "settler.layer1.TSS")
"""States the operation cost depends on most (effluent N and solids, the aerated tank), whose estimates
an estimating NMPC reports per decision (``info['estimate.<name>']``)."""

FORECAST_MODES = ("perfect", "diurnal", "persistence")
STATE_SOURCES = ("oracle", "ekf")
"""Where the NMPC's start state comes from: the true plant state (an oracle) or the EKF of the
measured signals (``controllers.estimator``)."""


@dataclass(frozen=True)
class NMPCSettings:
    """The economic NMPC.

    Attributes:
        horizon_d: Prediction horizon [d].
        move_d: Set-point move length (blocking) [d].
        decision_d: Interval between decisions [d].
        element_d: Collocation element length, a divisor of ``move_d`` [d].
        degree: Radau collocation degree [-].
        setpoint_min_g_m3: Lower DO set-point bound [g O2/m3].
        setpoint_max_g_m3: Upper DO set-point bound [g O2/m3].
        kla_max_d: KLa5 actuator limit [1/d].
        fine_smoothing_g_m3: Width of the smoothed fine [g/m3].
        slack_weight: Soft-constraint weight relative to the above-limit fine slope [-].
        move_penalty_EUR: Cost per (g/m3)^2 of set-point change between moves [EUR].
        max_cpu_s: Solver time limit per decision (then the fallback) [s].
        forecast: 'perfect', 'diurnal' or 'persistence'.
        predict_nitrate_loop: Model Q_a by the plant's nitrate PI loop instead of holding it (measured on
            four 24-h rain-week plans: no better cost prediction, so off by default).
        state_source: 'oracle' (the true plant state) or 'ekf' (an extended Kalman filter of the plant's
            measured signals).
        ekf: The filter's tuning (``controllers.estimator.EKFSettings``; used with state_source='ekf').
    """

    horizon_d: float = 1.0
    move_d: float = 1 / 24
    decision_d: float = 1 / 96
    element_d: float = 1 / 24
    degree: int = 2
    setpoint_min_g_m3: float = 0.5
    setpoint_max_g_m3: float = 3.0
    kla_max_d: float = 360.0
    fine_smoothing_g_m3: float = 0.1
    slack_weight: float = 2.0
    move_penalty_EUR: float = 1.0
    max_cpu_s: float = 10.0
    forecast: str = "perfect"
    predict_nitrate_loop: bool = False
    state_source: str = "oracle"
    ekf: EKFSettings = EKFSettings()

    def __post_init__(self):
        if isinstance(self.ekf, dict):  # from JSON / the registry
            object.__setattr__(self, "ekf", EKFSettings(**self.ekf))
        if not isinstance(self.ekf, EKFSettings):
            raise ValueError(f"NMPCSettings.ekf must be EKFSettings (or a dict of its fields), got {self.ekf!r}")
        checks = [
            ("decision_d", self.decision_d > 0, "> 0 d"),
            ("move_d", self.move_d >= self.decision_d - 1e-12, "at least one decision interval"),
            ("element_d", 0 < self.element_d <= self.move_d + 1e-12, "> 0 and at most move_d"),
            ("horizon_d", self.horizon_d >= self.move_d - 1e-12, "at least one move (move_d)"),
            ("degree", self.degree in (1, 2, 3, 4, 5), "a collocation degree 1..5"),
            ("setpoint_min_g_m3", 0 < self.setpoint_min_g_m3 < self.setpoint_max_g_m3 <= 8,
             "0 < setpoint_min < setpoint_max <= 8 g/m3"),
            ("kla_max_d", self.kla_max_d > 0, "> 0 1/d"),
            ("fine_smoothing_g_m3", self.fine_smoothing_g_m3 > 0, "> 0 g/m3"),
            ("slack_weight", self.slack_weight >= 1, ">= 1 (at least the above-limit slope)"),
            ("move_penalty_EUR", self.move_penalty_EUR >= 0, ">= 0 EUR"),
            ("max_cpu_s", self.max_cpu_s > 0, "> 0 s"),
            ("forecast", self.forecast in FORECAST_MODES, f"one of {FORECAST_MODES}"),
            ("state_source", self.state_source in STATE_SOURCES, f"one of {STATE_SOURCES}"),
        ]
        for name, ok, expected in checks:
            if not ok:
                raise ValueError(f"NMPCSettings.{name} must be {expected}, got {getattr(self, name)!r}")
        for name in ("horizon_d", "move_d"):
            ratio = getattr(self, name) / self.element_d
            if abs(ratio - round(ratio)) > 1e-6:
                raise ValueError(f"NMPCSettings.{name} must be a whole number of elements "
                                 f"({self.element_d} d), got {getattr(self, name)}")

    @property
    def n_elements(self) -> int:
        return int(round(self.horizon_d / self.element_d))

    @property
    def elements_per_move(self) -> int:
        return int(round(self.move_d / self.element_d))

    @property
    def n_moves(self) -> int:
        return -(-self.n_elements // self.elements_per_move)

    @property
    def decision_cost_plant_steps(self) -> float:
        """Rough cost of one decision in plant steps (500 for a 24-h horizon of 1-h elements of degree 2,
        growing with the elements and the degree), for a progress bar's ETA only."""
        return 500.0 * (self.n_elements / 24) * (self.degree / 2)


__all__ = ["NMPCSettings", "FORECAST_MODES", "STATE_SOURCES", "ESTIMATED_SIGNALS"]
