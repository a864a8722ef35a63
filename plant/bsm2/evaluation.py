"""The BSM2 performance assessment of a plant at steady state (Jeppsson et al. 2007; Gernaey et al.
2014, chapter 5): EQI and IQI, sludge production, the energy terms, the gas production and the BSM2
operational cost index, computed from the streams of ``plant.bsm2.steady_state.plant_steady_state``.

BSM2's OCI = AE + PE + 3 SP + 3 EC + ME - 6 MP + max(0, HE - 7 MP): the sludge for disposal is
weighted 3 (BSM1: 5), the methane produced earns 6 per kg, and the digester's heating counts only
where the methane's heat (7 kWh per kg) does not cover it. The aeration energy uses the BSM1
formula on the KLa set-points and the 8 g O2/m3 saturation (not their temperature-corrected
values), as the BSM2 evaluation does. Units: kg PU/d, kg SS/d, kWh/d, kg/d, m3/d.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plant.bsm1.evaluation import quality_variables, violations
from plant.bsm1.parameters import EvaluationParameters, PlantParameters
from plant.infrastructure.checks import check_fields
from plant.units.asm1 import ASM1Parameters
from plant.units.components import COMPONENTS


@dataclass(frozen=True)
class BSM2EvaluationParameters:
    """The BSM2 evaluation constants beyond the BSM1's (``plant.bsm1.parameters.EvaluationParameters``).

    Attributes:
        pump_kWh_m3: Pumping energy per m3 of Q_a, Q_r, Q_w, the primary underflow, the thickener
            underflow and the dewatering overflow [kWh/m3].
        digester_mixing_kW_m3: Mixing power of the digester per m3 of liquid [kW/m3].
        oci_sludge_weight: OCI weight of the sludge for disposal [-].
        oci_carbon_weight: OCI weight of the carbon dosed [-].
        oci_methane_weight: OCI credit per kg of methane [-].
        methane_heat_kWh_kg: Heat of the methane that covers the digester's heating [kWh/kg CH4].
        water_heat_kJ_m3_K: Heat to warm the digester feed [kJ/(m3 K)] (1000 kg/m3 x 4.186 kJ/(kg K)).
        T_digester_C: The digester's temperature [deg C].
    """

    pump_kWh_m3: tuple = (("Q_a", 0.004), ("Q_r", 0.008), ("Q_w", 0.05), ("Q_pu", 0.075), ("Q_tu", 0.06),
                          ("Q_do", 0.004))
    digester_mixing_kW_m3: float = 0.005
    oci_sludge_weight: float = 3.0
    oci_carbon_weight: float = 3.0
    oci_methane_weight: float = 6.0
    methane_heat_kWh_kg: float = 7.0
    water_heat_kJ_m3_K: float = 4186.0
    T_digester_C: float = 35.0

    def __post_init__(self):
        check_fields(self, nonnegative=("digester_mixing_kW_m3", "oci_sludge_weight", "oci_carbon_weight",
                                        "oci_methane_weight", "methane_heat_kWh_kg", "water_heat_kJ_m3_K"))


def _vec(stream: dict) -> np.ndarray:
    return np.array([stream[n] for n in COMPONENTS])


def steady_state_performance(ss, line: PlantParameters, *, carbon_kgCOD_d: float, V_digester_m3: float,
                             asm1: ASM1Parameters | None = None, ev: EvaluationParameters | None = None,
                             ev2: BSM2EvaluationParameters | None = None) -> dict:
    """{index: value} of a ``plant.bsm2.steady_state.PlantSteadyState`` (names carry their units)."""
    asm1 = ASM1Parameters() if asm1 is None else asm1
    ev = EvaluationParameters() if ev is None else ev
    ev2 = BSM2EvaluationParameters() if ev2 is None else ev2
    s = ss.streams
    w = dict(ev.eqi_weights)
    out = {}
    for name, st, factor in (("EQI_kgPU_d", s["effluent"], ev.f_BOD_effluent),
                             ("IQI_kgPU_d", s["influent"], ev.f_BOD_influent)):
        qv = quality_variables(_vec(st), asm1, factor)
        out[name] = float(sum(w[k] * qv[k] for k in ("TSS", "COD", "TKN", "S_NO", "BOD5")) * st["Q"] / 1000.0)
    qv = quality_variables(_vec(s["effluent"]), asm1, ev.f_BOD_effluent)
    out.update({f"effluent_{k}_g_m3": float(qv[k]) for k in ("TSS", "COD", "TKN", "N_tot", "BOD5")})
    out.update({f"effluent_{n}_g_m3": float(s["effluent"][n]) for n in COMPONENTS})
    out["effluent_Q_m3_d"] = float(s["effluent"]["Q"])
    out["SP_disposal_kgSS_d"] = s["sludge_disposal"]["TSS"] * s["sludge_disposal"]["Q"] / 1000.0
    out["SP_effluent_kgSS_d"] = float(qv["TSS"]) * s["effluent"]["Q"] / 1000.0
    out["SP_total_kgSS_d"] = out["SP_disposal_kgSS_d"] + out["SP_effluent_kgSS_d"]
    V = line.volumes_m3
    out["AE_kWh_d"] = line.S_O_sat / 1800.0 * sum(V[k] * line.KLa_d[k] for k in range(len(V)))
    pf = dict(ev2.pump_kWh_m3)
    flows = {"Q_a": line.Q_a_m3_d, "Q_r": line.Q_r_m3_d, "Q_w": line.Q_w_m3_d, "Q_pu": s["primary_underflow"]["Q"],
             "Q_tu": s["thickener_underflow"]["Q"], "Q_do": s["dewatering_effluent"]["Q"]}
    out["PE_kWh_d"] = float(sum(pf[k] * q for k, q in flows.items()))
    mixed = sum(V[k] for k in range(len(V)) if line.KLa_d[k] < ev.mixing_KLa_threshold_d)
    out["ME_kWh_d"] = 24.0 * (ev.mixing_kW_m3 * mixed + ev2.digester_mixing_kW_m3 * V_digester_m3)
    feed = s["digester_feed"]
    out["HE_kWh_d"] = ev2.water_heat_kJ_m3_K * (ev2.T_digester_C - s["sludge_fed"]["T"]) * feed["Q"] / 3600.0
    dg = s["digester"]
    q_head = dg["q_gas"] * 1.013 / dg["P_gas"]  # m3/d at the headspace's pressure
    gas = dict(zip(("S_gas_h2", "S_gas_ch4", "S_gas_co2"), ss.digester.x[-3:], strict=True))
    out["CH4_kg_d"] = q_head * gas["S_gas_ch4"] / 4.0    # 64 g COD per 16 g CH4
    out["H2_kg_d"] = q_head * gas["S_gas_h2"] / 8.0      # 16 g COD per 2 g H2
    out["CO2_kg_d"] = q_head * gas["S_gas_co2"] * 44.0   # kmol C -> kg CO2
    out["q_gas_m3_d"] = dg["q_gas"]
    out["EC_kgCOD_d"] = carbon_kgCOD_d
    he_net = max(0.0, out["HE_kWh_d"] - ev2.methane_heat_kWh_kg * out["CH4_kg_d"])
    out["OCI"] = (out["AE_kWh_d"] + out["PE_kWh_d"] + ev2.oci_sludge_weight * out["SP_disposal_kgSS_d"]
                  + ev2.oci_carbon_weight * out["EC_kgCOD_d"] + out["ME_kWh_d"]
                  - ev2.oci_methane_weight * out["CH4_kg_d"] + he_net)
    return out



def dynamic_performance(samples, line: PlantParameters, *, carbon_kgCOD_d: float, V_digester_m3: float,
                        t_start_d: float = 245.0, t_end_d: float = 609.0, asm1: ASM1Parameters | None = None,
                        ev: EvaluationParameters | None = None, ev2: BSM2EvaluationParameters | None = None) -> dict:
    """{index: value} of a BSM2 run (``plant.bsm2.simulation.Samples``) over [``t_start_d``, ``t_end_d``),
    as the ring test evaluates: 15-min samples held over their interval (zero-order hold), averages
    of the loads, the sludge for disposal corrected by the change of the solids held in the plant (the
    primary clarifier, reactors, settler and digester, the digester's as the TSS of its ADM2ASM
    output; the flow alone and the change are given too), the 95th percentiles and the time above
    each effluent limit. The bypassed raw wastewater's BOD5 counts with the influent's factor. The
    aeration, pumping and mixing energy read the KLa and Q_w of each sample where the run has them (a
    closed loop's), else ``line``'s."""
    asm1 = ASM1Parameters() if asm1 is None else asm1
    ev = EvaluationParameters() if ev is None else ev
    ev2 = BSM2EvaluationParameters() if ev2 is None else ev2
    t = samples.t_d
    dt = float(t[-1] - t[0]) / (len(t) - 1)  # the files print their times to 1e-5 d
    win = (t >= t_start_d - 1e-9) & (t < t_end_d - 1e-9)
    T = dt * int(win.sum())
    n_c = len(COMPONENTS)
    eff, q_e = samples.effluent[win, :n_c], samples.effluent[win, n_c]
    inf, q_i = samples.influent[win, :n_c], samples.influent[win, n_c]
    col = {n: samples.named[win, i] for i, n in enumerate(samples.output_names)}
    w = dict(ev.eqi_weights)
    out = {}
    qv = quality_variables(eff, asm1, ev.f_BOD_effluent)
    # the bypassed raw wastewater's BOD5 counts with the influent factor ("bypassed BOD5 adjusted")
    q_bp = col["Q_bypass"]
    bod_bypassed = quality_variables(inf, asm1, ev.f_BOD_influent)["BOD5"]
    bod_treated = ((qv["BOD5"] * q_e - quality_variables(inf, asm1, ev.f_BOD_effluent)["BOD5"] * q_bp)
                   / np.maximum(q_e - q_bp, 1e-9))
    qv["BOD5"] = (bod_treated * (q_e - q_bp) + bod_bypassed * q_bp) / q_e
    qi = quality_variables(inf, asm1, ev.f_BOD_influent)
    for name, v, q in (("EQI_kgPU_d", qv, q_e), ("IQI_kgPU_d", qi, q_i)):
        load = sum(w[k] * v[k] for k in ("TSS", "COD", "TKN", "S_NO", "BOD5"))
        out[name] = float(np.sum(load * q) * dt / (1000.0 * T))
    out["effluent_Q_m3_d"] = float(np.sum(q_e) * dt / T)
    for k in ("TSS", "COD", "TKN", "N_tot", "BOD5", "S_NH", "S_NO"):
        out[f"effluent_{k}_g_m3"] = float(np.sum(qv[k] * q_e) / np.sum(q_e))  # flow-weighted
    for k, label in (("S_NH", "SNH95_g_m3"), ("N_tot", "TN95_g_m3"), ("TSS", "TSS95_g_m3")):
        out[label] = float(np.percentile(qv[k], 95))
    for k, limit in ev.limits_g_m3:
        v = violations(qv[k], limit, dt)
        out[f"{k}_violation_percent"] = v["percent_of_time"]
    sludge_flow = samples.sludge[win, n_c] * samples.sludge[win, n_c + 1] / 1000.0  # kg SS/d
    inv = samples.column("TSS_inventory_kg")
    i0, i1 = int(np.argmax(win)), int(np.argmax(win)) + int(win.sum())
    change = (inv[min(i1, len(inv) - 1)] - inv[i0]) / T
    out["SP_disposal_flow_kgSS_d"] = float(np.sum(sludge_flow) * dt / T)
    out["SP_inventory_change_kgSS_d"] = float(change)
    out["SP_disposal_kgSS_d"] = out["SP_disposal_flow_kgSS_d"] + out["SP_inventory_change_kgSS_d"]
    out["SP_effluent_kgSS_d"] = float(np.sum(qv["TSS"] * q_e) * dt / (1000.0 * T))
    out["SP_total_kgSS_d"] = out["SP_disposal_kgSS_d"] + out["SP_effluent_kgSS_d"]
    V = line.volumes_m3
    n = int(win.sum())
    kla = np.column_stack([samples.column(f"KLa{k + 1}_d")[win] if f"KLa{k + 1}_d" in samples.output_names
                           else np.full(n, line.KLa_d[k]) for k in range(len(V))])  # [1/d] per sample
    q_w = samples.column("Q_w_m3_d")[win] if "Q_w_m3_d" in samples.output_names else np.full(n, line.Q_w_m3_d)
    out["AE_kWh_d"] = float(np.sum(line.S_O_sat / 1800.0 * kla @ np.asarray(V)) * dt / T)
    pf = dict(ev2.pump_kWh_m3)
    pumped = (pf["Q_a"] * line.Q_a_m3_d + pf["Q_r"] * line.Q_r_m3_d + pf["Q_w"] * q_w
              + pf["Q_pu"] * col["Q_pu"] + pf["Q_tu"] * col["Q_tu"] + pf["Q_do"] * col["Q_do"])
    out["PE_kWh_d"] = float(np.sum(pumped) * dt / T)
    mixed = (kla < ev.mixing_KLa_threshold_d) @ np.asarray(V)  # [m3] per sample
    out["ME_kWh_d"] = float(np.sum(24.0 * (ev.mixing_kW_m3 * mixed + ev2.digester_mixing_kW_m3 * V_digester_m3))
                            * dt / T)
    heat = ev2.water_heat_kJ_m3_K * (ev2.T_digester_C - col["T_sludge_fed"]) * col["Q_ad"] / 3600.0
    out["HE_kWh_d"] = float(np.sum(heat) * dt / T)
    for k in ("CH4_kg_d", "H2_kg_d", "CO2_kg_d"):
        out[k] = float(np.sum(col[k]) * dt / T)
    out["q_gas_m3_d"] = float(np.sum(col["q_gas"]) * dt / T)
    out["EC_kgCOD_d"] = carbon_kgCOD_d
    he_net = max(0.0, out["HE_kWh_d"] - ev2.methane_heat_kWh_kg * out["CH4_kg_d"])
    out["OCI"] = (out["AE_kWh_d"] + out["PE_kWh_d"] + ev2.oci_sludge_weight * out["SP_disposal_kgSS_d"]
                  + ev2.oci_carbon_weight * out["EC_kgCOD_d"] + out["ME_kWh_d"]
                  - ev2.oci_methane_weight * out["CH4_kg_d"] + he_net)
    out["OCI_SP_flow_only"] = out["OCI"] - ev2.oci_sludge_weight * out["SP_inventory_change_kgSS_d"]
    out["evaluated_days"] = T
    return out


def controller_performance(samples, *, t_start_d: float = 245.0, t_end_d: float = 609.0) -> dict:
    """The closed loop's controller-performance figures over [``t_start_d``, ``t_end_d``) as the ring
    test's sheets define them, from the 15-min samples (zero-order hold): of the DO error e = set-point
    - reading [g O2/m3] its mean, mean absolute value, IAE [g/m3 d], ISE [(g/m3)2 d], largest absolute
    value and standard deviation; of KLa4 [1/d] its range, its largest change in one sample, its mean and
    the standard deviation of its change from sample to sample; of Q_w [m3/d] its range and mean (a
    closed loop's run: its columns ``plant.bsm2.control.CONTROL_OUTPUT_NAMES``)."""
    t = samples.t_d
    dt = float(t[-1] - t[0]) / (len(t) - 1)
    win = (t >= t_start_d - 1e-9) & (t < t_end_d - 1e-9)
    e = samples.column("S_O4_error_g_m3")[win]
    kla4 = samples.column("KLa4_d")[win]
    q_w = samples.column("Q_w_m3_d")[win]
    step = np.diff(kla4)
    return {"DO_error_mean_g_m3": float(np.mean(e)), "DO_error_abs_mean_g_m3": float(np.mean(np.abs(e))),
            "DO_IAE_g_m3_d": float(np.sum(np.abs(e)) * dt), "DO_ISE_g2_m6_d": float(np.sum(e ** 2) * dt),
            "DO_error_max_g_m3": float(np.max(np.abs(e))), "DO_error_std_g_m3": float(np.std(e)),
            "KLa4_range_d": float(np.ptp(kla4)), "KLa4_max_step_d": float(np.max(np.abs(step))),
            "KLa4_mean_d": float(np.mean(kla4)), "KLa4_step_std_d": float(np.std(step)),
            "Q_w_range_m3_d": float(np.ptp(q_w)), "Q_w_mean_m3_d": float(np.mean(q_w))}
