"""The NMPC's settings (``NMPCSettings``): horizon, moves, collocation, bounds, objective weights,
forecast and state source, each with its unit; part of every stored run's key through the spec."""
from __future__ import annotations

from dataclasses import dataclass, field

from plant.instrumentation.operation import DO_SETPOINT_RANGE_G_M3

from ..estimator import EKFSettings

ESTIMATED_SIGNALS = ("tank5.S_NH", "tank5.S_NO", "tank5.S_O", "settler.layer1.S_NH", "settler.layer1.S_NO",
                     "settler.layer1.TSS")
"""States the operation cost depends on most (effluent N and solids, the aerated tank), whose estimates
an estimating NMPC reports per decision (``info['estimate.<name>']``)."""

FORECAST_MODES = ("perfect", "diurnal", "persistence")
STATE_SOURCES = ("oracle", "ekf")
"""Where the NMPC's start state comes from: the true plant state (an oracle) or the EKF of the
measured signals (``controllers.estimator``)."""


PLAN_PRICES = ("tariff", "flat")
"""What energy price an NMPC plans with (``NMPCSettings.plan_price``)."""
NMPC_HANDLES = ("DO3", "DO4", "DO5", "Q_a")
"""The handles the NMPC can plan (``NMPCSettings.handles``)."""
Q_A_SCALE_M3_D = 18446.0
"""The scale of a planned Q_a in the move penalty [m3/d]: the BSM1 mean dry inflow costs as 1 g/m3 of DO."""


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
        handles: What it plans and sets (``plant.instrumentation.handles``): the DO set-point of tank 5, and of
            tanks 3 and 4 (each tank's S_O held at its set-point in the prediction, its KLa what holds it), and Q_a
            (the nitrate loop then off); ``NMPC_HANDLES`` lists the allowed ones. Q_r and Q_w are never
            planned: the prediction holds the particulates over the horizon, so it would see their
            pumping cost but not their effect on the sludge inventory.
        q_a_min_m3_d: Lower bound of a planned Q_a [m3/d].
        q_a_max_m3_d: Upper bound of a planned Q_a [m3/d] (the BSM1 limit, 5 x the mean dry inflow).
        plan_price: What energy price it plans with: 'tariff' (the run's tariff, hour by hour, as a
            day-ahead price is known) or 'flat' (one price, the tariff's time-mean over the run: the same
            NMPC without the price information, evaluated on the same tariff; what the prices are worth to
            it is the difference).
    """

    horizon_d: float = 1.0
    move_d: float = 1 / 24
    decision_d: float = 1 / 96
    element_d: float = 1 / 24
    degree: int = 2
    setpoint_min_g_m3: float = DO_SETPOINT_RANGE_G_M3[0]
    setpoint_max_g_m3: float = DO_SETPOINT_RANGE_G_M3[1]
    kla_max_d: float = 360.0
    fine_smoothing_g_m3: float = 0.1
    slack_weight: float = 2.0
    move_penalty_EUR: float = 1.0
    max_cpu_s: float = 10.0
    forecast: str = "perfect"
    predict_nitrate_loop: bool = False
    state_source: str = "oracle"
    ekf: EKFSettings = EKFSettings()
    handles: tuple = field(default=("DO5",), metadata={"store_key": "unless_default"})
    q_a_min_m3_d: float = field(default=0.0, metadata={"store_key": "unless_default"})
    q_a_max_m3_d: float = field(default=92230.0, metadata={"store_key": "unless_default"})
    plan_price: str = field(default="tariff", metadata={"store_key": "unless_default"})

    def __post_init__(self):
        handles = tuple(h for h in NMPC_HANDLES if h in tuple(self.handles)) if isinstance(
            self.handles, (tuple, list)) else ()
        if "DO5" not in handles or len(handles) != len(set(self.handles)):
            raise ValueError(f"NMPCSettings.handles must be some of {', '.join(NMPC_HANDLES)} holding DO5, got "
                             f"{self.handles!r}")
        object.__setattr__(self, "handles", handles)
        if not 0 <= self.q_a_min_m3_d < self.q_a_max_m3_d:
            raise ValueError(f"NMPCSettings: need 0 <= q_a_min_m3_d < q_a_max_m3_d, got {self.q_a_min_m3_d}, "
                             f"{self.q_a_max_m3_d}")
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
            ("plan_price", self.plan_price in PLAN_PRICES, f"one of {PLAN_PRICES}"),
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
    def do_tanks(self) -> tuple:
        """The tanks whose DO set-points it plans."""
        return tuple(int(h[2:]) for h in self.handles if h.startswith("DO"))

    @property
    def plans_q_a(self) -> bool:
        return "Q_a" in self.handles

    @property
    def decision_cost_plant_steps(self) -> float:
        """Rough cost of one decision in plant steps (500 for a 24-h horizon of 1-h elements of degree 2,
        growing with the elements and the degree), for a progress bar's ETA only."""
        return 500.0 * (self.n_elements / 24) * (self.degree / 2)


__all__ = ["NMPCSettings", "NMPC_HANDLES", "Q_A_SCALE_M3_D", "FORECAST_MODES", "STATE_SOURCES", "ESTIMATED_SIGNALS"]
