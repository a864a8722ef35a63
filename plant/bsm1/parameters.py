"""BSM1 parameters as frozen dataclasses (values from the BSM1 description, Alex et al. 2008).

Variants are made with ``dataclasses.replace``; every constructor validates its fields and names
the offending one in the error.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from plant.infrastructure.checks import check_fields
from plant.units.asm1 import ASM1Parameters
from plant.units.settler import SettlerParameters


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
        """What of ``operation`` (a ``plant.instrumentation.operation.Operation``) is outside these limits, one
        phrase each."""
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

