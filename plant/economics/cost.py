"""Economic operation cost in EUR (the ITPI paper's reward), after Stare et al. (2007).

    OC [EUR/d] = p_E (AE + PE + ME) + p_SP SP + p_EC EC + EF
    EF [EUR/d] = Q_e/1000 * sum_j ( da_j C_j                          if C_j <= L_j
                                    da_j L_j + b0_j + db_j (C_j - L_j)  otherwise )

AE, PE, ME are the BSM1 energy rates [kWh/d] (KLa formula for aeration). Three named forms
(``COST_FORMS``; Stare et al. 2007 and the ITPI authors' public Modelica agent and operator models):
- ``consistent`` (default): SP from mass flows, (TSS_w Q_w + TSS_e Q_e)/1000 kg SS/d; N_tot
  limit 18 g N/m3 (BSM1); fines as in Stare et al.;
- ``authors_fines_div10``: what the ITPI authors' agent model computes: SP = (TSS_w + TSS_e)/1000
  (concentrations [g SS/m3] divided by 1000 and charged as kg SS/d, a few EUR/d), N_tot limit
  12 g N/m3, EF divided by 10; about 70 % of its cost is energy;
- ``authors_fines_undivided``: the same as the authors' operator model and the public Python port
  compute it: as above, but EF not divided.
A 15-min step's cost (``StepCost``) is the trapezoid of the cost rates at its start and end.

The energy price is a tariff (``plant.economics.tariff``): without one (``CostParameters.tariff`` None, the
default) it is the flat ``price_energy_EUR_kWh`` (a ``Flat`` tariff of that price gives the same numbers,
to the last bit). Under a time-varying tariff
(``TimeOfUse``, ``PriceSeries``) a step's energy cost is the exact integral of the price times the
trapezoid's power, linear in time between its values at the step's ends (``plant.economics.tariff.step_weights``);
sludge and fines stay the trapezoid of their rates. Every step also records the energy used
(``energy_kWh``, the trapezoid of the energy rates), so that the mean price paid of a run is its energy
bill over its energy used (``mean_price_paid_EUR_kWh``).

Choices made here: the tariff field is left out of a store key while it is None, so the keys
of runs made without a tariff are those of before; a tariff given replaces ``price_energy_EUR_kWh``
(it is set to None: one energy price in one place).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from plant.bsm1.evaluation import energy_rates_kWh_d, tkn
from plant.bsm1.layout import N_PLANT_STATES
from plant.bsm1.model import INPUT_NAMES
from plant.bsm1.parameters import EvaluationParameters, PlantParameters
from plant.economics.tariff import Flat, PriceSeries, TimeOfUse, implausible_price, step_weights
from plant.infrastructure.checks import check_fields
from plant.units.components import N_COMP
from plant.units.streams import component, tss

DEFAULT_ENERGY_PRICE_EUR_KWH = 0.1
"""The flat energy price of Stare et al. (2007) [EUR/kWh]."""


@dataclass(frozen=True)
class Fine:
    """Effluent fine on one pollutant.

    Attributes:
        da: Fine below the limit [EUR/kg].
        b0: Jump at the limit [EUR per 1000 m3].
        db: Fine above the limit [EUR/kg].
        limit: The limit [g N/m3].
    """

    da: float
    b0: float
    db: float
    limit: float

    def __post_init__(self):
        check_fields(self, nonnegative=("da", "b0", "db", "limit"))


@dataclass(frozen=True)
class CostParameters:
    """Prices and fines of the operation cost. ``CostParameters.of_form(name)`` gives each form with its
    own N_tot limit.

    Attributes:
        price_energy_EUR_kWh: The flat energy price [EUR/kWh] (Stare et al. 2007: 0.1); None where a
            ``tariff`` gives the price (a tariff given sets it to None: give it at its default or None).
        price_sludge_EUR_kg: The sludge disposal price [EUR/kg SS] (0.5).
        fine_S_NH: The effluent ammonium fine (``Fine``).
        fine_N_tot: The effluent total-nitrogen fine (``Fine``).
        form: One of ``COST_FORMS`` (see the module docstring).
        tariff: The energy price in time (``plant.economics.tariff.Flat``, ``TimeOfUse``, ``PriceSeries``), or None
            for the flat ``price_energy_EUR_kWh``.
        check_price: Refuse a flat price that is no plausible electricity price in EUR/kWh
            (``plant.economics.tariff.PLAUSIBLE_PRICE_EUR_KWH``; 0 is allowed: free energy); False takes it as it is
            (not part of the store key: it changes no number).
    """

    price_energy_EUR_kWh: float | None = DEFAULT_ENERGY_PRICE_EUR_KWH
    price_sludge_EUR_kg: float = 0.5
    fine_S_NH: Fine = Fine(da=4.0, b0=2.7, db=12.0, limit=4.0)
    fine_N_tot: Fine = Fine(da=2.7, b0=1.4, db=8.1, limit=18.0)
    form: str = "consistent"
    tariff: Flat | TimeOfUse | PriceSeries | None = field(default=None, metadata={"store_key": "unless_none"})
    check_price: bool = field(default=True, metadata={"store_key": False})

    def __post_init__(self):
        check_fields(self, nonnegative=("price_sludge_EUR_kg",))
        if self.tariff is not None:
            if not isinstance(self.tariff, (Flat, TimeOfUse, PriceSeries)):
                raise ValueError(f"CostParameters.tariff must be None, Flat, TimeOfUse or PriceSeries "
                                 f"(plant.economics.tariff), got {self.tariff!r}")
            if self.price_energy_EUR_kWh not in (None, DEFAULT_ENERGY_PRICE_EUR_KWH):
                raise ValueError(f"CostParameters: price_energy_EUR_kWh={self.price_energy_EUR_kWh!r} and tariff="
                                 f"{type(self.tariff).__name__}(...) both give the energy price; give one (a flat "
                                 "price: tariff=Flat(price_EUR_kWh))")
            object.__setattr__(self, "price_energy_EUR_kWh", None)
        elif self.price_energy_EUR_kWh is None:
            raise ValueError("CostParameters: price_energy_EUR_kWh is None and there is no tariff; give the energy "
                             "price [EUR/kWh] or a tariff")
        else:
            check_fields(self, nonnegative=("price_energy_EUR_kWh",))
            why = implausible_price(float(self.price_energy_EUR_kWh), "CostParameters.price_energy_EUR_kWh")
            if why is not None and self.price_energy_EUR_kWh != 0 and self.check_price:
                raise ValueError(f"{why} (check_price=False takes it as it is)")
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
    def energy_tariff(self) -> Flat | TimeOfUse | PriceSeries:
        """The tariff in effect: ``tariff``, or ``Flat(price_energy_EUR_kWh)`` without one."""
        return self.tariff if self.tariff is not None else Flat(self.price_energy_EUR_kWh)

    @property
    def flat_price_EUR_kWh(self) -> float | None:
        """The one energy price [EUR/kWh] of a flat tariff; None under a time-varying one."""
        if self.tariff is None:
            return self.price_energy_EUR_kWh
        return self.tariff.price_EUR_kWh if isinstance(self.tariff, Flat) else None

    @property
    def fines_divisor(self) -> float:
        """What the fines are divided by in this form, -."""
        return 10.0 if self.form == "authors_fines_div10" else 1.0

    def energy_price_text(self) -> str:
        """How energy is charged, for reports: 'at 0.1 EUR/kWh' (no tariff) or 'under the <tariff>'."""
        if self.tariff is None:
            return f"at {self.price_energy_EUR_kWh:g} EUR/kWh"
        return f"under the {self.tariff.describe()}"

    def describe(self) -> str:
        """One line naming the form and what sets it apart, for reports."""
        energy = (f"energy {self.price_energy_EUR_kWh:g} EUR/kWh" if self.tariff is None
                  else f"energy: {self.tariff.describe()}")
        return COST_FORMS[self.form] + (f"; N_tot fine limit {self.fine_N_tot.limit:g} g N/m3, {energy}, "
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
               ev: EvaluationParameters, smooth_width: float | None = None, xp=_Numeric,
               price_EUR_kWh=None) -> dict:
    """The operation-cost terms [EUR/d] -- the one place their formulas are, for numbers and symbols.

    effluent, underflow: 13-component concentrations [g/m3] (numpy rows or CasADi vectors); flows
    [m3/d]; KLa: the five tanks' KLa [1/d] indexable by tank; price_EUR_kWh: the energy price [EUR/kWh]
    (numbers or an expression), default the flat price of ``cost`` (a time-varying tariff has none: give
    it). Returns energy, sludge, fines, total [EUR/d] and the physical rates (aeration, pumping, mixing
    and their sum energy [kWh/d], sludge [kg SS/d]).
    """
    if price_EUR_kWh is None:
        price_EUR_kWh = cost.flat_price_EUR_kWh
        if price_EUR_kWh is None:
            raise ValueError(f"cost_terms: the cost has a time-varying tariff ({cost.tariff.describe()}) and these "
                             "terms take one energy price: give price_EUR_kWh (e.g. the tariff's price at the time)")
    aeration, pumping, mixing = energy_rates_kWh_d(KLa, Q_a, Q_r, Q_w, plant, ev, where=xp.where)
    tss_w, tss_e = tss(underflow), tss(effluent)
    if cost.form == "consistent":
        sludge_kg_d = (tss_w * Q_w + tss_e * Q_e) / 1000.0
    else:  # the authors' models: a sum of concentrations [g SS/m3] / 1000, charged as kg SS/d
        sludge_kg_d = (tss_w + tss_e) / 1000.0
    n_tot = tkn(effluent, plant.asm1) + component(effluent, "S_NO")
    fines = (fine_rate(component(effluent, "S_NH"), Q_e, cost.fine_S_NH, smooth_width, xp)
             + fine_rate(n_tot, Q_e, cost.fine_N_tot, smooth_width, xp)) / cost.fines_divisor
    energy_kWh_d = aeration + pumping + mixing
    energy = price_EUR_kWh * energy_kWh_d
    sludge = cost.price_sludge_EUR_kg * sludge_kg_d
    return {"energy_EUR_d": energy, "sludge_EUR_d": sludge, "fines_EUR_d": fines,
            "total_EUR_d": energy + sludge + fines, "aeration_kWh_d": aeration,
            "pumping_kWh_d": pumping, "mixing_kWh_d": mixing, "energy_kWh_d": energy_kWh_d,
            "sludge_kg_d": sludge_kg_d}


def cost_rates(effluent, Q_e, underflow, Q_w, Q_a, Q_r, KLa, cost: CostParameters | None = None,
               plant: PlantParameters | None = None, ev: EvaluationParameters | None = None, t_d=None) -> dict:
    """Operation-cost terms [EUR/d] of rows of samples (effluent, underflow: (n, 13) g/m3;
    flows (n,) m3/d; KLa (n, 5) 1/d). Returns energy, sludge, fines and total (see ``cost_terms``).
    t_d: the samples' times [d], for the tariff's price at each (needed under a time-varying tariff)."""
    cost = cost or CostParameters()
    price = None if t_d is None else cost.energy_tariff.price_at(np.asarray(t_d, float))
    effluent, underflow = np.atleast_2d(np.asarray(effluent, float)), np.atleast_2d(np.asarray(underflow, float))
    KLa = np.atleast_2d(np.asarray(KLa, float))
    flows = [np.asarray(q, float) for q in (Q_e, Q_w, Q_a, Q_r)]
    return cost_terms(effluent, flows[0], underflow, flows[1], flows[2], flows[3], KLa.T,
                      cost, plant or PlantParameters(), ev or EvaluationParameters(), price_EUR_kWh=price)


def plant_cost_rates(model, x, u, d, cost: CostParameters | None = None,
                     ev: EvaluationParameters | None = None, smooth_width: float | None = None,
                     price_EUR_kWh=None):
    """[energy, sludge, fines] cost rates [EUR/d] as CasADi expressions of the plant state x (145),
    inputs u (8, ``plant.bsm1.model.INPUT_NAMES``) and influent d (14), from the one plant model's streams;
    ``price_EUR_kWh`` (a number or a symbol) where the tariff varies in time, else the flat price."""
    terms = _plant_terms(model, x, u, d, cost, ev, smooth_width, price_EUR_kWh)
    return terms["energy_EUR_d"], terms["sludge_EUR_d"], terms["fines_EUR_d"]


def _plant_terms(model, x, u, d, cost, ev, smooth_width=None, price_EUR_kWh=None) -> dict:
    eff, und, _, _ = model.streams(x, u, d)
    inp = {name: u[i] for i, name in enumerate(INPUT_NAMES)}
    return cost_terms(eff[:N_COMP], eff[N_COMP], und[:N_COMP], inp["Q_w"], inp["Q_a"], inp["Q_r"],
                      [inp[f"KLa{k}"] for k in range(1, 6)], cost or CostParameters(), model.params,
                      ev or EvaluationParameters(), smooth_width, _Symbolic, price_EUR_kWh)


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


def _priced_rate_function(sim, cost: CostParameters, ev: EvaluationParameters | None = None) -> ca.Function:
    """CasADi Function (xs, op, d, price) -> [energy, sludge, fines, total] cost rates [EUR/d] at the
    energy price ``price`` [EUR/kWh] (``cost_rate_function`` with the price as an input)."""
    xs, op = ca.SX.sym("xs", sim.f.size1_in(0)), ca.SX.sym("op", sim.f.size1_in(1))
    d, price = ca.SX.sym("d", sim.f.size1_in(2)), ca.SX.sym("price")
    t = _plant_terms(sim.model, xs[:N_PLANT_STATES], sim.mv(xs, op, d), d, cost, ev, price_EUR_kWh=price)
    return ca.Function("priced_cost_rates", [xs, op, d, price], [ca.vertcat(t["energy_EUR_d"], t["sludge_EUR_d"],
                                                                           t["fines_EUR_d"], t["total_EUR_d"])],
                       ["xs", "op", "d", "price"], ["rates_EUR_d"])


def _step_parts_function(sim, cost: CostParameters, ev: EvaluationParameters | None = None) -> ca.Function:
    """CasADi Function (x0, x1, op, d0, d1, dt, w) -> [energy, sludge, fines, total] [EUR] and energy
    [kWh] of one step. Under a flat tariff (w unused) the four cost terms are those of
    ``step_cost_function(cost_rate_function(sim, cost))``, the same expressions to the last bit; under a
    time-varying one the energy cost is (w0 E0 + w1 E1) dt with the energy rates E [kWh/d] at the step's
    ends and the weights w [EUR/kWh] of ``plant.economics.tariff.step_weights``."""
    xs0, xs1 = ca.SX.sym("x0", sim.f.size1_in(0)), ca.SX.sym("x1", sim.f.size1_in(0))
    op = ca.SX.sym("op", sim.f.size1_in(1))
    d0, d1 = ca.SX.sym("d0", sim.f.size1_in(2)), ca.SX.sym("d1", sim.f.size1_in(2))
    dt, w = ca.SX.sym("dt"), ca.SX.sym("w", 2)
    flat = cost.flat_price_EUR_kWh is not None

    def ends(xs, d):
        terms = _plant_terms(sim.model, xs[:N_PLANT_STATES], sim.mv(xs, op, d), d, cost, ev,
                             price_EUR_kWh=None if flat else 1.0)
        return terms["energy_EUR_d"], terms["sludge_EUR_d"], terms["fines_EUR_d"], terms["energy_kWh_d"]

    (e0, s0, f0, k0), (e1, s1, f1, k1) = ends(xs0, d0), ends(xs1, d1)
    kWh = 0.5 * (k0 + k1) * dt
    if flat:  # as step_cost_function: the trapezoid of the rate vector [energy, sludge, fines, total]
        r = 0.5 * (ca.vertcat(e0, s0, f0, e0 + s0 + f0) + ca.vertcat(e1, s1, f1, e1 + s1 + f1)) * dt
        out = ca.vertcat(r, kWh)
    else:
        energy = (w[0] * k0 + w[1] * k1) * dt
        sludge, fines = 0.5 * (s0 + s1) * dt, 0.5 * (f0 + f1) * dt
        out = ca.vertcat(energy, sludge, fines, energy + sludge + fines, kWh)
    return ca.Function("step_cost_parts", [xs0, xs1, op, d0, d1, dt, w], [out],
                       ["x0", "x1", "op", "d0", "d1", "dt", "w"], ["EUR_kWh"])


class StepCost:
    """Operation cost of one simulation step, for ``simulate(..., step_summary=StepCost())``.

    The step's cost [EUR] is the trapezoid of the cost rates at its start and end states, both
    with the operation in effect during the step (so an action is charged with what it causes);
    under a time-varying tariff its energy term is the integral of the price times the trapezoid's
    power (the module docstring). Each step also gives the energy used, ``energy_kWh`` [kWh].
    The rates come from one CasADi Function per simulator; a step is one call of it on preallocated
    arrays (both ends in one evaluation). The series of a run is ``simulate(...).steps`` (the loop
    records every step's summary). The loop passes the step's start time ``t_d`` [d] (needed by a
    time-varying tariff) and calls ``check_span`` before the first step.
    """

    TERMS = ("energy_EUR", "sludge_EUR", "fines_EUR", "cost_EUR")
    ENERGY_USED = "energy_kWh"

    def __init__(self, cost: CostParameters | None = None):
        self.cost = cost or CostParameters()
        self._tariff = None if self.cost.flat_price_EUR_kWh is not None else self.cost.tariff
        self._keys = self.TERMS + (self.ENERGY_USED,)
        self._sim, self._step, self._rate_sim, self._rate_fn = None, None, None, None

    def __getstate__(self):  # the CasADi functions and buffers are rebuilt where needed
        return {"cost": self.cost}

    def __setstate__(self, state):
        self.__init__(state["cost"])

    def _function(self, sim):
        if sim is not self._sim:  # built once per simulator
            self._sim = sim
            fn = _step_parts_function(sim, self.cost)
            args = [np.zeros(fn.size1_in(i)) for i in range(fn.n_in())]
            out = np.zeros(fn.size1_out(0))
            buf, ev = fn.buffer()
            for i, a in enumerate(args):
                buf.set_arg(i, memoryview(a))
            buf.set_res(0, memoryview(out))
            self._step = (fn, buf, ev, args, out)
        return self._step

    def rates(self, sim, x, op, d, t_d: float | None = None) -> np.ndarray:
        """[energy, sludge, fines, total] cost rates [EUR/d] at system state x (at time t_d [d]: needed
        under a time-varying tariff, for its price then)."""
        if sim is not self._rate_sim:
            self._rate_sim = sim
            self._rate_fn = (cost_rate_function(sim, self.cost) if self._tariff is None
                             else _priced_rate_function(sim, self.cost))
        if self._tariff is None:
            return np.asarray(self._rate_fn(x, op, d)).ravel()
        if t_d is None:
            raise ValueError(f"StepCost.rates: the tariff varies in time ({self._tariff.describe()}); give t_d [d]")
        return np.asarray(self._rate_fn(x, op, d, self._tariff.price_at(float(t_d)))).ravel()

    def check_span(self, t0_d: float, t1_d: float) -> None:
        """Refuse, before a run, a span from t0_d to t1_d [d] that the tariff does not cover (a price series)."""
        self.cost.energy_tariff.check_span(t0_d, t1_d)

    def __call__(self, sim, x_prev, x_next, op, d0, d1, dt, *, t_d: float | None = None) -> dict:
        _, _, ev, (a_x0, a_x1, a_op, a_d0, a_d1, a_dt, a_w), out = self._function(sim)
        a_x0[:], a_x1[:], a_op[:], a_d0[:], a_d1[:], a_dt[0] = x_prev, x_next, op, d0, d1, dt
        if self._tariff is not None:
            if t_d is None:
                raise ValueError(f"StepCost: the tariff varies in time ({self._tariff.describe()}); the step's "
                                 "start time t_d [d] is needed (simulate passes it)")
            a_w[:] = step_weights(self._tariff, float(t_d), float(dt))
        ev()
        return dict(zip(self._keys, out.tolist(), strict=True))


def mean_price_paid_EUR_kWh(steps: dict) -> float:
    """Mean energy price paid [EUR/kWh] of a run: its energy bill over its energy used, from the
    per-step series of ``StepCost`` (``result.steps``: energy_EUR and energy_kWh)."""
    if "energy_EUR" not in steps or StepCost.ENERGY_USED not in steps:
        raise ValueError(f"mean_price_paid_EUR_kWh: the step series need 'energy_EUR' and "
                         f"'{StepCost.ENERGY_USED}' (runs with StepCost); got {sorted(steps)}")
    used = float(np.sum(steps[StepCost.ENERGY_USED]))
    if not (math.isfinite(used) and used > 0):
        raise ValueError(f"mean_price_paid_EUR_kWh: the energy used must be > 0 kWh, got {used:.6g}")
    return float(np.sum(steps["energy_EUR"])) / used


def cost_shares(energy, sludge, fines) -> dict:
    """Shares [-] of energy, sludge and fines in the total of the given costs (EUR or EUR/d)."""
    total = float(energy) + float(sludge) + float(fines)
    if not total > 0:
        raise ValueError(f"cost_shares: the total cost must be > 0, got {total:.6g}")
    return {"energy": float(energy) / total, "sludge": float(sludge) / total, "fines": float(fines) / total}


__all__ = ["CostParameters", "Fine", "COST_FORMS", "DEFAULT_ENERGY_PRICE_EUR_KWH", "cost_shares", "cost_rates",
           "cost_terms", "fine_rate", "cost_rate_function", "step_cost_function", "mean_price_paid_EUR_kWh",
           "plant_cost_rates", "StepCost"]
