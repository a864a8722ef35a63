"""The BSM2 anaerobic digester: ADM1 as CasADi expressions, with the BSM2 solution of pH and S_h2.

The model is the IWA Anaerobic Digestion Model No. 1 (Batstone et al. 2002) as the BSM2 implements
it (Rosen and Jeppsson 2006, "Aspects on ADM1 implementation within the BSM2 framework"): one
completely mixed liquid volume with a gas headspace, 19 biochemical processes, the BSM2 carbon and
nitrogen contents that close the balances, Hill-type pH inhibition, and the gas flow of an
over-pressure headspace ``q_gas = k_p (P_gas - P_atm) P_gas / P_atm``.

Choices of the BSM2 implementation kept here:
- the acid-base reactions are at equilibrium (the DAE version): the ions are algebraic functions of
  S_H+, and S_H+ is the root of the charge balance;
- S_h2 is algebraic too (its time constant is seconds): the root of its own mass balance;
- the liquid states are the 26 of the BSM2 interface vector, in its order (``LIQUID``), the gas
  phase three more (``GAS``); the ions of the original ADM1 (S_va-, ..., S_nh3) are outputs.

Choices made here, not in BSM2:
- the two algebraic variables are ``pH`` and ``ln(S_h2)`` (not S_H+ and S_h2), which keeps them
  positive and of order one for the integrator's and the Newton solver's tolerances;
- rates are written on the states as they are (no clipping at zero): a digester state that leaves
  the positive orthant is a solver failure, reported as one.

Units: COD states kg COD/m3, S_IC kmol C/m3, S_IN kmol N/m3, S_cat and S_an kmol/m3, pressures bar,
temperatures K, flows m3/d, rates per day.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import casadi as ca

from plant.infrastructure.checks import check_fields

LIQUID = ("S_su", "S_aa", "S_fa", "S_va", "S_bu", "S_pro", "S_ac", "S_h2", "S_ch4", "S_IC", "S_IN",
          "S_I", "X_c", "X_ch", "X_pr", "X_li", "X_su", "X_aa", "X_fa", "X_c4", "X_pro", "X_ac",
          "X_h2", "X_I", "S_cat", "S_an")
GAS = ("S_gas_h2", "S_gas_ch4", "S_gas_co2")
LIQ = {name: i for i, name in enumerate(LIQUID)}
BIOMASS_ADM = ("X_su", "X_aa", "X_fa", "X_c4", "X_pro", "X_ac", "X_h2")
N_LIQUID = len(LIQUID)
# The differential states: every liquid state but S_h2 (algebraic), then the gas phase.
DIFFERENTIAL = tuple(n for n in LIQUID if n != "S_h2") + GAS
N_DIFFERENTIAL = len(DIFFERENTIAL)
ALGEBRAIC = ("pH", "ln_S_h2")
# The inflow: the 26 liquid concentrations, then Q [m3/d].
INFLOW = LIQUID + ("Q",)
OUTPUTS = ("pH", "S_H", "S_va_ion", "S_bu_ion", "S_pro_ion", "S_ac_ion", "S_hco3_ion", "S_co2",
           "S_nh3", "S_nh4_ion", "p_gas_h2", "p_gas_ch4", "p_gas_co2", "p_gas_h2o", "P_gas", "q_gas")

R_BAR = 0.083145  # gas constant [bar m3/(kmol K)]
T_BASE_K = 298.15  # the reference temperature of the ADM1 constants [K]


@dataclass(frozen=True)
class ADM1Parameters:
    """ADM1 stoichiometry and kinetics as the BSM2 sets them (Rosen and Jeppsson 2006, Tables).

    Attributes:
        f_sI_xc: Share of the disintegrated composites going to soluble inerts [kg COD/kg COD].
        f_xI_xc: Share of the disintegrated composites going to particulate inerts [kg COD/kg COD].
        f_ch_xc: Share of the disintegrated composites going to carbohydrates [kg COD/kg COD].
        f_pr_xc: Share of the disintegrated composites going to proteins [kg COD/kg COD].
        f_li_xc: Share of the disintegrated composites going to lipids [kg COD/kg COD].
        N_xc: Nitrogen content of composites [kmol N/kg COD].
        N_I: Nitrogen content of inerts [kmol N/kg COD].
        N_aa: Nitrogen content of amino acids [kmol N/kg COD].
        C_xc: Carbon content of composites [kmol C/kg COD].
        C_sI: Carbon content of soluble inerts [kmol C/kg COD].
        C_ch: Carbon content of carbohydrates [kmol C/kg COD].
        C_pr: Carbon content of proteins [kmol C/kg COD].
        C_li: Carbon content of lipids [kmol C/kg COD].
        C_xI: Carbon content of particulate inerts [kmol C/kg COD].
        C_su: Carbon content of sugars [kmol C/kg COD].
        C_aa: Carbon content of amino acids [kmol C/kg COD].
        f_fa_li: Share of the lipids hydrolysed to fatty acids [kg COD/kg COD].
        C_fa: Carbon content of fatty acids [kmol C/kg COD].
        f_h2_su: Share of the sugar uptake going to hydrogen [kg COD/kg COD].
        f_bu_su: Share of the sugar uptake going to butyrate [kg COD/kg COD].
        f_pro_su: Share of the sugar uptake going to propionate [kg COD/kg COD].
        f_ac_su: Share of the sugar uptake going to acetate [kg COD/kg COD].
        N_bac: Nitrogen content of biomass [kmol N/kg COD].
        C_bu: Carbon content of butyrate [kmol C/kg COD].
        C_pro: Carbon content of propionate [kmol C/kg COD].
        C_ac: Carbon content of acetate [kmol C/kg COD].
        C_bac: Carbon content of biomass [kmol C/kg COD].
        Y_su: Yield of the sugars degraders [kg COD/kg COD].
        f_h2_aa: Share of the amino-acid uptake going to hydrogen [kg COD/kg COD].
        f_va_aa: Share of the amino-acid uptake going to valerate [kg COD/kg COD].
        f_bu_aa: Share of the amino-acid uptake going to butyrate [kg COD/kg COD].
        f_pro_aa: Share of the amino-acid uptake going to propionate [kg COD/kg COD].
        f_ac_aa: Share of the amino-acid uptake going to acetate [kg COD/kg COD].
        C_va: Carbon content of valerate [kmol C/kg COD].
        Y_aa: Yield of the amino acids degraders [kg COD/kg COD].
        Y_fa: Yield of the fatty acids degraders [kg COD/kg COD].
        Y_c4: Yield of the valerate and butyrate degraders [kg COD/kg COD].
        Y_pro: Yield of the propionate degraders [kg COD/kg COD].
        C_ch4: Carbon content of methane [kmol C/kg COD].
        Y_ac: Yield of the acetate degraders [kg COD/kg COD].
        Y_h2: Yield of the hydrogen degraders [kg COD/kg COD].
        k_dis: Disintegration rate of composites [1/d].
        k_hyd_ch: Hydrolysis rate of carbohydrates [1/d].
        k_hyd_pr: Hydrolysis rate of proteins [1/d].
        k_hyd_li: Hydrolysis rate of lipids [1/d].
        K_S_IN: Inorganic-nitrogen half-saturation of growth [kmol N/m3].
        k_m_su: Maximum uptake rate of the sugars degraders [kg COD/(kg COD d)].
        K_S_su: Half-saturation of the sugars uptake [kg COD/m3].
        pH_UL_aa: Upper pH limit of the amino acids degraders' inhibition [-].
        pH_LL_aa: Lower pH limit of the amino acids degraders' inhibition [-].
        k_m_aa: Maximum uptake rate of the amino acids degraders [kg COD/(kg COD d)].
        K_S_aa: Half-saturation of the amino acids uptake [kg COD/m3].
        k_m_fa: Maximum uptake rate of the fatty acids degraders [kg COD/(kg COD d)].
        K_S_fa: Half-saturation of the fatty acids uptake [kg COD/m3].
        K_I_h2_fa: Hydrogen inhibition of the fatty acids uptake [kg COD/m3].
        k_m_c4: Maximum uptake rate of the valerate and butyrate degraders [kg COD/(kg COD d)].
        K_S_c4: Half-saturation of the valerate and butyrate uptake [kg COD/m3].
        K_I_h2_c4: Hydrogen inhibition of the valerate and butyrate uptake [kg COD/m3].
        k_m_pro: Maximum uptake rate of the propionate degraders [kg COD/(kg COD d)].
        K_S_pro: Half-saturation of the propionate uptake [kg COD/m3].
        K_I_h2_pro: Hydrogen inhibition of the propionate uptake [kg COD/m3].
        k_m_ac: Maximum uptake rate of the acetate degraders [kg COD/(kg COD d)].
        K_S_ac: Half-saturation of the acetate uptake [kg COD/m3].
        K_I_nh3: Free-ammonia inhibition of acetate uptake [kmol N/m3].
        pH_UL_ac: Upper pH limit of the acetate degraders' inhibition [-].
        pH_LL_ac: Lower pH limit of the acetate degraders' inhibition [-].
        k_m_h2: Maximum uptake rate of the hydrogen degraders [kg COD/(kg COD d)].
        K_S_h2: Half-saturation of the hydrogen uptake [kg COD/m3].
        pH_UL_h2: Upper pH limit of the hydrogen degraders' inhibition [-].
        pH_LL_h2: Lower pH limit of the hydrogen degraders' inhibition [-].
        k_dec_X_su: Decay rate of the sugars degraders [1/d].
        k_dec_X_aa: Decay rate of the amino acids degraders [1/d].
        k_dec_X_fa: Decay rate of the fatty acids degraders [1/d].
        k_dec_X_c4: Decay rate of the valerate and butyrate degraders [1/d].
        k_dec_X_pro: Decay rate of the propionate degraders [1/d].
        k_dec_X_ac: Decay rate of the acetate degraders [1/d].
        k_dec_X_h2: Decay rate of the hydrogen degraders [1/d].
        pK_w_base: pK of water at 25 degC [-].
        pK_a_va_base: pK_a of valerate at 25 degC [-].
        pK_a_bu_base: pK_a of butyrate at 25 degC [-].
        pK_a_pro_base: pK_a of propionate at 25 degC [-].
        pK_a_ac_base: pK_a of acetate at 25 degC [-].
        pK_a_co2_base: pK_a of CO2 at 25 degC [-].
        pK_a_IN_base: pK_a of inorganic nitrogen at 25 degC [-].
        k_L_a: Gas-liquid transfer coefficient [1/d].
    """

    f_sI_xc: float = 0.1
    f_xI_xc: float = 0.2
    f_ch_xc: float = 0.2
    f_pr_xc: float = 0.2
    f_li_xc: float = 0.3
    N_xc: float = 0.0376 / 14.0
    N_I: float = 0.06 / 14.0
    N_aa: float = 0.007
    C_xc: float = 0.02786
    C_sI: float = 0.03
    C_ch: float = 0.0313
    C_pr: float = 0.03
    C_li: float = 0.022
    C_xI: float = 0.03
    C_su: float = 0.0313
    C_aa: float = 0.03
    f_fa_li: float = 0.95
    C_fa: float = 0.0217
    f_h2_su: float = 0.19
    f_bu_su: float = 0.13
    f_pro_su: float = 0.27
    f_ac_su: float = 0.41
    N_bac: float = 0.08 / 14.0
    C_bu: float = 0.025
    C_pro: float = 0.0268
    C_ac: float = 0.0313
    C_bac: float = 0.0313
    Y_su: float = 0.1
    f_h2_aa: float = 0.06
    f_va_aa: float = 0.23
    f_bu_aa: float = 0.26
    f_pro_aa: float = 0.05
    f_ac_aa: float = 0.40
    C_va: float = 0.024
    Y_aa: float = 0.08
    Y_fa: float = 0.06
    Y_c4: float = 0.06
    Y_pro: float = 0.04
    C_ch4: float = 0.0156
    Y_ac: float = 0.05
    Y_h2: float = 0.06
    k_dis: float = 0.5
    k_hyd_ch: float = 10.0
    k_hyd_pr: float = 10.0
    k_hyd_li: float = 10.0
    K_S_IN: float = 1e-4
    k_m_su: float = 30.0
    K_S_su: float = 0.5
    pH_UL_aa: float = 5.5
    pH_LL_aa: float = 4.0
    k_m_aa: float = 50.0
    K_S_aa: float = 0.3
    k_m_fa: float = 6.0
    K_S_fa: float = 0.4
    K_I_h2_fa: float = 5e-6
    k_m_c4: float = 20.0
    K_S_c4: float = 0.2
    K_I_h2_c4: float = 1e-5
    k_m_pro: float = 13.0
    K_S_pro: float = 0.1
    K_I_h2_pro: float = 3.5e-6
    k_m_ac: float = 8.0
    K_S_ac: float = 0.15
    K_I_nh3: float = 0.0018
    pH_UL_ac: float = 7.0
    pH_LL_ac: float = 6.0
    k_m_h2: float = 35.0
    K_S_h2: float = 7e-6
    pH_UL_h2: float = 6.0
    pH_LL_h2: float = 5.0
    k_dec_X_su: float = 0.02
    k_dec_X_aa: float = 0.02
    k_dec_X_fa: float = 0.02
    k_dec_X_c4: float = 0.02
    k_dec_X_pro: float = 0.02
    k_dec_X_ac: float = 0.02
    k_dec_X_h2: float = 0.02
    pK_w_base: float = 14.0
    pK_a_va_base: float = 4.86
    pK_a_bu_base: float = 4.82
    pK_a_pro_base: float = 4.88
    pK_a_ac_base: float = 4.76
    pK_a_co2_base: float = 6.35
    pK_a_IN_base: float = 9.25
    k_L_a: float = 200.0

    def __post_init__(self):
        names = [f.name for f in fields(self)]
        fractions = [n for n in names if n.startswith("f_")]
        check_fields(self, fraction=fractions,
                     positive=[n for n in names if n not in fractions])
        for group in (("f_sI_xc", "f_xI_xc", "f_ch_xc", "f_pr_xc", "f_li_xc"),
                      ("f_h2_su", "f_bu_su", "f_pro_su", "f_ac_su"),
                      ("f_h2_aa", "f_va_aa", "f_bu_aa", "f_pro_aa", "f_ac_aa")):
            total = sum(getattr(self, n) for n in group)
            if abs(total - 1.0) > 1e-9:
                raise ValueError(f"ADM1Parameters: {' + '.join(group)} must be 1 (COD is conserved), "
                                 f"got {total!r}")
        for lo, hi in (("pH_LL_aa", "pH_UL_aa"), ("pH_LL_ac", "pH_UL_ac"), ("pH_LL_h2", "pH_UL_h2")):
            if getattr(self, lo) >= getattr(self, hi):
                raise ValueError(f"ADM1Parameters.{lo} must be below {hi}, got "
                                 f"{getattr(self, lo)!r} >= {getattr(self, hi)!r}")


@dataclass(frozen=True)
class DigesterParameters:
    """The BSM2 digester (Jeppsson et al. 2007; Rosen and Jeppsson 2006).

    Attributes:
        adm1: The ADM1 parameters (``ADM1Parameters``).
        V_liq_m3: Liquid volume [m3].
        V_gas_m3: Headspace volume [m3].
        T_op_K: Operating temperature [K] (35 degC, mesophilic).
        P_atm_bar: Atmospheric pressure [bar].
        k_p_m3_d_bar: Friction constant of the gas outlet [m3/(d bar)].
    """

    adm1: ADM1Parameters = field(default_factory=ADM1Parameters)
    V_liq_m3: float = 3400.0
    V_gas_m3: float = 300.0
    T_op_K: float = 308.15
    P_atm_bar: float = 1.013
    k_p_m3_d_bar: float = 5e4

    def __post_init__(self):
        check_fields(self, positive=("V_liq_m3", "V_gas_m3", "T_op_K", "P_atm_bar", "k_p_m3_d_bar"))
        if not isinstance(self.adm1, ADM1Parameters):
            raise ValueError(f"DigesterParameters.adm1 must be ADM1Parameters, got {type(self.adm1).__name__}")


def van_t_hoff(value_base: float, dH_J_mol: float, T_K: float) -> float:
    """A constant at ``T_K`` from its value at 25 degC and its reaction enthalpy [J/mol] (ADM1 eq)."""
    return value_base * math.exp(dH_J_mol / (100.0 * R_BAR) * (1.0 / T_BASE_K - 1.0 / T_K))


def physicochemical_constants(T_K: float, p: ADM1Parameters) -> dict:
    """The acid, water and Henry constants of ADM1 at ``T_K`` (kmol/m3, kmol/(m3 bar); p_h2o bar)."""
    return {
        "K_w": van_t_hoff(10.0 ** -p.pK_w_base, 55900.0, T_K),
        "K_a_va": 10.0 ** -p.pK_a_va_base,
        "K_a_bu": 10.0 ** -p.pK_a_bu_base,
        "K_a_pro": 10.0 ** -p.pK_a_pro_base,
        "K_a_ac": 10.0 ** -p.pK_a_ac_base,
        "K_a_co2": van_t_hoff(10.0 ** -p.pK_a_co2_base, 7646.0, T_K),
        "K_a_IN": van_t_hoff(10.0 ** -p.pK_a_IN_base, 51965.0, T_K),
        "K_H_co2": van_t_hoff(0.035, -19410.0, T_K),
        "K_H_ch4": van_t_hoff(0.0014, -14240.0, T_K),
        "K_H_h2": van_t_hoff(7.8e-4, -4180.0, T_K),
        "p_gas_h2o": 0.0313 * math.exp(5290.0 * (1.0 / T_BASE_K - 1.0 / T_K)),
    }


def _hill_ph(S_H, pH_LL: float, pH_UL: float):
    """The BSM2 Hill-type pH inhibition (Rosen and Jeppsson 2006), 1/2 at the limits' mean pH."""
    n = 3.0 / (pH_UL - pH_LL)
    K_pH = 10.0 ** (-(pH_LL + pH_UL) / 2.0)
    return K_pH ** n / (S_H ** n + K_pH ** n)


@dataclass(frozen=True)
class DigesterModel:
    """The digester's CasADi Functions, built once by ``build_digester_model``.

    Attributes:
        dae: ``(x[28], z[2], u[27]) -> (ode[28], alg[2])``: the differential states ``DIFFERENTIAL``,
            the algebraic ``ALGEBRAIC``, the inflow ``INFLOW``; ode per day, alg the charge balance
            [kmol/m3] and the S_h2 balance [kg COD/(m3 d)].
        outputs: ``(x, z) -> (liquid[26], outputs[16])``: the liquid states in ``LIQUID`` order
            (the effluent, S_h2 included) and ``OUTPUTS`` (ions kmol/m3, pressures bar, q_gas m3/d).
        params: The ``DigesterParameters`` it was built from.
    """

    dae: ca.Function
    outputs: ca.Function
    params: DigesterParameters


def build_digester_model(params: DigesterParameters = DigesterParameters()) -> DigesterModel:
    """The ADM1 digester as CasADi Functions at the operating temperature ``params.T_op_K``."""
    p = params.adm1
    T = params.T_op_K
    k = physicochemical_constants(T, p)
    x = ca.SX.sym("x", N_DIFFERENTIAL)
    z = ca.SX.sym("z", len(ALGEBRAIC))
    u = ca.SX.sym("u", len(INFLOW))
    pH, ln_S_h2 = z[0], z[1]
    S_H = 10.0 ** (-pH)
    S_h2 = ca.exp(ln_S_h2)
    liq = {}
    j = 0
    for name in LIQUID:
        if name == "S_h2":
            liq[name] = S_h2
        else:
            liq[name] = x[j]
            j += 1
    gas = {name: x[N_DIFFERENTIAL - len(GAS) + i] for i, name in enumerate(GAS)}
    inflow = {name: u[i] for i, name in enumerate(LIQUID)}
    q_in = u[len(LIQUID)]
    L = liq
    ions = _ions(L, S_H, k)
    rho = _rates(L, S_H, S_h2, ions["S_nh3"], p)
    decay = sum(rho[12:19])
    gp = _gas_phase(gas, L, S_h2, ions["S_co2"], T, k, params)
    s = _carbon_per_process(p)
    carbon = sum(s[i] * rho[i] for i in range(12)) + s[12] * decay
    prod = _production(rho, decay, carbon, gp, p)
    D = q_in / params.V_liq_m3
    d_liq = {n: D * (inflow[n] - L[n]) + prod[n] for n in LIQUID}
    gas_factor = params.V_liq_m3 / params.V_gas_m3
    d_gas = {
        "S_gas_h2": -gas["S_gas_h2"] * gp["q_gas_head"] / params.V_gas_m3 + gp["rho_T_h2"] * gas_factor,
        "S_gas_ch4": -gas["S_gas_ch4"] * gp["q_gas_head"] / params.V_gas_m3 + gp["rho_T_ch4"] * gas_factor,
        "S_gas_co2": -gas["S_gas_co2"] * gp["q_gas_head"] / params.V_gas_m3 + gp["rho_T_co2"] * gas_factor,
    }
    ode = ca.vertcat(*[d_liq[n] for n in DIFFERENTIAL if n in LIQ], *[d_gas[n] for n in GAS])
    alg = ca.vertcat(ions["charge"], d_liq["S_h2"])
    dae = ca.Function("adm1_dae", [x, z, u], [ode, alg], ["x", "z", "u"], ["ode", "alg"])
    out_vals = {"pH": pH, "S_H": S_H, "S_va_ion": ions["S_va_ion"], "S_bu_ion": ions["S_bu_ion"],
                "S_pro_ion": ions["S_pro_ion"], "S_ac_ion": ions["S_ac_ion"], "S_hco3_ion": ions["S_hco3"],
                "S_co2": ions["S_co2"], "S_nh3": ions["S_nh3"], "S_nh4_ion": ions["S_nh4"], "p_gas_h2": gp["p_h2"],
                "p_gas_ch4": gp["p_ch4"], "p_gas_co2": gp["p_co2"], "p_gas_h2o": k["p_gas_h2o"] + 0 * pH,
                "P_gas": gp["P_gas"], "q_gas": gp["q_gas"]}
    outputs = ca.Function("adm1_outputs", [x, z],
                          [ca.vertcat(*[L[n] for n in LIQUID]), ca.vertcat(*[out_vals[n] for n in OUTPUTS])],
                          ["x", "z"], ["liquid", "outputs"])
    return DigesterModel(dae=dae, outputs=outputs, params=params)


def _ions(L: dict, S_H, k: dict) -> dict:
    """The acid-base equilibria [kmol/m3; the acids in kg COD/m3 over their COD per kmol] and the charge
    balance, at the proton concentration ``S_H``."""
    S_va_ion = k["K_a_va"] * L["S_va"] / (k["K_a_va"] + S_H)
    S_bu_ion = k["K_a_bu"] * L["S_bu"] / (k["K_a_bu"] + S_H)
    S_pro_ion = k["K_a_pro"] * L["S_pro"] / (k["K_a_pro"] + S_H)
    S_ac_ion = k["K_a_ac"] * L["S_ac"] / (k["K_a_ac"] + S_H)
    S_hco3 = k["K_a_co2"] * L["S_IC"] / (k["K_a_co2"] + S_H)
    S_nh3 = k["K_a_IN"] * L["S_IN"] / (k["K_a_IN"] + S_H)
    S_co2 = L["S_IC"] - S_hco3
    S_nh4 = L["S_IN"] - S_nh3
    charge = (L["S_cat"] + S_nh4 + S_H - S_hco3 - S_ac_ion / 64.0 - S_pro_ion / 112.0
              - S_bu_ion / 160.0 - S_va_ion / 208.0 - k["K_w"] / S_H - L["S_an"])
    return {"S_va_ion": S_va_ion, "S_bu_ion": S_bu_ion, "S_pro_ion": S_pro_ion, "S_ac_ion": S_ac_ion,
            "S_hco3": S_hco3, "S_nh3": S_nh3, "S_co2": S_co2, "S_nh4": S_nh4, "charge": charge}


def _rates(L: dict, S_H, S_h2, S_nh3, p: ADM1Parameters) -> list:
    """The 19 process rates [kg COD/(m3 d)] with their inhibitions (pH, free ammonia, hydrogen, nitrogen
    limitation)."""
    I_pH_aa = _hill_ph(S_H, p.pH_LL_aa, p.pH_UL_aa)
    I_pH_ac = _hill_ph(S_H, p.pH_LL_ac, p.pH_UL_ac)
    I_pH_h2 = _hill_ph(S_H, p.pH_LL_h2, p.pH_UL_h2)
    I_IN_lim = 1.0 / (1.0 + p.K_S_IN / L["S_IN"])
    I_h2_fa = 1.0 / (1.0 + S_h2 / p.K_I_h2_fa)
    I_h2_c4 = 1.0 / (1.0 + S_h2 / p.K_I_h2_c4)
    I_h2_pro = 1.0 / (1.0 + S_h2 / p.K_I_h2_pro)
    I_nh3 = 1.0 / (1.0 + S_nh3 / p.K_I_nh3)
    I_5 = I_pH_aa * I_IN_lim
    I_7 = I_5 * I_h2_fa
    I_8 = I_5 * I_h2_c4
    I_10 = I_5 * I_h2_pro
    I_11 = I_pH_ac * I_IN_lim * I_nh3
    I_12 = I_pH_h2 * I_IN_lim

    def monod(S, K):
        return S / (K + S)

    return [
        p.k_dis * L["X_c"],
        p.k_hyd_ch * L["X_ch"],
        p.k_hyd_pr * L["X_pr"],
        p.k_hyd_li * L["X_li"],
        p.k_m_su * monod(L["S_su"], p.K_S_su) * L["X_su"] * I_5,
        p.k_m_aa * monod(L["S_aa"], p.K_S_aa) * L["X_aa"] * I_5,
        p.k_m_fa * monod(L["S_fa"], p.K_S_fa) * L["X_fa"] * I_7,
        p.k_m_c4 * monod(L["S_va"], p.K_S_c4) * L["X_c4"] * L["S_va"] / (L["S_bu"] + L["S_va"] + 1e-6) * I_8,
        p.k_m_c4 * monod(L["S_bu"], p.K_S_c4) * L["X_c4"] * L["S_bu"] / (L["S_bu"] + L["S_va"] + 1e-6) * I_8,
        p.k_m_pro * monod(L["S_pro"], p.K_S_pro) * L["X_pro"] * I_10,
        p.k_m_ac * monod(L["S_ac"], p.K_S_ac) * L["X_ac"] * I_11,
        p.k_m_h2 * monod(S_h2, p.K_S_h2) * L["X_h2"] * I_12,
        p.k_dec_X_su * L["X_su"],
        p.k_dec_X_aa * L["X_aa"],
        p.k_dec_X_fa * L["X_fa"],
        p.k_dec_X_c4 * L["X_c4"],
        p.k_dec_X_pro * L["X_pro"],
        p.k_dec_X_ac * L["X_ac"],
        p.k_dec_X_h2 * L["X_h2"],
    ]


def _gas_phase(gas: dict, L: dict, S_h2, S_co2, T: float, k: dict, params: DigesterParameters) -> dict:
    """The headspace: partial pressures [bar], the gas outflow at the headspace's pressure and normalised to
    P_atm [m3/d] (none below atmospheric), and the liquid-gas transfer rates [kg COD/(m3 d); CO2 kmol]."""
    p = params.adm1
    p_h2 = gas["S_gas_h2"] * R_BAR * T / 16.0
    p_ch4 = gas["S_gas_ch4"] * R_BAR * T / 64.0
    p_co2 = gas["S_gas_co2"] * R_BAR * T
    P_gas = p_h2 + p_ch4 + p_co2 + k["p_gas_h2o"]
    q_gas_head = params.k_p_m3_d_bar * ca.fmax(P_gas - params.P_atm_bar, 0.0)
    return {"p_h2": p_h2, "p_ch4": p_ch4, "p_co2": p_co2, "P_gas": P_gas, "q_gas_head": q_gas_head,
            "q_gas": q_gas_head * P_gas / params.P_atm_bar,
            "rho_T_h2": p.k_L_a * (S_h2 - 16.0 * k["K_H_h2"] * p_h2),
            "rho_T_ch4": p.k_L_a * (L["S_ch4"] - 64.0 * k["K_H_ch4"] * p_ch4),
            "rho_T_co2": p.k_L_a * (S_co2 - k["K_H_co2"] * p_co2)}


def _carbon_per_process(p: ADM1Parameters) -> list:
    """Carbon released (+) or taken up (-) per unit of each of the first 12 rates and of the decays
    [kmol C/kg COD] (BSM2 closes the carbon balance of every process through S_IC)."""
    return [
        -p.C_xc + p.f_sI_xc * p.C_sI + p.f_ch_xc * p.C_ch + p.f_pr_xc * p.C_pr + p.f_li_xc * p.C_li
        + p.f_xI_xc * p.C_xI,
        -p.C_ch + p.C_su,
        -p.C_pr + p.C_aa,
        -p.C_li + (1 - p.f_fa_li) * p.C_su + p.f_fa_li * p.C_fa,
        -p.C_su + (1 - p.Y_su) * (p.f_bu_su * p.C_bu + p.f_pro_su * p.C_pro + p.f_ac_su * p.C_ac)
        + p.Y_su * p.C_bac,
        -p.C_aa + (1 - p.Y_aa) * (p.f_va_aa * p.C_va + p.f_bu_aa * p.C_bu + p.f_pro_aa * p.C_pro
                                  + p.f_ac_aa * p.C_ac) + p.Y_aa * p.C_bac,
        -p.C_fa + (1 - p.Y_fa) * 0.7 * p.C_ac + p.Y_fa * p.C_bac,
        -p.C_va + (1 - p.Y_c4) * 0.54 * p.C_pro + (1 - p.Y_c4) * 0.31 * p.C_ac + p.Y_c4 * p.C_bac,
        -p.C_bu + (1 - p.Y_c4) * 0.8 * p.C_ac + p.Y_c4 * p.C_bac,
        -p.C_pro + (1 - p.Y_pro) * 0.57 * p.C_ac + p.Y_pro * p.C_bac,
        -p.C_ac + (1 - p.Y_ac) * p.C_ch4 + p.Y_ac * p.C_bac,
        (1 - p.Y_h2) * p.C_ch4 + p.Y_h2 * p.C_bac,
        -p.C_bac + p.C_xc,
    ]


def _production(r: list, decay, carbon, gp: dict, p: ADM1Parameters) -> dict:
    """The biochemical production [per day] of each liquid state from the rates ``r``, the decays, the
    carbon they release and the gas transfer ``gp``."""
    return {
        "S_su": r[1] + (1 - p.f_fa_li) * r[3] - r[4],
        "S_aa": r[2] - r[5],
        "S_fa": p.f_fa_li * r[3] - r[6],
        "S_va": (1 - p.Y_aa) * p.f_va_aa * r[5] - r[7],
        "S_bu": (1 - p.Y_su) * p.f_bu_su * r[4] + (1 - p.Y_aa) * p.f_bu_aa * r[5] - r[8],
        "S_pro": ((1 - p.Y_su) * p.f_pro_su * r[4] + (1 - p.Y_aa) * p.f_pro_aa * r[5]
                  + (1 - p.Y_c4) * 0.54 * r[7] - r[9]),
        "S_ac": ((1 - p.Y_su) * p.f_ac_su * r[4] + (1 - p.Y_aa) * p.f_ac_aa * r[5]
                 + (1 - p.Y_fa) * 0.7 * r[6] + (1 - p.Y_c4) * 0.31 * r[7] + (1 - p.Y_c4) * 0.8 * r[8]
                 + (1 - p.Y_pro) * 0.57 * r[9] - r[10]),
        "S_h2": ((1 - p.Y_su) * p.f_h2_su * r[4] + (1 - p.Y_aa) * p.f_h2_aa * r[5]
                 + (1 - p.Y_fa) * 0.3 * r[6] + (1 - p.Y_c4) * 0.15 * r[7] + (1 - p.Y_c4) * 0.2 * r[8]
                 + (1 - p.Y_pro) * 0.43 * r[9] - r[11] - gp["rho_T_h2"]),
        "S_ch4": (1 - p.Y_ac) * r[10] + (1 - p.Y_h2) * r[11] - gp["rho_T_ch4"],
        "S_IC": -carbon - gp["rho_T_co2"],
        "S_IN": (-p.Y_su * p.N_bac * r[4] + (p.N_aa - p.Y_aa * p.N_bac) * r[5] - p.Y_fa * p.N_bac * r[6]
                 - p.Y_c4 * p.N_bac * (r[7] + r[8]) - p.Y_pro * p.N_bac * r[9]
                 - p.Y_ac * p.N_bac * r[10] - p.Y_h2 * p.N_bac * r[11] + (p.N_bac - p.N_xc) * decay
                 + (p.N_xc - p.f_xI_xc * p.N_I - p.f_sI_xc * p.N_I - p.f_pr_xc * p.N_aa) * r[0]),
        "S_I": p.f_sI_xc * r[0],
        "X_c": -r[0] + decay,
        "X_ch": p.f_ch_xc * r[0] - r[1],
        "X_pr": p.f_pr_xc * r[0] - r[2],
        "X_li": p.f_li_xc * r[0] - r[3],
        "X_su": p.Y_su * r[4] - r[12],
        "X_aa": p.Y_aa * r[5] - r[13],
        "X_fa": p.Y_fa * r[6] - r[14],
        "X_c4": p.Y_c4 * (r[7] + r[8]) - r[15],
        "X_pro": p.Y_pro * r[9] - r[16],
        "X_ac": p.Y_ac * r[10] - r[17],
        "X_h2": p.Y_h2 * r[11] - r[18],
        "X_I": p.f_xI_xc * r[0],
        "S_cat": 0.0,
        "S_an": 0.0,
    }
