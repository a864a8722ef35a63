"""The BSM1 (2008) performance assessment, computed as the official perf_plant.m computes it.

Inputs are 15-min samples (zero-order hold): at each sample time t_k the effluent and underflow
compositions and flows, the plant inputs and the influent. Integrals over [t_start, t_end) are
sums of sample * dt. Units: concentrations g/m3, flows m3/d, EQI/IQI kg PU/d, energies kWh/d,
sludge kg SS/d.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from plant.bsm1.layout import N_PLANT_STATES
from plant.bsm1.model import INPUT_NAMES
from plant.bsm1.parameters import EvaluationParameters, PlantParameters
from plant.infrastructure.casadi_calls import map_rows
from plant.units.components import IDX, N_COMP
from plant.units.streams import component, tss

if TYPE_CHECKING:
    from plant.bsm1.simulator import Simulator
    from plant.simulation.result import SimulationResult


def cod(c):
    """Total COD [g COD/m3]."""
    return sum(component(c, n) for n in ("S_I", "S_S", "X_I", "X_S", "X_BH", "X_BA", "X_P"))


def tkn(c, asm1):
    """Kjeldahl nitrogen [g N/m3] (numpy rows or a CasADi vector)."""
    return (component(c, "S_NH") + component(c, "S_ND") + component(c, "X_ND")
            + asm1.i_XB * (component(c, "X_BH") + component(c, "X_BA"))
            + asm1.i_XP * (component(c, "X_P") + component(c, "X_I")))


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


__all__ = ["assess", "EvaluationInput", "quality_variables", "cod", "tkn", "bod5", "energy_rates_kWh_d",
           "violations", "influent_statistics", "stream_samples", "tss_inventory_kg", "evaluate"]


def stream_samples(sim: Simulator, result: SimulationResult, k0: int, k1: int):
    """Effluent and underflow compositions with flows at samples k0..k1-1 (each (n, 14))."""
    eff, und = map_rows(sim.model.streams, result.states[k0:k1, :N_PLANT_STATES], result.inputs[k0:k1],
                        result.influent[k0:k1], outputs=(0, 1))
    return eff, und


def tss_inventory_kg(sim: Simulator, x: np.ndarray) -> float:
    """TSS mass [kg SS] in the reactors and the settler for plant/system state ``x``."""
    p = sim.params
    c = x[:5 * N_COMP].reshape(5, N_COMP)
    reactors = float(np.sum(tss(c) * np.asarray(p.volumes_m3)))
    st = p.settler
    settler = float(np.sum(x[5 * N_COMP:5 * N_COMP + st.n_layers]) * st.area_m2 * st.layer_height_m)
    return (reactors + settler) / 1000.0


def evaluate(sim: Simulator, result: SimulationResult, t_start_d: float, t_end_d: float) -> dict:
    """BSM1 performance criteria over samples with t in [t_start_d, t_end_d)."""
    k0, k1 = result.index_of(t_start_d), result.index_of(t_end_d)
    if k1 <= k0:
        raise ValueError(f"evaluate: empty window [{t_start_d}, {t_end_d}) d")
    eff, und = stream_samples(sim, result, k0, k1)
    U = result.inputs[k0:k1]
    inp = EvaluationInput(
        effluent=eff[:, :N_COMP], underflow=und[:, :N_COMP], Q_e=eff[:, N_COMP],
        Q_w=U[:, INPUT_NAMES.index("Q_w")], Q_r=U[:, INPUT_NAMES.index("Q_r")],
        Q_a=U[:, INPUT_NAMES.index("Q_a")], KLa=U[:, [INPUT_NAMES.index(f"KLa{j}") for j in range(1, 6)]],
        influent=result.influent[k0:k1],
        tss_inventory_start_kg=tss_inventory_kg(sim, result.states[k0]),
        tss_inventory_end_kg=tss_inventory_kg(sim, result.states[k1]), dt=result.dt_d)
    return assess(inp, sim.params)
