"""The activated-sludge line both plants run: ASM1 reactors in series and a layered Takacs settler.

The line's state is tank-major (13 ASM1 components per reactor), then the TSS of each settler layer
(top first), then the 7 solubles of each layer (layer-major). Tank 1 takes the line's inflow, the
internal recycle Q_a from the last tank and the return sludge Q_r from the settler's bottom; the last
tank feeds the settler, whose outflows take their particulate fractions from that feed
(``plant.units.settler``). BSM1 runs the line at its own sizes (``plant.bsm1.model``); BSM2 at its
sizes and at the temperature of each reactor (``plant.bsm2.system``): the two plants differ in what
they hand ``line_rhs`` (kinetics, KLa and oxygen saturation per tank), not in the line's equations.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from plant.units.asm1 import asm1_process_rates, asm1_stoichiometry
from plant.units.components import IDX, N_COMP, SOLUBLE_IDX, SOLUBLES
from plant.units.settler import SettlerParameters, settler_outflow, settler_rhs
from plant.units.streams import tss


@dataclass(frozen=True)
class LineState:
    """The line's state unpacked into its parts, and the settler's outflows it implies (CasADi
    expressions).

    Attributes:
        tanks: Per reactor, its 13 concentrations [g/m3].
        X: Per settler layer (top first), its TSS [g SS/m3].
        Z: Per settler layer, its 7 solubles [g/m3] (``plant.units.components.SOLUBLES``).
        feed: The last reactor's concentrations, the settler's feed.
        TSS_feed: The feed's TSS [g SS/m3].
        underflow: The bottom layer's outflow (13 concentrations).
        effluent: The top layer's outflow (13 concentrations).
    """

    tanks: list
    X: list
    Z: list
    feed: object
    TSS_feed: object
    underflow: object
    effluent: object


def line_state_size(n_tanks: int, n_layers: int) -> int:
    """The length of the line's state with ``n_tanks`` reactors and ``n_layers`` settler layers."""
    return n_tanks * N_COMP + n_layers * (1 + len(SOLUBLES))


def unpack_line(x, n_tanks: int, n_layers: int) -> LineState:
    """The parts of the line's state ``x`` (symbolic) and the settler outflows they give."""
    n_sol = len(SOLUBLES)
    tanks = [x[k * N_COMP:(k + 1) * N_COMP] for k in range(n_tanks)]
    reactors = n_tanks * N_COMP
    X = [x[reactors + j] for j in range(n_layers)]
    base = reactors + n_layers
    Z = [[x[base + j * n_sol + s] for s in range(n_sol)] for j in range(n_layers)]
    feed = tanks[-1]
    TSS_f = tss(feed)
    return LineState(tanks, X, Z, feed, TSS_f, settler_outflow(feed, TSS_f, X[-1], Z[-1]),
                     settler_outflow(feed, TSS_f, X[0], Z[0]))


def line_rhs(line: LineState, c_in, Q_in, Q_a, Q_r, Q_w, volumes_m3, kinetics, kla, S_O_sat,
             settler: SettlerParameters) -> tuple:
    """(dx, rho): the line's time derivatives [state units/d] in its state's order, and the ASM1
    process rates of each reactor (8 x n_tanks).

    ``c_in`` [g/m3] at ``Q_in`` [m3/d]: the line's inflow; ``Q_a``, ``Q_r``, ``Q_w`` [m3/d]: internal
    recycle, return and waste sludge; per reactor: ``volumes_m3``, ``kinetics`` (ASM1 parameters, or
    their expressions at the reactor's temperature), ``kla`` [1/d] and ``S_O_sat`` [g O2/m3]."""
    Q_f, Q_e, Q_u = line_flows(Q_in, Q_r, Q_w)
    nu = asm1_stoichiometry(kinetics[0])  # the stoichiometry does not move with temperature
    Q_tank = Q_in + Q_a + Q_r
    dx_tanks, rhos = [], []
    inflow = (Q_in * c_in + Q_a * line.feed + Q_r * line.underflow) / Q_tank  # mixed inlet of tank 1
    for k, tank in enumerate(line.tanks):
        rho = asm1_process_rates(tank, kinetics[k])
        rhos.append(rho)
        dc = Q_tank / volumes_m3[k] * (inflow - tank) + ca.mtimes(nu, rho)
        dc[IDX["S_O"]] += kla[k] * (S_O_sat[k] - tank[IDX["S_O"]])
        dx_tanks.append(dc)
        inflow = tank
    Z_f = [line.feed[k] for k in SOLUBLE_IDX]
    dX, dZ = settler_rhs(line.X, line.Z, Q_f, Q_e, Q_u, line.TSS_feed, Z_f, settler)
    n_sol = len(SOLUBLES)
    dx = ca.vertcat(*dx_tanks, *dX, *[dZ[j][s] for j in range(len(line.X)) for s in range(n_sol)])
    return dx, ca.horzcat(*rhos)


def line_flows(Q_in, Q_r, Q_w) -> tuple:
    """(Q_f, Q_e, Q_u) [m3/d]: the settler's feed (the flow leaving the last tank minus the internal
    recycle), effluent and underflow for the line's inflow ``Q_in``."""
    Q_u = Q_r + Q_w
    Q_f = Q_in + Q_r
    return Q_f, Q_f - Q_u, Q_u


__all__ = ["LineState", "line_state_size", "unpack_line", "line_rhs", "line_flows"]
