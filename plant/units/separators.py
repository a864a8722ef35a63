"""The BSM2 sludge thickener and dewatering unit: ideal point separators without volume.

As the BSM2 defines them (Jeppsson et al. 2007; the Lund implementation's thickener and dewatering
blocks): a fixed share of the inflow's suspended solids leaves in the underflow at a fixed solids
concentration, which sets the underflow's flow; the solubles leave both outflows at the inflow's
concentration; every particulate is concentrated or thinned by the same factor as the TSS. The TSS
of the inflow is the stream's own TSS (BSM2 carries it with the stream) when given, otherwise
0.75 g SS/g COD of the particulate COD. Temperature passes through.

Streams are {name: value} of the ASM1 components (``plant.units.components.COMPONENTS``, g/m3, mol/m3),
``TSS`` [g SS/m3], ``Q`` [m3/d] and optionally ``T`` [deg C].
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from plant.infrastructure.checks import check_fields
from plant.units.components import COMPONENTS, PARTICULATES, SOLUBLES
from plant.units.streams import stream_tss


@dataclass(frozen=True)
class SeparatorParameters:
    """An ideal solids separator.

    Attributes:
        TSS_removal: Share of the inflow's TSS that leaves in the underflow [-].
        underflow_TSS_g_m3: The underflow's TSS [g SS/m3].
    """

    TSS_removal: float
    underflow_TSS_g_m3: float

    def __post_init__(self):
        check_fields(self, positive=("underflow_TSS_g_m3",), fraction=("TSS_removal",))


THICKENER = SeparatorParameters(TSS_removal=0.98, underflow_TSS_g_m3=70000.0)   # 7 % solids
DEWATERING = SeparatorParameters(TSS_removal=0.98, underflow_TSS_g_m3=280000.0)  # 28 % solids


def split(stream: dict, tss_in, q_in, params: SeparatorParameters) -> tuple[dict, dict]:
    """(underflow, overflow) of the ASM1 ``stream`` with TSS ``tss_in`` [g SS/m3] at ``q_in`` [m3/d]:
    the separator's arithmetic alone, on numbers or CasADi expressions (``separate`` checks first)."""
    q_under = params.TSS_removal * q_in * tss_in / params.underflow_TSS_g_m3
    q_over = q_in - q_under
    f_under = params.underflow_TSS_g_m3 / tss_in
    f_over = (1.0 - params.TSS_removal) * q_in / q_over
    under, over = {}, {}
    for n in SOLUBLES:
        under[n] = over[n] = stream[n]
    for n in PARTICULATES:
        under[n] = f_under * stream[n]
        over[n] = f_over * stream[n]
    under["TSS"], over["TSS"] = f_under * tss_in, f_over * tss_in
    under["Q"], over["Q"] = q_under, q_over
    return under, over


def separate(stream: dict, params: SeparatorParameters) -> tuple[dict, dict]:
    """(underflow, overflow) of ``stream`` through the separator ``params``."""
    missing = [n for n in (*COMPONENTS, "Q") if n not in stream]
    if missing:
        raise ValueError(f"separator inflow: missing field(s) {', '.join(missing)}; expected the ASM1 components "
                         f"{', '.join(COMPONENTS)} [g/m3] and Q [m3/d]")
    bad = [n for n in (*COMPONENTS, "Q") if not math.isfinite(float(stream[n])) or float(stream[n]) < 0]
    if bad:
        raise ValueError(f"separator inflow: field(s) {', '.join(bad)} must be finite and >= 0")
    q_in, tss_in = float(stream["Q"]), float(stream_tss(stream))
    if q_in <= 0 or tss_in <= 0:
        raise ValueError(f"separator inflow: Q ({q_in:g} m3/d) and TSS ({tss_in:g} g/m3) must be > 0")
    if tss_in * params.TSS_removal >= params.underflow_TSS_g_m3:
        raise ValueError(f"separator inflow: TSS {tss_in:g} g/m3 is too thick for an underflow of "
                         f"{params.underflow_TSS_g_m3:g} g/m3 at a removal of {params.TSS_removal:g}")
    under, over = split({n: float(stream[n]) for n in COMPONENTS}, tss_in, q_in, params)
    if "T" in stream:
        under["T"] = over["T"] = float(stream["T"])
    return under, over
