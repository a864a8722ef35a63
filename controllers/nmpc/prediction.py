"""The NMPC's prediction model: a reduction of the one BSM1 plant model, derived symbolically from
``model.rhs`` and ``model.streams`` (no second copy of the kinetics); see ``controllers.nmpc`` for the
reduction's choices."""
from __future__ import annotations

import casadi as ca

from plant.components import (
    IDX,
    N_COMP,
    N_LAYERS,
    N_PLANT_STATES,
    N_TANKS,
    PARTICULATES,
    SOLUBLES,
    reactor_index,
    settler_soluble_index,
    settler_tss_index,
)
from plant.cost import CostParameters, plant_cost_rates
from plant.evaluation import tkn
from plant.loops import pi_law
from plant.model import INPUT_NAMES, N_INFLUENT, N_INPUTS
from plant.parameters import SettlerParameters

_DO5 = reactor_index(5, "S_O")
_U = {name: i for i, name in enumerate(INPUT_NAMES)}
SETTLER_KEPT = ("S_NO", "S_NH", "S_ND")
"""Settler solubles kept dynamic: the ones the effluent fines see (N_tot = S_NO + TKN)."""
SETTLER_KEPT_LAYERS = tuple(range(SettlerParameters().feed_index_top + 1))
"""Layers (from the top) kept dynamic: the feed layer and the clarification zone above it. Solubles
only advect, so these do not depend on the layers below; the return sludge takes tank-5 solubles."""
STATE_INDICES = tuple([reactor_index(t, c) for t in range(1, N_TANKS + 1) for c in SOLUBLES
                       if not (t == 5 and c == "S_O")]
                      + [settler_soluble_index(j, c) for j in SETTLER_KEPT_LAYERS for c in SETTLER_KEPT])
"""Plant-state indices of the prediction model's 49 states."""


def _frozen_indices() -> list[int]:
    idx = [reactor_index(t, c) for t in range(1, N_TANKS + 1) for c in PARTICULATES]
    return idx + [settler_tss_index(j) for j in range(N_LAYERS)]


FROZEN_INDICES = tuple(_frozen_indices())


def reduced_model(model, cost: CostParameters, smoothing: float, nitrate_loop=None):
    """CasADi Function (z[50], sp, p_frozen[40], u[8], d[14]) -> (dz/dt, cost rate [EUR/d],
    effluent S_NH, N_tot [g/m3], Q_e [m3/d], KLa5 [1/d]) of the reduced prediction model.

    z = the 49 plant states of STATE_INDICES and the integral of the nitrate PI loop, which sets
    Q_a as in the plant (``nitrate_loop``: its PIParameters and set-point; None holds u's Q_a).
    Under a tariff that varies in time (``cost.flat_price_EUR_kWh`` None) d has a 15th entry, the
    energy price [EUR/kWh] at that time, so the plan sees the price over its horizon.
    """
    z = ca.SX.sym("z", len(STATE_INDICES) + 1)
    sp = ca.SX.sym("sp")
    pf = ca.SX.sym("p", len(FROZEN_INDICES))
    u = ca.SX.sym("u", N_INPUTS)
    priced = cost.flat_price_EUR_kWh is None  # a tariff that varies in time: its price is an input
    d_in = ca.SX.sym("d", N_INFLUENT + (1 if priced else 0))
    d, price = d_in[:N_INFLUENT], (d_in[N_INFLUENT] if priced else None)
    x = ca.SX.zeros(N_PLANT_STATES)
    for k, i in enumerate(STATE_INDICES):
        x[i] = z[k]
    x[_DO5] = sp
    for k, i in enumerate(FROZEN_INDICES):
        x[i] = pf[k]
    for j in range(N_LAYERS):  # settler as a splitter for the solubles not kept
        for c in SOLUBLES:
            if c not in SETTLER_KEPT or j not in SETTLER_KEPT_LAYERS:
                x[settler_soluble_index(j, c)] = x[reactor_index(5, c)]
    if nitrate_loop is not None:
        pi, no_sp = nitrate_loop
        q_a, d_int = pi_law(no_sp, x[reactor_index(2, "S_NO")], z[-1], pi)
    else:
        q_a, d_int = u[_U["Q_a"]], 0

    def inputs(kla5):  # u with Q_a from the loop and KLa5 replaced
        return ca.vertcat(*[q_a if n == "Q_a" else kla5 if n == "KLa5" else u[_U[n]] for n in INPUT_NAMES])

    f0 = model.rhs(x, inputs(0), d)[_DO5]
    kla5 = -f0 / (model.params.S_O_sat - sp)  # holds dS_O5/dt = 0
    uk = inputs(kla5)
    dz = ca.vertcat(model.rhs(x, uk, d)[list(STATE_INDICES)], d_int)
    energy, sludge, fines = plant_cost_rates(model, x, uk, d, cost, smooth_width=smoothing, price_EUR_kWh=price)
    eff = model.streams(x, uk, d)[0]
    n_tot = tkn(eff[:N_COMP], model.params.asm1) + eff[IDX["S_NO"]]
    return ca.Function("nmpc_model", [z, sp, pf, u, d_in],
                       [dz, energy + sludge + fines, eff[IDX["S_NH"]], n_tot, eff[N_COMP], kla5],
                       ["z", "sp", "p", "u", "d"], ["dz", "cost_rate", "S_NH_e", "N_tot_e", "Q_e", "KLa5"])


__all__ = ["reduced_model", "STATE_INDICES", "FROZEN_INDICES", "SETTLER_KEPT", "SETTLER_KEPT_LAYERS"]
