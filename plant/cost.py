"""Economic operation cost in EUR (the ITPI paper's reward), after Stare et al. (2007).

    OC [EUR/d] = p_E (AE + PE + ME) + p_SP SP + p_EC EC + EF
    EF [EUR/d] = Q_e/1000 * sum_j ( da_j C_j                          if C_j <= L_j
                                    da_j L_j + b0_j + db_j (C_j - L_j)  otherwise )

AE, PE, ME are the BSM1 energy rates [kWh/d] (KLa formula for aeration). Three named forms
(``COST_FORMS``; ``../shared/refs/operation_cost.md`` section 2):
- ``consistent`` (default): SP from mass flows, (TSS_w Q_w + TSS_e Q_e)/1000 kg SS/d; N_tot
  limit 18 g N/m3 (BSM1); fines as in Stare et al.;
- ``authors_fines_div10``: what the ITPI authors' agent model computes: SP = (TSS_w + TSS_e)/1000
  (concentrations [g SS/m3] divided by 1000 and charged as kg SS/d, a few EUR/d), N_tot limit
  12 g N/m3, EF divided by 10; about 70 % of its cost is energy;
- ``authors_fines_undivided``: the same as the authors' operator model and the public Python port
  compute it: as above, but EF not divided.
A 15-min step's cost (``StepCost``) is the trapezoid of the cost rates at its start and end.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .components import N_COMP, N_PLANT_STATES
from .evaluation import _get, energy_rates_kWh_d, tkn, tss
from .model import INPUT_NAMES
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
    (0.5 EUR/kg SS), fine_S_NH,
    fine_N_tot (``Fine``), form: one of ``COST_FORMS`` (see the module docstring).
    ``CostParameters.of_form(name)`` gives each form with its own N_tot limit."""

    price_energy_EUR_kWh: float = 0.1
    price_sludge_EUR_kg: float = 0.5
    fine_S_NH: Fine = Fine(da=4.0, b0=2.7, db=12.0, limit=4.0)
    fine_N_tot: Fine = Fine(da=2.7, b0=1.4, db=8.1, limit=18.0)
    form: str = "consistent"

    def __post_init__(self):
        _check_fields(self, nonnegative=("price_energy_EUR_kWh", "price_sludge_EUR_kg"))
        if self.form not in COST_FORMS:
            raise ValueError(f"CostParameters.form: unknown cost form {self.form!r}; expected one of "
                             f"{list(COST_FORMS)}")

    @classmethod
    def of_form(cls, form: str) -> CostParameters:
        """The default prices of ``form`` (one of ``COST_FORMS``); the authors' forms put the N_tot
        fine limit at 12 g N/m3, as their model does."""
        if form not in COST_FORMS:
            raise ValueError(f"unknown cost form {form!r}; expected one of {list(COST_FORMS)}")
        if form == "consistent":
            return cls()
        return cls(fine_N_tot=Fine(da=2.7, b0=1.4, db=8.1, limit=12.0), form=form)

    @classmethod
    def authors(cls) -> CostParameters:
        """The ITPI authors' agent-model form (``authors_fines_div10``)."""
        return cls.of_form("authors_fines_div10")

    @property
    def fines_divisor(self) -> float:
        """What the fines are divided by in this form, -."""
        return 10.0 if self.form == "authors_fines_div10" else 1.0

    def describe(self) -> str:
        """One line naming the form and what sets it apart, for reports."""
        return COST_FORMS[self.form] + (f"; N_tot fine limit {self.fine_N_tot.limit:g} g N/m3, "
                                        f"energy {self.price_energy_EUR_kWh:g} EUR/kWh, "
                                        f"sludge {self.price_sludge_EUR_kg:g} EUR/kg SS")


COST_FORMS = {
    "consistent": "consistent form (sludge from mass flows, fines as Stare et al. 2007)",
    "authors_fines_div10": "ITPI authors' agent model (sludge (TSS_w + TSS_e)/1000, fines / 10)",
    "authors_fines_undivided": "ITPI authors' operator model and Python port (sludge (TSS_w + TSS_e)/1000, "
                               "fines undivided)",
}
"""The cost forms by name, with a one-line description each."""


class _Numeric:
    """The operations the cost terms need, for numbers (numpy)."""
    where, fmax, log1p, exp, fabs = np.where, np.maximum, np.log1p, np.exp, np.abs


class _Symbolic:
    """The same operations for CasADi expressions."""
    where, fmax, log1p, exp, fabs = ca.if_else, ca.fmax, ca.log1p, ca.exp, ca.fabs


def fine_rate(C, Q_e, fine: Fine, smooth_width: float | None = None, xp=_Numeric):
    """Fine [EUR/d] for effluent concentration C [g/m3] at effluent flow Q_e [m3/d].

    With ``smooth_width`` [g/m3] the kink and the jump at the limit are smoothed (softplus and
    logistic over that width) for gradient-based optimisers. ``xp``: ``_Numeric`` or ``_Symbolic``.
    """
    if smooth_width is None:
        per_m3 = xp.where(C <= fine.limit, fine.da * C, fine.da * fine.limit + fine.b0 + fine.db * (C - fine.limit))
    else:
        z = (C - fine.limit) / smooth_width
        softplus = smooth_width * (xp.fmax(z, 0) + xp.log1p(xp.exp(-xp.fabs(z))))
        per_m3 = fine.da * C + (fine.db - fine.da) * softplus + fine.b0 / (1 + xp.exp(-z))
    return Q_e / 1000.0 * per_m3


def cost_terms(effluent, Q_e, underflow, Q_w, Q_a, Q_r, KLa, cost: CostParameters, plant: PlantParameters,
               ev: EvaluationParameters, smooth_width: float | None = None, xp=_Numeric) -> dict:
    """The operation-cost terms [EUR/d] -- the one place their formulas are, for numbers and symbols.

    effluent, underflow: 13-component concentrations [g/m3] (numpy rows or CasADi vectors); flows
    [m3/d]; KLa: the five tanks' KLa [1/d] indexable by tank. Returns energy, sludge, fines, total
    [EUR/d] and the physical rates (aeration, pumping, mixing [kWh/d], sludge [kg SS/d]).
    """
    aeration, pumping, mixing = energy_rates_kWh_d(KLa, Q_a, Q_r, Q_w, plant, ev, where=xp.where)
    tss_w, tss_e = tss(underflow), tss(effluent)
    if cost.form == "consistent":
        sludge_kg_d = (tss_w * Q_w + tss_e * Q_e) / 1000.0
    else:  # the authors' models: a sum of concentrations [g SS/m3] / 1000, charged as kg SS/d
        sludge_kg_d = (tss_w + tss_e) / 1000.0
    n_tot = tkn(effluent, plant.asm1) + _get(effluent, "S_NO")
    fines = (fine_rate(_get(effluent, "S_NH"), Q_e, cost.fine_S_NH, smooth_width, xp)
             + fine_rate(n_tot, Q_e, cost.fine_N_tot, smooth_width, xp)) / cost.fines_divisor
    energy = cost.price_energy_EUR_kWh * (aeration + pumping + mixing)
    sludge = cost.price_sludge_EUR_kg * sludge_kg_d
    return {"energy_EUR_d": energy, "sludge_EUR_d": sludge, "fines_EUR_d": fines,
            "total_EUR_d": energy + sludge + fines, "aeration_kWh_d": aeration,
            "pumping_kWh_d": pumping, "mixing_kWh_d": mixing, "sludge_kg_d": sludge_kg_d}


def cost_rates(effluent, Q_e, underflow, Q_w, Q_a, Q_r, KLa, cost: CostParameters | None = None,
               plant: PlantParameters | None = None, ev: EvaluationParameters | None = None) -> dict:
    """Operation-cost terms [EUR/d] of rows of samples (effluent, underflow: (n, 13) g/m3;
    flows (n,) m3/d; KLa (n, 5) 1/d). Returns energy, sludge, fines and total (see ``cost_terms``)."""
    effluent, underflow = np.atleast_2d(np.asarray(effluent, float)), np.atleast_2d(np.asarray(underflow, float))
    KLa = np.atleast_2d(np.asarray(KLa, float))
    flows = [np.asarray(q, float) for q in (Q_e, Q_w, Q_a, Q_r)]
    return cost_terms(effluent, flows[0], underflow, flows[1], flows[2], flows[3], KLa.T,
                      cost or CostParameters(), plant or PlantParameters(), ev or EvaluationParameters())


def plant_cost_rates(model, x, u, d, cost: CostParameters | None = None,
                     ev: EvaluationParameters | None = None, smooth_width: float | None = None):
    """[energy, sludge, fines] cost rates [EUR/d] as CasADi expressions of the plant state x (145),
    inputs u (8, ``plant.model.INPUT_NAMES``) and influent d (14), from the one plant model's streams."""
    eff, und, _, _ = model.streams(x, u, d)
    inp = {name: u[i] for i, name in enumerate(INPUT_NAMES)}
    terms = cost_terms(eff[:N_COMP], eff[N_COMP], und[:N_COMP], inp["Q_w"], inp["Q_a"], inp["Q_r"],
                       [inp[f"KLa{k}"] for k in range(1, 6)], cost or CostParameters(), model.params,
                       ev or EvaluationParameters(), smooth_width, _Symbolic)
    return terms["energy_EUR_d"], terms["sludge_EUR_d"], terms["fines_EUR_d"]


def cost_rate_function(sim, cost: CostParameters | None = None, ev: EvaluationParameters | None = None):
    """CasADi Function (xs, op, d) -> [energy, sludge, fines, total] cost rates [EUR/d] of the
    integrated system ``sim``: the same terms as ``cost_rates``, built from the one plant model."""
    xs = ca.SX.sym("xs", sim.f.size1_in(0))
    op = ca.SX.sym("op", sim.f.size1_in(1))
    d = ca.SX.sym("d", sim.f.size1_in(2))
    energy, sludge, fines = plant_cost_rates(sim.model, xs[:N_PLANT_STATES], sim.mv(xs, op, d), d, cost, ev)
    return ca.Function("cost_rates", [xs, op, d], [ca.vertcat(energy, sludge, fines, energy + sludge + fines)],
                       ["xs", "op", "d"], ["rates_EUR_d"])


def step_cost_function(rates: ca.Function) -> ca.Function:
    """CasADi Function (x0, x1, op, d0, d1, dt) -> [energy, sludge, fines, total] [EUR] of one step:
    the trapezoid of the cost rates ``rates`` (``cost_rate_function``) at the step's start (x0, d0)
    and end (x1, d1), both with the operation op in effect during the step."""
    x0, x1 = ca.SX.sym("x0", rates.size1_in(0)), ca.SX.sym("x1", rates.size1_in(0))
    op = ca.SX.sym("op", rates.size1_in(1))
    d0, d1 = ca.SX.sym("d0", rates.size1_in(2)), ca.SX.sym("d1", rates.size1_in(2))
    dt = ca.SX.sym("dt")
    r = 0.5 * (rates(x0, op, d0) + rates(x1, op, d1)) * dt
    return ca.Function("step_cost", [x0, x1, op, d0, d1, dt], [r], ["x0", "x1", "op", "d0", "d1", "dt"], ["EUR"])


class StepCost:
    """Operation cost of one simulation step, for ``simulate(..., step_summary=StepCost())``.

    The step's cost [EUR] is the trapezoid of the cost rates at its start and end states, both
    with the operation in effect during the step (so an action is charged with what it causes).
    The rates come from one CasADi Function per simulator (``cost_rate_function``); a step is one
    call of ``step_cost_function`` on preallocated arrays (both ends in one evaluation). The series
    of a run is ``simulate(...).steps`` (the loop records every step's summary).
    """

    TERMS = ("energy_EUR", "sludge_EUR", "fines_EUR", "cost_EUR")

    def __init__(self, cost: CostParameters | None = None):
        self.cost = cost or CostParameters()
        self._sim, self._fn, self._step = None, None, None

    def __getstate__(self):  # the CasADi functions and buffers are rebuilt where needed
        return {"cost": self.cost}

    def __setstate__(self, state):
        self.__init__(state["cost"])

    def _function(self, sim):
        if sim is not self._sim:  # built once per simulator
            self._sim, self._fn = sim, cost_rate_function(sim, self.cost)
            fn = step_cost_function(self._fn)
            args = [np.zeros(fn.size1_in(i)) for i in range(fn.n_in())]
            out = np.zeros(fn.size1_out(0))
            buf, ev = fn.buffer()
            for i, a in enumerate(args):
                buf.set_arg(i, memoryview(a))
            buf.set_res(0, memoryview(out))
            self._step = (fn, buf, ev, args, out)
        return self._fn

    def rates(self, sim, x, op, d) -> np.ndarray:
        """[energy, sludge, fines, total] cost rates [EUR/d] at system state x."""
        return np.asarray(self._function(sim)(x, op, d)).ravel()

    def __call__(self, sim, x_prev, x_next, op, d0, d1, dt) -> dict:
        self._function(sim)
        _, _, ev, (a_x0, a_x1, a_op, a_d0, a_d1, a_dt), out = self._step
        a_x0[:], a_x1[:], a_op[:], a_d0[:], a_d1[:], a_dt[0] = x_prev, x_next, op, d0, d1, dt
        ev()
        return dict(zip(self.TERMS, out.tolist(), strict=True))


def cost_shares(energy, sludge, fines) -> dict:
    """Shares [-] of energy, sludge and fines in the total of the given costs (EUR or EUR/d)."""
    total = float(energy) + float(sludge) + float(fines)
    if not total > 0:
        raise ValueError(f"cost_shares: the total cost must be > 0, got {total:.6g}")
    return {"energy": float(energy) / total, "sludge": float(sludge) / total, "fines": float(fines) / total}


__all__ = ["CostParameters", "Fine", "COST_FORMS", "cost_shares", "cost_rates", "cost_terms", "fine_rate",
           "cost_rate_function", "step_cost_function",
           "plant_cost_rates", "StepCost"]
