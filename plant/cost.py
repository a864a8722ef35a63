"""Economic operation cost in EUR (the ITPI paper's reward), after Stare et al. (2007).

    OC [EUR/d] = p_E (AE + PE + ME) + p_SP SP + p_EC EC + EF
    EF [EUR/d] = Q_e/1000 * sum_j ( da_j C_j                          if C_j <= L_j
                                    da_j L_j + b0_j + db_j (C_j - L_j)  otherwise )

AE, PE, ME are the BSM1 energy rates [kWh/d] (KLa formula for aeration). Two forms (see
``../shared/refs/operation_cost.md`` section 2):
- ``consistent`` (default): SP from mass flows, (TSS_w Q_w + TSS_e Q_e)/1000 kg SS/d; N_tot
  limit 18 g N/m3 (BSM1); fines as in Stare et al.;
- ``authors``: as the ITPI authors' Modelica model: SP = TSS_w + TSS_e (concentrations taken as
  kg/d), N_tot limit 12 g N/m3, EF divided by 10.
A 15-min step's cost is the rate at the start of the step times the step length (zero-order hold,
as the BSM1 evaluation samples).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .components import IDX
from .evaluation import quality_variables, tss
from .parameters import EvaluationParameters, PlantParameters, _check_fields


@dataclass(frozen=True)
class Fine:
    """Effluent fine on one pollutant. da: EUR/kg below the limit; b0: EUR per 1000 m3 jump
    at the limit; db: EUR/kg above the limit; limit: g N/m3."""

    da: float
    b0: float
    db: float
    limit: float

    def __post_init__(self):
        _check_fields(self, nonnegative=("da", "b0", "db", "limit"))


@dataclass(frozen=True)
class CostParameters:
    """Prices and fines. price_energy_EUR_kWh (Stare et al. 2007: 0.1), price_sludge_EUR_kg
    (0.5 EUR/kg SS), price_carbon_EUR_kg (EUR/kg COD, unused in BSM1 default), fine_S_NH,
    fine_N_tot (``Fine``), form: 'consistent' or 'authors'."""

    price_energy_EUR_kWh: float = 0.1
    price_sludge_EUR_kg: float = 0.5
    price_carbon_EUR_kg: float = 0.0
    fine_S_NH: Fine = Fine(da=4.0, b0=2.7, db=12.0, limit=4.0)
    fine_N_tot: Fine = Fine(da=2.7, b0=1.4, db=8.1, limit=18.0)
    form: str = "consistent"

    def __post_init__(self):
        _check_fields(self, nonnegative=("price_energy_EUR_kWh", "price_sludge_EUR_kg",
                                         "price_carbon_EUR_kg"))
        if self.form not in ("consistent", "authors"):
            raise ValueError(f"CostParameters.form must be 'consistent' or 'authors', got {self.form!r}")

    @classmethod
    def authors(cls) -> "CostParameters":
        """The ITPI authors' form: N_tot limit 12 g N/m3, EF / 10, SP from concentrations."""
        return cls(fine_N_tot=Fine(da=2.7, b0=1.4, db=8.1, limit=12.0), form="authors")


def fine_rate(C: np.ndarray, Q_e: np.ndarray, fine: Fine) -> np.ndarray:
    """Fine [EUR/d] for effluent concentration C [g/m3] at effluent flow Q_e [m3/d]."""
    C = np.asarray(C, float)
    per_m3 = np.where(C <= fine.limit, fine.da * C,
                      fine.da * fine.limit + fine.b0 + fine.db * (C - fine.limit))
    return np.asarray(Q_e, float) / 1000.0 * per_m3


def cost_rates(effluent, Q_e, underflow, Q_w, Q_a, Q_r, KLa, cost: CostParameters | None = None,
               plant: PlantParameters | None = None, ev: EvaluationParameters | None = None) -> dict:
    """Operation-cost terms [EUR/d] of rows of samples (effluent, underflow: (n, 13) g/m3;
    flows (n,) m3/d; KLa (n, 5) 1/d). Returns energy, sludge, fines and total."""
    cost = cost or CostParameters()
    plant = plant or PlantParameters()
    ev = ev or EvaluationParameters()
    effluent, underflow = np.atleast_2d(effluent), np.atleast_2d(underflow)
    KLa = np.atleast_2d(KLa)
    V = np.asarray(plant.volumes_m3)
    pf = dict(ev.pump_kWh_m3)
    aeration = plant.S_O_sat / 1800.0 * (KLa @ V)                                # kWh/d
    pumping = pf["Q_a"] * Q_a + pf["Q_r"] * Q_r + pf["Q_w"] * Q_w                # kWh/d
    mixing = 24.0 * ev.mixing_kW_m3 * ((KLa < ev.mixing_KLa_threshold_d) @ V)   # kWh/d
    tss_w, tss_e = tss(underflow), tss(effluent)
    if cost.form == "consistent":
        sludge_kg_d = (tss_w * Q_w + tss_e * Q_e) / 1000.0
    else:
        sludge_kg_d = tss_w + tss_e
    qv = quality_variables(effluent, plant.asm1, ev.f_BOD_effluent)
    fines = fine_rate(effluent[:, IDX["S_NH"]], Q_e, cost.fine_S_NH) + \
        fine_rate(qv["N_tot"], Q_e, cost.fine_N_tot)
    if cost.form == "authors":
        fines = fines / 10.0
    energy = cost.price_energy_EUR_kWh * (aeration + pumping + mixing)
    sludge = cost.price_sludge_EUR_kg * sludge_kg_d
    return {"energy_EUR_d": energy, "sludge_EUR_d": sludge, "fines_EUR_d": fines,
            "total_EUR_d": energy + sludge + fines, "aeration_kWh_d": aeration,
            "pumping_kWh_d": pumping, "mixing_kWh_d": mixing, "sludge_kg_d": sludge_kg_d}


__all__ = ["CostParameters", "Fine", "cost_rates", "fine_rate"]


class StepCost:
    """Operation cost of one simulation step, for ``simulate(..., step_summary=StepCost())``.

    The step's cost [EUR] is the trapezoid of the cost rates at its start and end states, both
    with the operation in effect during the step (so an action is charged with what it causes).
    """

    def __init__(self, cost: CostParameters | None = None):
        self.cost = cost or CostParameters()

    def rates(self, sim, x, op, d) -> dict:
        from .components import N_COMP, N_PLANT_STATES
        u = sim.applied_inputs(x, op, d)[0]
        eff, und, _, _ = sim.model.streams(x[:N_PLANT_STATES], u, d)
        eff, und = np.asarray(eff).ravel(), np.asarray(und).ravel()
        r = cost_rates(eff[None, :N_COMP], eff[N_COMP], und[None, :N_COMP], u[2], u[0], u[1],
                       u[None, 3:8], self.cost, sim.params)
        return {k: float(np.asarray(v).ravel()[0]) for k, v in r.items()}

    def __call__(self, sim, x_prev, x_next, op, d0, d1, dt) -> dict:
        a, b = self.rates(sim, x_prev, op, d0), self.rates(sim, x_next, op, d1)
        out = {k.replace("_EUR_d", "_EUR"): 0.5 * (a[k] + b[k]) * dt for k in a if k.endswith("_EUR_d")}
        out["cost_EUR"] = out.pop("total_EUR")
        return out
