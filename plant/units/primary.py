"""The BSM2 primary clarifier: the Otterpohl and Freund (1992) model as the BSM2 implements it.

One completely mixed tank (volume ``V_m3``) whose content leaves in two streams: the primary sludge,
a fixed share ``f_PS`` of the inflow, and the primary effluent. The particulates of the effluent are
the tank's reduced by the removal efficiency of particulate COD, an empirical function of the
hydraulic retention time (computed on the inflow smoothed with the time constant ``t_m_d``); the
solubles leave both streams at the tank's concentration, and the sludge takes what the effluent
leaves (mass balance). The TSS of both outflows is 0.75 g SS/g COD of their particulate COD.

At steady state the tank holds the inflow's concentrations and the smoothed flow is the inflow.

Streams are {name: value} of the ASM1 components (g/m3, mol/m3), ``Q`` [m3/d] and ``T`` [deg C].
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from plant.infrastructure.checks import check_fields
from plant.units.components import COMPONENTS, PARTICULATES
from plant.units.streams import stream_tss


@dataclass(frozen=True)
class PrimaryClarifierParameters:
    """The BSM2 primary clarifier (Jeppsson et al. 2007; Otterpohl and Freund 1992).

    Attributes:
        V_m3: Volume [m3].
        f_corr: Correction of the removal efficiency [-].
        f_X: Particulate share of the COD that the efficiency formula assumes [-].
        t_m_d: Time constant of the flow smoothing [d].
        f_PS: Primary sludge flow over the inflow [-].
    """

    V_m3: float = 900.0
    f_corr: float = 0.65
    f_X: float = 0.85
    t_m_d: float = 0.125
    f_PS: float = 0.007

    def __post_init__(self):
        check_fields(self, positive=("V_m3", "f_corr", "t_m_d", "f_PS"), fraction=("f_X",))
        if self.f_PS >= 1:
            raise ValueError(f"PrimaryClarifierParameters.f_PS must be < 1 (a share of the inflow), got {self.f_PS!r}")


def particulate_removal(Q_smoothed, p: PrimaryClarifierParameters):
    """The removal efficiency of particulate COD [-] at the smoothed inflow ``Q_smoothed`` [m3/d]
    (the BSM2 adds 0.001 m3/d to the flow in the retention time, and clips the efficiency to [0, 1])."""
    t_h_d = p.V_m3 / (Q_smoothed + 0.001)
    eta_cod_percent = p.f_corr * (2.88 * p.f_X - 0.118) * (1.45 + 6.15 * ca.log(t_h_d * 24 * 60))
    return ca.fmin(ca.fmax(eta_cod_percent / p.f_X, 0.0), 100.0) / 100.0


def primary_outflows(tank: dict, Q_in, Q_smoothed, p: PrimaryClarifierParameters) -> tuple[dict, dict]:
    """(sludge, effluent) of the tank's content ``tank`` ({ASM1 name: g/m3}, ``T``) at inflow ``Q_in``."""
    removal = particulate_removal(Q_smoothed, p)
    q_sludge = p.f_PS * Q_in
    thickening = Q_in / q_sludge
    sludge, effluent = {}, {}
    for n in COMPONENTS:
        keep = 1.0 - removal if n in PARTICULATES else 1.0
        effluent[n] = keep * tank[n]
        sludge[n] = ((1.0 - keep) * thickening + keep) * tank[n]
    for out in (sludge, effluent):
        out["TSS"] = stream_tss(out)
        out["T"] = tank["T"]
    sludge["Q"], effluent["Q"] = q_sludge, Q_in - q_sludge
    return sludge, effluent


def primary_steady_state(inflow: dict, p: PrimaryClarifierParameters = PrimaryClarifierParameters()):
    """(sludge, effluent) at steady state under a constant ``inflow`` (the tank holds the inflow)."""
    missing = [n for n in (*COMPONENTS, "Q", "T") if n not in inflow]
    if missing:
        raise ValueError(f"primary clarifier inflow: missing field(s) {', '.join(missing)}; expected "
                         f"{', '.join(COMPONENTS)} [g/m3], Q [m3/d] and T [deg C]")
    q = float(inflow["Q"])
    if not q > 0:
        raise ValueError(f"primary clarifier inflow: Q must be > 0 m3/d, got {q!r}")
    sludge, effluent = primary_outflows({k: float(v) for k, v in inflow.items()}, q, q, p)
    return ({k: float(v) for k, v in sludge.items()}, {k: float(v) for k, v in effluent.items()})
