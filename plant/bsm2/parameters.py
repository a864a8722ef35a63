"""The BSM2 plant's own parameters (Gernaey et al. 2014): the activated-sludge line at BSM2 sizes and
flows, the external carbon dose into reactor 1, the influent bypass. The units' parameters are theirs
(``plant.units``)."""
from __future__ import annotations

from dataclasses import dataclass

from plant.bsm1.parameters import PlantParameters
from plant.infrastructure.checks import check_fields
from plant.units.components import COMPONENTS

BSM2_LINE = PlantParameters(volumes_m3=(1500.0, 1500.0, 3000.0, 3000.0, 3000.0), Q_a_m3_d=61944.0,
                            Q_r_m3_d=20648.0, Q_w_m3_d=300.0, KLa_d=(0.0, 0.0, 120.0, 120.0, 60.0))
"""The BSM2's activated-sludge line: the BSM1's reactors and settler with the BSM2 volumes [m3], the ring
test's open-loop flows [m3/d] and KLa [1/d] (at 15 degC)"""


@dataclass(frozen=True)
class CarbonDosing:
    """The external carbon source dosed into reactor 1 as readily biodegradable substrate S_S.

    Attributes:
        Q_m3_d: Dosed flow [m3/d] (added to the flow through the reactors).
        COD_g_m3: Its COD [g COD/m3].
    """

    Q_m3_d: float = 2.0
    COD_g_m3: float = 400000.0

    def __post_init__(self):
        check_fields(self, nonnegative=("Q_m3_d", "COD_g_m3"))


def with_carbon(inflow: dict, carbon: CarbonDosing) -> dict:
    """The inflow of reactor 1 with the carbon source mixed in (its other components are zero)."""
    q = float(inflow["Q"]) + carbon.Q_m3_d
    out = {n: float(inflow[n]) * float(inflow["Q"]) / q for n in COMPONENTS}
    out["S_S"] += carbon.COD_g_m3 * carbon.Q_m3_d / q
    out["Q"] = q
    return out


Q_BYPASS_M3_D = 60000.0
"""Influent above this flow [m3/d] goes straight to the effluent."""


BSM2_CARBON = CarbonDosing()
"""The ring test's carbon dose: 2 m3/d at 400 g COD/L."""

__all__ = ["BSM2_LINE", "CarbonDosing", "with_carbon", "Q_BYPASS_M3_D"]
