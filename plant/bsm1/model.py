"""The BSM1 plant as one set of CasADi symbolic expressions.

Five ASM1 reactors in series (tanks 1-2 anoxic, 3-5 aerated through KLa), the internal recycle
Q_a from tank 5 to tank 1, and the 10-layer Takacs secondary settler with the return sludge Q_r
to tank 1 and the waste sludge Q_w. The equations are those of the BSM1 description (Alex et al.
2008, eqs 1-46) and of the official Matlab implementation (asm1.c, settler1d.c): rates are computed
on concentrations clipped at zero, the settler carries TSS and the 7 solubles per layer, and the
particulate fractions of the settler outflows are those of the settler feed (tank 5).

The model is built once (``build_plant_model``) and shared by the simulator and the NMPC through
the CasADi Functions it holds.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from plant.bsm1.layout import N_LAYERS, N_PLANT_STATES, N_TANKS
from plant.bsm1.parameters import PlantParameters
from plant.units.activated_sludge import line_flows, line_rhs, unpack_line
from plant.units.components import (
    N_COMP,
    N_INFLUENT,
)

# Plant inputs (manipulated and fixed flows): Q_a, Q_r, Q_w [m3/d], KLa1..KLa5 [1/d].
INPUT_NAMES = ("Q_a", "Q_r", "Q_w", "KLa1", "KLa2", "KLa3", "KLa4", "KLa5")
N_INPUTS = len(INPUT_NAMES)




@dataclass(frozen=True)
class PlantModel:
    """The symbolic BSM1 plant and the CasADi Functions built from it.

    rhs(x[145], u[8], d[14]) -> dx [state units per d]: the plant's ODE right-hand side.
      x: reactor states (5 x 13, tank-major) then settler TSS (10 layers, top first) and settler
      solubles (10 layers x 7); u: Q_a, Q_r, Q_w [m3/d], KLa1..5 [1/d]; d: influent (13
      components [g/m3, S_ALK mol/m3] and Q_in [m3/d]).
    streams(x, u, d) -> (effluent[14], underflow[14], tank5[14], rho[8x5]): effluent and
      underflow compositions with their flows [m3/d] last, and the process rates per tank.
    """

    params: PlantParameters
    rhs: ca.Function
    streams: ca.Function
    x: ca.SX
    u: ca.SX
    d: ca.SX
    dx: ca.SX


def build_plant_model(params: PlantParameters | None = None) -> PlantModel:
    """Build the symbolic BSM1 plant for ``params`` (default: the BSM1 reference plant)."""
    params = params or PlantParameters()
    asm, st = params.asm1, params.settler
    if st.n_layers != N_LAYERS:
        raise ValueError(f"SettlerParameters.n_layers: the state layout has {N_LAYERS} layers, "
                         f"got {st.n_layers}")
    x = ca.SX.sym("x", N_PLANT_STATES)
    u = ca.SX.sym("u", len(INPUT_NAMES))
    d = ca.SX.sym("d", N_INFLUENT)
    Q_a, Q_r, Q_w = u[0], u[1], u[2]
    KLa = [u[3 + k] for k in range(N_TANKS)]
    c_in, Q_in = d[:N_COMP], d[N_COMP]

    line = unpack_line(x, N_TANKS, N_LAYERS)
    Q_f, Q_e, Q_u = line_flows(Q_in, Q_r, Q_w)
    n = N_TANKS
    dx, rho = line_rhs(line, c_in, Q_in, Q_a, Q_r, Q_w, params.volumes_m3, [asm] * n, KLa, [params.S_O_sat] * n, st)

    rhs = ca.Function("bsm1_rhs", [x, u, d], [dx], ["x", "u", "d"], ["dx"])
    streams = ca.Function(
        "bsm1_streams", [x, u, d],
        [ca.vertcat(line.effluent, Q_e), ca.vertcat(line.underflow, Q_u), ca.vertcat(line.feed, Q_f), rho],
        ["x", "u", "d"], ["effluent", "underflow", "feed", "rho"])
    return PlantModel(params=params, rhs=rhs, streams=streams, x=x, u=u, d=d, dx=dx)


__all__ = ["PlantModel", "build_plant_model", "INPUT_NAMES"]
