"""The NMPC's prediction model: a reduction of the one BSM1 plant model, derived symbolically from
``model.rhs`` and ``model.streams`` (no second copy of the kinetics); see ``controllers.nmpc`` for the
reduction's choices."""
from __future__ import annotations

import casadi as ca

from plant.bsm1.evaluation import tkn
from plant.bsm1.layout import (
    N_LAYERS,
    N_PLANT_STATES,
    N_TANKS,
    reactor_index,
    settler_soluble_index,
    settler_tss_index,
)
from plant.bsm1.model import INPUT_NAMES, N_INPUTS
from plant.economics.cost import CostParameters, plant_cost_rates
from plant.instrumentation.loops import pi_law
from plant.units.components import IDX, N_COMP, N_INFLUENT, PARTICULATES, SOLUBLES
from plant.units.settler import SettlerParameters

DO5_INDEX = reactor_index(5, "S_O")
"""The index of the tank-5 DO [g O2/m3] in the plant state."""
_U = {name: i for i, name in enumerate(INPUT_NAMES)}
SETTLER_KEPT = ("S_NO", "S_NH", "S_ND")
"""Settler solubles kept dynamic: the ones the effluent fines see (N_tot = S_NO + TKN)."""
SETTLER_KEPT_LAYERS = tuple(range(SettlerParameters().feed_index_top + 1))
"""Layers (from the top) kept dynamic: the feed layer and the clarification zone above it. Solubles
only advect, so these do not depend on the layers below; the return sludge takes tank-5 solubles."""
def state_indices(do_tanks=(5,)) -> tuple:
    """Plant-state indices of the prediction model's dynamic states: every reactor soluble but the S_O of
    the tanks in ``do_tanks`` (held at their set-points), and the settler solubles kept."""
    held = {reactor_index(t, "S_O") for t in do_tanks}
    return tuple([reactor_index(t, c) for t in range(1, N_TANKS + 1) for c in SOLUBLES
                  if reactor_index(t, c) not in held]
                 + [settler_soluble_index(j, c) for j in SETTLER_KEPT_LAYERS for c in SETTLER_KEPT])


STATE_INDICES = state_indices((5,))
"""Plant-state indices of the one-handle prediction model's 49 states."""


def _frozen_indices() -> list[int]:
    idx = [reactor_index(t, c) for t in range(1, N_TANKS + 1) for c in PARTICULATES]
    return idx + [settler_tss_index(j) for j in range(N_LAYERS)]


FROZEN_INDICES = tuple(_frozen_indices())


def reduced_model(model, cost: CostParameters, smoothing: float, nitrate_loop=None, do_tanks=(5,),
                  free_q_a: bool = False):
    """CasADi Function (z, sp, p_frozen[40], u[8], d[14]) -> (dz/dt, cost rate [EUR/d], effluent S_NH,
    N_tot [g/m3], Q_e [m3/d], KLa of the ``do_tanks`` [1/d]) of the reduced prediction model.

    z = the plant states of ``state_indices(do_tanks)`` (49 for tank 5 alone) and the integral of the
    nitrate PI loop, which sets Q_a as in the plant (``nitrate_loop``: its PIParameters and set-point;
    None holds u's Q_a). sp = the DO set-points of the ``do_tanks`` [g O2/m3], each tank's S_O held at it
    and its KLa the value that holds it (the O2 balance is affine in KLa), then, with ``free_q_a``, Q_a
    [m3/d] itself (the nitrate loop then off). Under a tariff that varies in time
    (``cost.flat_price_EUR_kWh`` None) d has a 15th entry, the energy price [EUR/kWh] at that time, so the
    plan sees the price over its horizon.
    """
    indices = state_indices(do_tanks)
    z = ca.SX.sym("z", len(indices) + 1)
    sp = ca.SX.sym("sp", len(do_tanks) + (1 if free_q_a else 0))
    pf = ca.SX.sym("p", len(FROZEN_INDICES))
    u = ca.SX.sym("u", N_INPUTS)
    priced = cost.flat_price_EUR_kWh is None  # a tariff that varies in time: its price is an input
    d_in = ca.SX.sym("d", N_INFLUENT + (1 if priced else 0))
    d, price = d_in[:N_INFLUENT], (d_in[N_INFLUENT] if priced else None)
    x = ca.SX.zeros(N_PLANT_STATES)
    for k, i in enumerate(indices):
        x[i] = z[k]
    held = [reactor_index(t, "S_O") for t in do_tanks]
    for k, i in enumerate(held):
        x[i] = sp[k]
    for k, i in enumerate(FROZEN_INDICES):
        x[i] = pf[k]
    for j in range(N_LAYERS):  # settler as a splitter for the solubles not kept
        for c in SOLUBLES:
            if c not in SETTLER_KEPT or j not in SETTLER_KEPT_LAYERS:
                x[settler_soluble_index(j, c)] = x[reactor_index(5, c)]
    if free_q_a:
        q_a, d_int = sp[len(do_tanks)], 0
    elif nitrate_loop is not None:
        pi, no_sp = nitrate_loop
        q_a, d_int = pi_law(no_sp, x[reactor_index(2, "S_NO")], z[-1], pi)
    else:
        q_a, d_int = u[_U["Q_a"]], 0
    kla_names = [f"KLa{t}" for t in do_tanks]

    def inputs(klas):  # u with Q_a from the loop (or the plan) and the held tanks' KLa replaced
        return ca.vertcat(*[q_a if n == "Q_a" else klas[kla_names.index(n)] if n in kla_names else u[_U[n]]
                            for n in INPUT_NAMES])

    f0 = model.rhs(x, inputs([0] * len(do_tanks)), d)
    klas = [-f0[i] / (model.params.S_O_sat - sp[k]) for k, i in enumerate(held)]  # each holds dS_O/dt = 0
    uk = inputs(klas)
    dz = ca.vertcat(model.rhs(x, uk, d)[list(indices)], d_int)
    energy, sludge, fines = plant_cost_rates(model, x, uk, d, cost, smooth_width=smoothing, price_EUR_kWh=price)
    eff = model.streams(x, uk, d)[0]
    n_tot = tkn(eff[:N_COMP], model.params.asm1) + eff[IDX["S_NO"]]
    return ca.Function("nmpc_model", [z, sp, pf, u, d_in],
                       [dz, energy + sludge + fines, eff[IDX["S_NH"]], n_tot, eff[N_COMP], ca.vertcat(*klas)],
                       ["z", "sp", "p", "u", "d"], ["dz", "cost_rate", "S_NH_e", "N_tot_e", "Q_e", "KLa"])


__all__ = ["reduced_model", "state_indices", "STATE_INDICES", "FROZEN_INDICES", "SETTLER_KEPT", "SETTLER_KEPT_LAYERS"]
