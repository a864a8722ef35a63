"""BSM1 parameters as frozen dataclasses (values from the BSM1 description, Alex et al. 2008).

Variants are made with ``dataclasses.replace``; every constructor validates its fields and names
the offending one in the error.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field


def check_fields(obj, *, positive=(), nonnegative=(), fraction=()):
    """Raise ValueError naming the first field of ``obj`` outside its allowed range."""
    cls = type(obj).__name__
    for name in positive:
        v = getattr(obj, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{cls}.{name} must be a finite number > 0, got {v!r}")
    for name in nonnegative:
        v = getattr(obj, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise ValueError(f"{cls}.{name} must be a finite number >= 0, got {v!r}")
    for name in fraction:
        v = getattr(obj, name)
        if not (isinstance(v, (int, float)) and 0 <= v <= 1):
            raise ValueError(f"{cls}.{name} must be a number in [0, 1], got {v!r}")


@dataclass(frozen=True)
class ASM1Parameters:
    """ASM1 stoichiometric and kinetic parameters at 15 degC (BSM1 description, Tables 2-3).

    Attributes:
        Y_A: Autotrophic yield [g COD/g N].
        Y_H: Heterotrophic yield [g COD/g COD].
        f_P: Fraction of biomass to particulate products [-].
        i_XB: Nitrogen in biomass [g N/g COD].
        i_XP: Nitrogen in particulate products [g N/g COD].
        mu_H: Maximum heterotrophic growth rate [1/d].
        K_S: Half-saturation of readily biodegradable substrate [g COD/m3].
        K_OH: Oxygen half-saturation of the heterotrophs [g O2/m3].
        K_NO: Nitrate half-saturation [g N/m3].
        b_H: Heterotrophic decay [1/d].
        eta_g: Anoxic growth correction [-].
        eta_h: Anoxic hydrolysis correction [-].
        k_h: Maximum hydrolysis rate [g COD/(g COD d)].
        K_X: Hydrolysis half-saturation [g COD/g COD].
        mu_A: Maximum autotrophic growth rate [1/d].
        K_NH: Ammonium half-saturation of the autotrophs [g N/m3].
        b_A: Autotrophic decay [1/d].
        K_OA: Oxygen half-saturation of the autotrophs [g O2/m3].
        k_a: Ammonification rate [m3/(g COD d)].
    """

    Y_A: float = 0.24
    Y_H: float = 0.67
    f_P: float = 0.08
    i_XB: float = 0.08
    i_XP: float = 0.06
    mu_H: float = 4.0
    K_S: float = 10.0
    K_OH: float = 0.2
    K_NO: float = 0.5
    b_H: float = 0.3
    eta_g: float = 0.8
    eta_h: float = 0.8
    k_h: float = 3.0
    K_X: float = 0.1
    mu_A: float = 0.5
    K_NH: float = 1.0
    b_A: float = 0.05
    K_OA: float = 0.4
    k_a: float = 0.05

    def __post_init__(self):
        check_fields(
            self,
            positive=("Y_A", "Y_H", "mu_H", "K_S", "K_OH", "K_NO", "k_h", "K_X", "mu_A",
                      "K_NH", "K_OA"),
            nonnegative=("i_XB", "i_XP", "b_H", "b_A", "k_a"),
            fraction=("f_P", "eta_g", "eta_h"),
        )
        if self.Y_H >= 1:
            raise ValueError(f"ASM1Parameters.Y_H must be < 1 g COD/g COD, got {self.Y_H!r}")


@dataclass(frozen=True)
class SettlerParameters:
    """Takacs double-exponential secondary settler (BSM1 description, Table 4).

    Attributes:
        v0_max: Maximum practical settling velocity [m/d].
        v0: Maximum Vesilind settling velocity [m/d].
        r_h: Hindered-zone parameter [m3/g SS].
        r_p: Flocculant-zone parameter [m3/g SS].
        f_ns: Non-settleable fraction [-].
        X_t: Threshold concentration [g SS/m3].
        area_m2: Surface area [m2].
        height_m: Depth [m].
        n_layers: Number of layers [-].
        feed_layer: Feed layer counted from the bottom (1 = bottom) [-].
    """

    v0_max: float = 250.0
    v0: float = 474.0
    r_h: float = 0.000576
    r_p: float = 0.00286
    f_ns: float = 0.00228
    X_t: float = 3000.0
    area_m2: float = 1500.0
    height_m: float = 4.0
    n_layers: int = 10
    feed_layer: int = 6

    def __post_init__(self):
        check_fields(self, positive=("v0_max", "v0", "r_h", "r_p", "X_t", "area_m2", "height_m"),
                      fraction=("f_ns",))
        if not (isinstance(self.n_layers, int) and self.n_layers >= 3):
            raise ValueError(f"SettlerParameters.n_layers must be an integer >= 3, got {self.n_layers!r}")
        if not (isinstance(self.feed_layer, int) and 2 <= self.feed_layer <= self.n_layers - 1):
            raise ValueError(
                f"SettlerParameters.feed_layer must be an integer in [2, n_layers-1] "
                f"(counted from the bottom), got {self.feed_layer!r}")

    @property
    def layer_height_m(self) -> float:
        """Height of one layer, m."""
        return self.height_m / self.n_layers

    @property
    def feed_index_top(self) -> int:
        """0-based index of the feed layer counted from the top (index 0 = top layer)."""
        return self.n_layers - self.feed_layer


@dataclass(frozen=True)
class ActuatorLimits:
    """Physical limits of the actuators a controller may command (BSM1 description, section 4); an
    operation outside them is refused where a controller returns it.

    Attributes:
        KLa_max_d: Aeration of all five tanks [1/d].
        Q_a_max_m3_d: Internal recycle [m3/d] (5 x the average dry influent flow 18446 m3/d).
        Q_r_max_m3_d: Return sludge [m3/d] (2 x).
        Q_w_max_m3_d: Waste sludge [m3/d] (0.1 x).
        DO_setpoint_max_g_m3: Tank DO set-points [g O2/m3] (the saturation concentration).
        NO_setpoint_max_g_m3: The tank-2 nitrate set-point [g N/m3] (its sensor's upper range).
    """

    KLa_max_d: float = 360.0
    Q_a_max_m3_d: float = 92230.0
    Q_r_max_m3_d: float = 36892.0
    Q_w_max_m3_d: float = 1844.6
    DO_setpoint_max_g_m3: float = 8.0
    NO_setpoint_max_g_m3: float = 20.0

    def __post_init__(self):
        check_fields(self, positive=("KLa_max_d", "Q_a_max_m3_d", "Q_r_max_m3_d", "Q_w_max_m3_d",
                                      "DO_setpoint_max_g_m3", "NO_setpoint_max_g_m3"))

    def violations(self, operation) -> list[str]:
        """What of ``operation`` (a ``plant.operation.Operation``) is outside these limits, one phrase each."""
        out = []
        for k, v in enumerate(operation.KLa_d, start=1):
            if not 0 <= float(v) <= self.KLa_max_d:
                out.append(f"KLa{k} = {float(v):g} 1/d outside [0, {self.KLa_max_d:g}]")
        for name, hi in (("Q_a_m3_d", self.Q_a_max_m3_d), ("Q_r_m3_d", self.Q_r_max_m3_d),
                         ("Q_w_m3_d", self.Q_w_max_m3_d)):
            v = float(getattr(operation, name))
            if not 0 <= v <= hi:
                out.append(f"{name} = {v:g} outside [0, {hi:g}] m3/d")
        for tank, sp in zip((3, 4, 5), operation.DO_setpoints_g_m3, strict=True):
            if sp is not None and not 0 <= float(sp) <= self.DO_setpoint_max_g_m3:
                out.append(f"DO{tank} set-point {float(sp):g} outside [0, {self.DO_setpoint_max_g_m3:g}] g O2/m3")
        sp = operation.NO_setpoint_g_m3
        if sp is not None and not 0 <= float(sp) <= self.NO_setpoint_max_g_m3:
            out.append(f"nitrate set-point {float(sp):g} outside [0, {self.NO_setpoint_max_g_m3:g}] g N/m3")
        return out


@dataclass(frozen=True)
class PlantParameters:
    """Plant layout and fixed operation of BSM1 (BSM1 description, sections 2 and 4).

    Attributes:
        asm1: The ASM1 parameters (``ASM1Parameters``).
        settler: The settler (``SettlerParameters``).
        volumes_m3: Reactor volumes [m3] (tanks 1-2 anoxic, 3-5 aerated).
        S_O_sat: Oxygen saturation concentration [g O2/m3].
        Q_a_m3_d: Open-loop internal recycle [m3/d].
        Q_r_m3_d: Return sludge [m3/d].
        Q_w_m3_d: Waste sludge [m3/d].
        KLa_d: Open-loop oxygen transfer coefficients per tank [1/d].
        actuators: What a controller may command (``ActuatorLimits``).
    """

    asm1: ASM1Parameters = field(default_factory=ASM1Parameters)
    settler: SettlerParameters = field(default_factory=SettlerParameters)
    volumes_m3: tuple = (1000.0, 1000.0, 1333.0, 1333.0, 1333.0)
    S_O_sat: float = 8.0
    Q_a_m3_d: float = 55338.0
    Q_r_m3_d: float = 18446.0
    Q_w_m3_d: float = 385.0
    KLa_d: tuple = (0.0, 0.0, 240.0, 240.0, 84.0)
    actuators: ActuatorLimits = field(default_factory=ActuatorLimits)

    def __post_init__(self):
        check_fields(self, positive=("S_O_sat",), nonnegative=("Q_a_m3_d", "Q_r_m3_d", "Q_w_m3_d"))
        if len(self.volumes_m3) != 5 or any(not (v > 0) for v in self.volumes_m3):
            raise ValueError(f"PlantParameters.volumes_m3 must be 5 volumes > 0 m3, got {self.volumes_m3!r}")
        if len(self.KLa_d) != 5 or any(not (k >= 0) for k in self.KLa_d):
            raise ValueError(f"PlantParameters.KLa_d must be 5 values >= 0 1/d, got {self.KLa_d!r}")


@dataclass(frozen=True)
class EvaluationParameters:
    """BSM1 2008 performance-assessment constants (BSM1 description, section 6).

    Attributes:
        limits_g_m3: Effluent limits [g/m3] (N_tot, COD, S_NH, TSS, BOD5).
        eqi_weights: EQI weighting factors B_i [kg PU/kg].
        pump_kWh_m3: Pumping energy factors for Q_a, Q_r, Q_w [kWh/m3].
        mixing_kW_m3: Mixing power [kW/m3], applied below ``mixing_KLa_threshold_d``.
        mixing_KLa_threshold_d: The KLa below which a tank is mixed [1/d].
        oci_sludge_weight: OCI weight of the sludge production [-].
        oci_carbon_weight: OCI weight of the external carbon [-].
        f_BOD_effluent: BOD5 factor of the effluent (0.25) [-].
        f_BOD_influent: BOD5 factor of the influent (0.65) [-].
    """

    limits_g_m3: tuple = (("N_tot", 18.0), ("COD", 100.0), ("S_NH", 4.0), ("TSS", 30.0), ("BOD5", 10.0))
    eqi_weights: tuple = (("TSS", 2.0), ("COD", 1.0), ("TKN", 30.0), ("S_NO", 10.0), ("BOD5", 2.0))
    pump_kWh_m3: tuple = (("Q_a", 0.004), ("Q_r", 0.008), ("Q_w", 0.05))
    mixing_kW_m3: float = 0.005
    mixing_KLa_threshold_d: float = 20.0
    oci_sludge_weight: float = 5.0
    oci_carbon_weight: float = 3.0
    f_BOD_effluent: float = 0.25
    f_BOD_influent: float = 0.65

    def __post_init__(self):
        check_fields(self, nonnegative=("mixing_kW_m3", "mixing_KLa_threshold_d"))

