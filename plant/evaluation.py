"""The BSM1 (2008) performance assessment, computed as the official perf_plant.m computes it.

Inputs are 15-min samples (zero-order hold): at each sample time t_k the effluent and underflow
compositions and flows, the plant inputs and the influent. Integrals over [t_start, t_end) are
sums of sample * dt. Units: concentrations g/m3, flows m3/d, EQI/IQI kg PU/d, energies kWh/d,
sludge kg SS/d.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .components import IDX, N_COMP, TSS_COMPONENTS, X_TO_TSS
from .parameters import EvaluationParameters, PlantParameters


def _get(c, name):
    """Component ``name`` of numpy rows (last axis) or of a CasADi column vector."""
    i = IDX[name]
    return c[..., i] if isinstance(c, np.ndarray) else c[i]


def tss(c: np.ndarray) -> np.ndarray:
    """TSS [g SS/m3] of rows of 13-component concentrations."""
    return X_TO_TSS * sum(_get(c, n) for n in TSS_COMPONENTS)


def cod(c):
    """Total COD [g COD/m3]."""
    return sum(_get(c, n) for n in ("S_I", "S_S", "X_I", "X_S", "X_BH", "X_BA", "X_P"))


def tkn(c, asm1):
    """Kjeldahl nitrogen [g N/m3] (numpy rows or a CasADi vector)."""
    return (_get(c, "S_NH") + _get(c, "S_ND") + _get(c, "X_ND")
            + asm1.i_XB * (_get(c, "X_BH") + _get(c, "X_BA"))
            + asm1.i_XP * (_get(c, "X_P") + _get(c, "X_I")))


def bod5(c, asm1, factor):
    """BOD5 [g/m3] with the effluent (0.25) or influent (0.65) factor."""
    return factor * (c[..., IDX["S_S"]] + c[..., IDX["X_S"]]
                     + (1 - asm1.f_P) * (c[..., IDX["X_BH"]] + c[..., IDX["X_BA"]]))


def quality_variables(c: np.ndarray, asm1, bod_factor: float) -> dict:
    """Composite variables of a stream: TSS, COD, TKN, N_tot, BOD5, S_NH, S_NO [g/m3]."""
    t = tkn(c, asm1)
    return {"TSS": tss(c), "COD": cod(c), "TKN": t, "N_tot": t + c[..., IDX["S_NO"]],
            "BOD5": bod5(c, asm1, bod_factor), "S_NH": c[..., IDX["S_NH"]], "S_NO": c[..., IDX["S_NO"]]}


def energy_rates_kWh_d(KLa, Q_a, Q_r, Q_w, plant: PlantParameters, ev: EvaluationParameters,
                       where=np.where) -> tuple:
    """(aeration, pumping, mixing) energy rates [kWh/d] (BSM1 2008): the one place these formulas are.

    KLa: the five tanks' KLa [1/d], indexable by tank (k = 0..4) -- columns of numpy rows or CasADi
    scalars; Q_a, Q_r, Q_w [m3/d]; ``where``: ``np.where`` for numbers, ``casadi.if_else`` for symbols.
    """
    V = plant.volumes_m3
    aeration = plant.S_O_sat / 1800.0 * sum(V[k] * KLa[k] for k in range(len(V)))   # S_O_sat/(1.8*1000) * V KLa
    pf = dict(ev.pump_kWh_m3)
    pumping = pf["Q_a"] * Q_a + pf["Q_r"] * Q_r + pf["Q_w"] * Q_w
    mixing = 24.0 * ev.mixing_kW_m3 * sum(where(KLa[k] < ev.mixing_KLa_threshold_d, V[k], 0.0)
                                          for k in range(len(V)))
    return aeration, pumping, mixing


def quality_index(c, Q, dt, asm1, ev: EvaluationParameters, bod_factor) -> float:
    """EQI or IQI [kg PU/d]: weighted pollution load averaged over the window."""
    qv = quality_variables(c, asm1, bod_factor)
    w = dict(ev.eqi_weights)
    load = sum(w[k] * qv[k] for k in ("TSS", "COD", "TKN", "S_NO", "BOD5"))
    T = dt * len(Q)
    return float(np.sum(load * Q) * dt / (1000.0 * T))


def violations(values: np.ndarray, limit: float, dt: float) -> dict:
    """Time above ``limit`` (strictly): days, percent of the window and number of occurrences."""
    above = values > limit
    n_occ = int(np.sum(above[1:] & ~above[:-1]) + (1 if above.size and above[0] else 0))
    time_d = float(np.sum(above) * dt)
    return {"time_d": time_d, "percent_of_time": 100.0 * time_d / (dt * values.size),
            "occurrences": n_occ}


@dataclass
class EvaluationInput:
    """Samples at t_k, k over the evaluation window (rows aligned).

    effluent, underflow: (n, 13) g/m3; Q_e, Q_w, Q_r, Q_a: (n,) m3/d; KLa: (n, 5) 1/d;
    influent: (n, 14); tss_inventory_start_kg, tss_inventory_end_kg: TSS mass in reactors and
    settler at the window's start and end [kg SS]; dt: sample interval [d].
    """

    effluent: np.ndarray
    underflow: np.ndarray
    Q_e: np.ndarray
    Q_w: np.ndarray
    Q_r: np.ndarray
    Q_a: np.ndarray
    KLa: np.ndarray
    influent: np.ndarray
    tss_inventory_start_kg: float
    tss_inventory_end_kg: float
    dt: float


def assess(inp: EvaluationInput, plant: PlantParameters | None = None,
           ev: EvaluationParameters | None = None) -> dict:
    """The BSM1 performance criteria of one evaluation window (keys as in the reference file)."""
    plant = plant or PlantParameters()
    ev = ev or EvaluationParameters()
    asm1, dt = plant.asm1, inp.dt
    T = dt * inp.Q_e.size
    c_in, Q_in = inp.influent[:, :N_COMP], inp.influent[:, N_COMP]
    out: dict = {}

    Qe_sum = np.sum(inp.Q_e)
    qv = quality_variables(inp.effluent, asm1, ev.f_BOD_effluent)
    avg = {name: float(np.sum(inp.effluent[:, IDX[name]] * inp.Q_e) / Qe_sum)
           for name in ("S_I", "S_S", "X_I", "X_S", "X_BH", "X_BA", "X_P", "S_O", "S_NO", "S_NH",
                        "S_ND", "X_ND", "S_ALK")}
    for name, key in (("TSS", "TSS"), ("TKN", "TKN"), ("N_tot", "N_tot"), ("COD", "COD_tot"),
                      ("BOD5", "BOD5")):
        avg[key] = float(np.sum(qv[name] * inp.Q_e) / Qe_sum)
    avg["Q"] = float(np.mean(inp.Q_e))
    out["effluent_avg"] = avg
    loads = {}
    for name, key in (("S_NH", "S_NH"), ("S_NO", "S_NO"), ("TSS", "TSS"), ("TKN", "TKN"),
                      ("N_tot", "N_tot"), ("COD", "COD_tot"), ("BOD5", "BOD5")):
        loads[key] = float(np.sum(qv[name] * inp.Q_e) * dt / (1000.0 * T))
    out["effluent_load_kg_d"] = loads

    out["IQI_kgPU_d"] = quality_index(c_in, Q_in, dt, asm1, ev, ev.f_BOD_influent)
    out["EQI_kgPU_d"] = quality_index(inp.effluent, inp.Q_e, dt, asm1, ev, ev.f_BOD_effluent)

    tss_w = tss(inp.underflow)
    wasted_kg = float(np.sum(tss_w * inp.Q_w) * dt / 1000.0)
    sp = (inp.tss_inventory_end_kg - inp.tss_inventory_start_kg + wasted_kg) / T
    out["SP_sludge_for_disposal_kg_d"] = sp
    to_eff = float(np.sum(qv["TSS"] * inp.Q_e) * dt / 1000.0) / T
    out["sludge_to_effluent_kg_d"] = to_eff
    out["SP_total_kg_d"] = sp + to_eff

    aeration, pumping, mixing = energy_rates_kWh_d(inp.KLa.T, inp.Q_a, inp.Q_r, inp.Q_w, plant, ev)
    out["AE_kWh_d"] = float(np.sum(aeration) * dt / T)
    out["PE_kWh_d"] = float(np.sum(pumping) * dt / T)
    out["ME_kWh_d"] = float(np.sum(mixing) * dt / T)
    out["EC_kgCOD_d"] = 0.0
    out["OCI"] = (out["AE_kWh_d"] + out["PE_kWh_d"] + ev.oci_sludge_weight * sp
                  + ev.oci_carbon_weight * out["EC_kgCOD_d"] + out["ME_kWh_d"])

    series = {"N_tot": qv["N_tot"], "COD_tot": qv["COD"], "S_NH": qv["S_NH"], "TSS": qv["TSS"],
              "BOD5": qv["BOD5"]}
    limit_key = {"N_tot": "N_tot", "COD_tot": "COD", "S_NH": "S_NH", "TSS": "TSS", "BOD5": "BOD5"}
    limits = dict(ev.limits_g_m3)
    out["violations"] = {k: {"limit": limits[limit_key[k]], **violations(v, limits[limit_key[k]], dt)}
                         for k, v in series.items()}
    out["percentile95"] = {k: float(np.percentile(series[k], 95, method="hazen"))
                           for k in ("S_NH", "N_tot", "TSS")}
    out["Q_a_mean_m3_d"] = float(np.mean(inp.Q_a))
    out["KLa5_mean_d"] = float(np.mean(inp.KLa[:, 4]))
    return out


def influent_statistics(c_in: np.ndarray, Q_in: np.ndarray) -> dict:
    """Flow-weighted mean concentrations [g/m3] and Q mean/min/max [m3/d] of influent samples."""
    asm1 = PlantParameters().asm1
    qv = quality_variables(c_in, asm1, 0.65)
    w = Q_in / Q_in.sum()
    stats = {name: float(np.sum(c_in[:, IDX[name]] * w))
             for name in ("S_I", "S_S", "X_I", "X_S", "X_BH", "S_NH", "S_ND", "X_ND")}
    for name in ("TSS", "COD", "TKN", "BOD5"):
        stats[name] = float(np.sum(qv[name] * w))
    stats.update(Q_mean=float(Q_in.mean()), Q_min=float(Q_in.min()), Q_max=float(Q_in.max()))
    return stats


__all__ = ["assess", "EvaluationInput", "quality_variables", "tss", "cod", "tkn", "bod5", "energy_rates_kWh_d",
           "violations", "influent_statistics"]
