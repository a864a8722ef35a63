"""The BSM2 interfaces between the activated-sludge (ASM1) and the digester (ADM1) streams.

Version 3 of Nopens et al. (2009, "An ASM/ADM model interface for dynamic plant-wide simulation",
Water Research 43:1913-1923) as the BSM2 implements it: ``asm_to_adm`` maps the sludge fed to the
digester, ``adm_to_asm`` the digested sludge back. Both conserve COD and nitrogen; alkalinity and
the digester's ions follow from charge balances at the digester's pH (its steady-state value: the
BSM2 filters the pH with a 0.01 d time constant, which is the same at steady state).

The algorithm of each interface is a sequence of steps that each take what they need from the pools
in a fixed order (the COD demand of oxygen and nitrate from S_S, then X_S, then the biomass; the
nitrogen of ADM1's S_I from S_ND, then X_ND, then S_NH, ...). Each "take from a pool until it is
empty" is written as a ``min``, each branch of the BSM2 code as a ``ca.if_else``, so one set of
CasADi expressions gives the numbers and, later, the plant-wide model. The fractions the BSM2 sets
to zero (``fdegrade_adm``, ``fdegrade_as``: degradable inerts) and the case of an ASM1 S_I richer in
nitrogen than ADM1's are refused, not approximated.

Units: ASM1 side g COD/m3, g N/m3, mol HCO3-/m3; ADM1 side kg COD/m3, kmol/m3; Q m3/d; T deg C.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from plant.infrastructure.checks import check_fields
from plant.units.adm1 import BIOMASS_ADM, LIQUID, ADM1Parameters, physicochemical_constants
from plant.units.components import COMPONENTS
from plant.units.streams import stream_tss

ASM_STREAM = COMPONENTS + ("Q", "T")


@dataclass(frozen=True)
class InterfaceParameters:
    """The interface parameters of BSM2 (Nopens et al. 2009, Table 1; the BSM2 values).

    Attributes:
        COD_equiv: Oxygen equivalent of nitrate [g COD/g N].
        f_N_aa: Nitrogen of amino acids and proteins [g N/g COD].
        f_N_xc: Nitrogen of ADM1 composites [g N/g COD].
        f_N_bac: Nitrogen of biomass [g N/g COD].
        f_N_xI: Nitrogen of X_I and X_P [g N/g COD].
        f_N_sI_asm: Nitrogen of ASM1's S_I [g N/g COD].
        f_N_sI_adm: Nitrogen of ADM1's S_I [g N/g COD].
        f_li_xs: Lipid share of the non-nitrogenous X_S [-].
        f_li_bac: Lipid share of the non-nitrogenous biomass [-].
        f_xs_adm: Anaerobically degradable share of the activated-sludge biomass [-].
        f_degrade_adm: Share of ASM1 X_I + X_P degradable in the digester [-] (0 in BSM2).
        f_xs_as: Aerobically degradable share of the digester's biomass [-].
        f_degrade_as: Share of ADM1 X_I degradable in the activated sludge [-] (0 in BSM2).
        T_op_K: The digester's temperature [K], at which the interfaces' charge balances are taken.
    """

    COD_equiv: float = 40.0 / 14.0
    f_N_aa: float = 0.098
    f_N_xc: float = 0.0376
    f_N_bac: float = 0.08
    f_N_xI: float = 0.06
    f_N_sI_asm: float = 0.0
    f_N_sI_adm: float = 0.06
    f_li_xs: float = 0.7
    f_li_bac: float = 0.4
    f_xs_adm: float = 0.68
    f_degrade_adm: float = 0.0
    f_xs_as: float = 0.79
    f_degrade_as: float = 0.0
    T_op_K: float = 308.15

    def __post_init__(self):
        check_fields(self, positive=("COD_equiv", "f_N_aa", "f_N_xc", "f_N_bac", "f_N_sI_adm", "T_op_K"),
                     nonnegative=("f_N_xI", "f_N_sI_asm"),
                     fraction=("f_li_xs", "f_li_bac", "f_xs_adm", "f_degrade_adm", "f_xs_as", "f_degrade_as"))
        for name in ("f_degrade_adm", "f_degrade_as"):
            if getattr(self, name) != 0:
                raise ValueError(f"InterfaceParameters.{name} must be 0 (the BSM2 value): degradable inerts are "
                                 "not implemented")
        if self.f_N_sI_asm > self.f_N_sI_adm:
            raise ValueError("InterfaceParameters.f_N_sI_asm must not exceed f_N_sI_adm (the BSM2 case): an ASM1 "
                             "S_I richer in nitrogen than ADM1's is not implemented")


def _alphas(pH, T_K: float):
    """The charge per unit of each species at ``pH`` (kmol charge per kmol or per kg COD)."""
    p = ADM1Parameters()
    k = physicochemical_constants(T_K, p)
    pk = {n: -math.log10(k[f"K_a_{n}"]) for n in ("va", "bu", "pro", "ac", "co2", "IN")}
    pk_w = -math.log10(k["K_w"])
    a = {
        "va": -(1 / 208) / (1 + 10 ** (pk["va"] - pH)),
        "bu": -(1 / 160) / (1 + 10 ** (pk["bu"] - pH)),
        "pro": -(1 / 112) / (1 + 10 ** (pk["pro"] - pH)),
        "ac": -(1 / 64) / (1 + 10 ** (pk["ac"] - pH)),
        "co2": -1 / (1 + 10 ** (pk["co2"] - pH)),
        "IN": 10 ** (pk["IN"] - pH) / (1 + 10 ** (pk["IN"] - pH)),
        "NH": 1 / 14000.0, "NO": -1 / 14000.0, "alk": -0.001,
    }
    return a, 10 ** (pH - pk_w) - 10 ** (-pH)


def asm_to_adm_expressions(u: dict, pH, ip: InterfaceParameters) -> dict:
    """{``plant.units.adm1.LIQUID`` name: expression} and Q, T of the digester feed from an ASM1 stream ``u``."""
    f = ip
    # 1. the COD demand of oxygen and nitrate, taken from S_S, X_S, X_BH, X_BA in turn
    demand = u["S_O"] + f.COD_equiv * u["S_NO"]
    S_NH = u["S_NH"]
    take = ca.fmin(demand, u["S_S"])
    S_S, demand = u["S_S"] - take, demand - take
    take = ca.fmin(demand, u["X_S"])
    X_S, demand = u["X_S"] - take, demand - take
    take = ca.fmin(demand, u["X_BH"])
    X_BH, demand, S_NH = u["X_BH"] - take, demand - take, S_NH + take * f.f_N_bac
    take = ca.fmin(demand, u["X_BA"])
    X_BA, S_NH = u["X_BA"] - take, S_NH + take * f.f_N_bac
    # 2. S_S to amino acids as far as S_ND carries their nitrogen, the rest to sugars
    S_aa = ca.fmin(u["S_ND"] / f.f_N_aa, S_S)
    S_S, S_ND = S_S - S_aa, u["S_ND"] - S_aa * f.f_N_aa
    # 3. X_S to proteins as far as X_ND carries their nitrogen, the rest to lipids and carbohydrates
    xpr = ca.fmin(u["X_ND"] / f.f_N_aa, X_S)
    rest = X_S - xpr
    xli, xch = f.f_li_xs * rest, (1 - f.f_li_xs) * rest
    X_ND = u["X_ND"] - xpr * f.f_N_aa
    # 4. the biomass: its inert share to X_I, its nitrogen to proteins, the rest to lipids and carbohydrates
    bio = X_BH + X_BA
    bio_inert = bio * (1 - f.f_xs_adm)
    bio_N = bio * f.f_N_bac - bio_inert * f.f_N_xI
    enough = bio_N / f.f_N_aa <= bio - bio_inert
    remain = bio - bio_inert - bio_N / f.f_N_aa
    take = ca.fmin(X_ND / f.f_N_aa, remain)
    xpr2 = ca.if_else(enough, bio_N / f.f_N_aa + take, bio - bio_inert)
    remain = ca.if_else(enough, remain - take, 0)
    X_ND = ca.if_else(enough, X_ND - take * f.f_N_aa, X_ND + bio_N - (bio - bio_inert) * f.f_N_aa)
    xli2, xch2 = f.f_li_bac * remain, (1 - f.f_li_bac) * remain
    # 5. the inert particulates pass (f_degrade_adm = 0)
    inert_X = u["X_I"] + u["X_P"]
    # 6. S_I: ADM1's carries more nitrogen; it is taken from S_ND, X_ND, S_NH in turn, and what finds
    # none goes to sugars
    inert_S = u["S_I"] * f.f_N_sI_asm / f.f_N_sI_adm
    need = (u["S_I"] - inert_S) * (f.f_N_sI_adm - 0.0) - 0 * inert_S
    pools = {"S_ND": S_ND, "X_ND": X_ND, "S_NH": S_NH}
    for name in ("S_ND", "X_ND", "S_NH"):
        take = ca.fmin(need, pools[name])
        pools[name] -= take
        need -= take
    S_I_adm = u["S_I"] - need / f.f_N_sI_adm
    S_S = S_S + need / f.f_N_sI_adm
    S_ND, X_ND, S_NH = pools["S_ND"], pools["X_ND"], pools["S_NH"]
    out = {n: 0.0 for n in LIQUID}
    out.update(S_su=S_S / 1000, S_aa=S_aa / 1000, S_IN=(S_NH + S_ND + X_ND) / 14000, S_I=S_I_adm / 1000,
               X_ch=(xch + xch2) / 1000, X_pr=(xpr + xpr2) / 1000, X_li=(xli + xli2) / 1000,
               X_I=(bio_inert + inert_X) / 1000)
    # 8-9. S_IC and the net cations from the charge balances at the digester's pH (the ASM1 side's
    # original nitrate, ammonium and alkalinity)
    a, water = _alphas(pH, f.T_op_K)
    asm_charge = u["S_NO"] * a["NO"] + u["S_NH"] * a["NH"] + u["S_ALK"] * a["alk"]
    out["S_IC"] = (asm_charge - out["S_IN"] * a["IN"]) / a["co2"]
    delta = out["S_IN"] * a["IN"] + out["S_IC"] * a["co2"] + water
    out["S_cat"], out["S_an"] = ca.fmax(delta, 0), ca.fmax(-delta, 0)
    out["Q"], out["T"] = u["Q"], f.T_op_K - 273.15
    return out


def adm_to_asm_expressions(y: dict, pH, T_ww, ip: InterfaceParameters) -> dict:
    """{ASM1 name: expression} and TSS, Q, T of the digested sludge from the digester's output ``y``;
    ``T_ww`` [deg C] is the temperature of the sludge fed to the digester, which the stream regains."""
    f = ip
    bio = 1000 * sum(y[n] for n in BIOMASS_ADM)
    bio_inert = bio * (1 - f.f_xs_as)
    bio_N = bio * f.f_N_bac - bio_inert * f.f_N_xI
    short = bio_N < 0
    X_P = ca.if_else(short, bio * f.f_N_bac / f.f_N_xI, bio_inert)
    bio_inert = X_P
    bio_N = ca.fmax(bio_N, 0)
    fits = bio_N / f.f_N_xc <= bio - bio_inert
    xs_fit = bio_N / f.f_N_xc
    remain = bio - bio_inert - xs_fit
    xs_fit = xs_fit + ca.if_else(y["S_IN"] * 14000 / f.f_N_aa >= remain, remain, 0)
    XS = ca.if_else(fits, xs_fit, bio - bio_inert)
    S_IN = y["S_IN"] + (bio * f.f_N_bac - X_P * f.f_N_xI - XS * f.f_N_xc) / 14000
    S_IN = S_IN + y["S_I"] * (f.f_N_sI_adm - f.f_N_sI_asm) / 14
    out = {n: 0.0 for n in COMPONENTS}
    out.update(
        S_I=1000 * y["S_I"],
        S_S=1000 * sum(y[n] for n in ("S_su", "S_aa", "S_fa", "S_va", "S_bu", "S_pro", "S_ac")),
        X_I=1000 * y["X_I"],
        X_S=1000 * (y["X_c"] + y["X_ch"] + y["X_pr"] + y["X_li"]) + XS,
        X_P=X_P,
        S_NH=14000 * S_IN,
        S_ND=f.f_N_aa * 1000 * y["S_aa"],
        X_ND=f.f_N_xc * XS + f.f_N_xc * 1000 * y["X_c"] + f.f_N_aa * 1000 * y["X_pr"],
    )
    a, _ = _alphas(pH, f.T_op_K)
    adm_charge = (y["S_va"] * a["va"] + y["S_bu"] * a["bu"] + y["S_pro"] * a["pro"] + y["S_ac"] * a["ac"]
                  + y["S_IC"] * a["co2"] + y["S_IN"] * a["IN"])
    out["S_ALK"] = (adm_charge - out["S_NO"] * a["NO"] - out["S_NH"] * a["NH"]) / a["alk"]
    out["TSS"] = stream_tss(out)
    out["Q"], out["T"] = y["Q"], T_ww
    return out


def _checked(stream: dict, names, what: str) -> dict:
    missing = [n for n in names if n not in stream]
    if missing:
        raise ValueError(f"{what}: missing field(s) {', '.join(missing)}; expected {', '.join(names)}")
    bad = [n for n in names if not math.isfinite(float(stream[n])) or (n != "T" and float(stream[n]) < 0)]
    if bad:
        raise ValueError(f"{what}: field(s) {', '.join(bad)} must be finite and >= 0")
    return {n: float(stream[n]) for n in names}


def asm_to_adm(stream: dict, pH: float, ip: InterfaceParameters = InterfaceParameters()) -> dict:
    """The digester feed ({``LIQUID`` name: value}, Q, T) from an ASM1 sludge stream at the digester's pH."""
    u = _checked(stream, ASM_STREAM, "ASM2ADM inflow")
    return {k: float(v) for k, v in asm_to_adm_expressions(u, float(pH), ip).items()}


def adm_to_asm(digested: dict, pH: float, T_ww: float, ip: InterfaceParameters = InterfaceParameters()) -> dict:
    """The digested sludge as an ASM1 stream (with TSS, Q, T) from the digester's output."""
    y = _checked(digested, LIQUID + ("Q",), "ADM2ASM inflow")
    return {k: float(v) for k, v in adm_to_asm_expressions(y, float(pH), float(T_ww), ip).items()}
