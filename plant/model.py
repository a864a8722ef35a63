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

from .components import (
    COMPONENTS,
    IDX,
    N_COMP,
    N_INFLUENT,
    N_LAYERS,
    N_PLANT_STATES,
    N_REACTOR_STATES,
    N_TANKS,
    PARTICULATE_IDX,
    SOLUBLE_IDX,
    SOLUBLES,
    TSS_COMPONENTS,
    X_TO_TSS,
)
from .parameters import ASM1Parameters, PlantParameters, SettlerParameters

# Plant inputs (manipulated and fixed flows): Q_a, Q_r, Q_w [m3/d], KLa1..KLa5 [1/d].
INPUT_NAMES = ("Q_a", "Q_r", "Q_w", "KLa1", "KLa2", "KLa3", "KLa4", "KLa5")
N_INPUTS = len(INPUT_NAMES)
N_PROCESSES = 8


def tss_of(c) -> ca.SX:
    """TSS [g SS/m3] of a 13-component concentration vector (0.75 * particulate COD)."""
    return X_TO_TSS * sum(c[IDX[name]] for name in TSS_COMPONENTS)


def asm1_process_rates(c, p: ASM1Parameters):
    """The 8 ASM1 process rates rho_1..rho_8 [g/(m3 d)] (BSM1 description eqs 1-8).

    As in the official implementation, the rates are evaluated on concentrations clipped at 0.
    """
    z = [ca.fmax(c[i], 0) for i in range(N_COMP)]
    S_S, X_S, X_BH, X_BA = z[IDX["S_S"]], z[IDX["X_S"]], z[IDX["X_BH"]], z[IDX["X_BA"]]
    S_O, S_NO, S_NH, S_ND, X_ND = (z[IDX[n]] for n in ("S_O", "S_NO", "S_NH", "S_ND", "X_ND"))
    monod_S = S_S / (p.K_S + S_S)
    sw_O = S_O / (p.K_OH + S_O)
    sw_anox = p.K_OH / (p.K_OH + S_O) * S_NO / (p.K_NO + S_NO)
    rho1 = p.mu_H * monod_S * sw_O * X_BH
    rho2 = p.mu_H * monod_S * sw_anox * p.eta_g * X_BH
    rho3 = p.mu_A * S_NH / (p.K_NH + S_NH) * S_O / (p.K_OA + S_O) * X_BA
    rho4 = p.b_H * X_BH
    rho5 = p.b_A * X_BA
    rho6 = p.k_a * S_ND * X_BH
    # X_S/X_BH / (K_X + X_S/X_BH) * X_BH written without dividing by a vanishing X_BH
    hydrolysis = p.k_h * X_S / (p.K_X * X_BH + X_S + 1e-30) * X_BH
    rho7 = hydrolysis * (sw_O + p.eta_h * sw_anox)
    rho8 = rho7 * X_ND / (X_S + 1e-30)
    return ca.vertcat(rho1, rho2, rho3, rho4, rho5, rho6, rho7, rho8)


def asm1_stoichiometry(p: ASM1Parameters) -> ca.DM:
    """Stoichiometric matrix nu [13 components x 8 processes]: r = nu @ rho (eqs 9-21)."""
    nu = ca.DM.zeros(N_COMP, N_PROCESSES)
    i = IDX
    Y_H, Y_A, f_P, i_XB, i_XP = p.Y_H, p.Y_A, p.f_P, p.i_XB, p.i_XP
    nu[i["S_S"], 0] = nu[i["S_S"], 1] = -1 / Y_H
    nu[i["S_S"], 6] = 1
    nu[i["X_S"], 3] = nu[i["X_S"], 4] = 1 - f_P
    nu[i["X_S"], 6] = -1
    nu[i["X_BH"], 0] = nu[i["X_BH"], 1] = 1
    nu[i["X_BH"], 3] = -1
    nu[i["X_BA"], 2] = 1
    nu[i["X_BA"], 4] = -1
    nu[i["X_P"], 3] = nu[i["X_P"], 4] = f_P
    nu[i["S_O"], 0] = -(1 - Y_H) / Y_H
    nu[i["S_O"], 2] = -(4.57 - Y_A) / Y_A
    nu[i["S_NO"], 1] = -(1 - Y_H) / (2.86 * Y_H)
    nu[i["S_NO"], 2] = 1 / Y_A
    nu[i["S_NH"], 0] = nu[i["S_NH"], 1] = -i_XB
    nu[i["S_NH"], 2] = -(i_XB + 1 / Y_A)
    nu[i["S_NH"], 5] = 1
    nu[i["S_ND"], 5] = -1
    nu[i["S_ND"], 7] = 1
    nu[i["X_ND"], 3] = nu[i["X_ND"], 4] = i_XB - f_P * i_XP
    nu[i["X_ND"], 7] = -1
    nu[i["S_ALK"], 0] = -i_XB / 14
    nu[i["S_ALK"], 1] = (1 - Y_H) / (14 * 2.86 * Y_H) - i_XB / 14
    nu[i["S_ALK"], 2] = -(i_XB / 14 + 1 / (7 * Y_A))
    nu[i["S_ALK"], 5] = 1 / 14
    return nu


def settling_velocity(X, X_min, p: SettlerParameters):
    """Takacs double-exponential settling velocity [m/d] of a layer with TSS X [g SS/m3]."""
    v = p.v0 * (ca.exp(-p.r_h * (X - X_min)) - ca.exp(-p.r_p * (X - X_min)))
    return ca.fmin(p.v0_max, ca.fmax(0, v))


def settler_rhs(X, Z, Q_f, Q_e, Q_u, TSS_f, Z_f, p: SettlerParameters):
    """Time derivatives of the settler layers (index 0 = top).

    X: list of layer TSS [g SS/m3]; Z: list (per layer) of lists of the 7 solubles [g/m3];
    Q_f, Q_e, Q_u: feed, effluent and underflow flows [m3/d]; TSS_f [g SS/m3], Z_f: feed.
    Returns (dX, dZ) with the same layout.
    """
    n, f, h, A = p.n_layers, p.feed_index_top, p.layer_height_m, p.area_m2
    v_up, v_dn = Q_e / A, Q_u / A
    vs = [settling_velocity(X[j], p.f_ns * TSS_f, p) for j in range(n)]
    flux = [vs[j] * X[j] for j in range(n)]
    J = []  # gravity flux from layer j to layer j+1 [g SS/(m2 d)]
    for j in range(n - 1):
        hindered = ca.fmin(flux[j], flux[j + 1])
        if j < f:  # clarification zone: hindering only where the layer below is above X_t
            J.append(ca.if_else(X[j + 1] <= p.X_t, flux[j], hindered))
        else:
            J.append(hindered)
    dX, dZ = [], []
    for j in range(n):
        if j < f:
            up = v_up * (X[j + 1] - X[j])
            dX.append((up + (J[j - 1] if j > 0 else 0) - J[j]) / h)
            dZ.append([v_up * (Z[j + 1][s] - Z[j][s]) / h for s in range(len(SOLUBLES))])
        elif j == f:
            dX.append((Q_f * TSS_f / A + J[j - 1] - J[j] - (v_up + v_dn) * X[j]) / h)
            dZ.append([(Q_f * Z_f[s] / A - (v_up + v_dn) * Z[j][s]) / h for s in range(len(SOLUBLES))])
        else:
            down = v_dn * (X[j - 1] - X[j])
            dX.append((down + J[j - 1] - (J[j] if j < n - 1 else 0)) / h)
            dZ.append([v_dn * (Z[j - 1][s] - Z[j][s]) / h for s in range(len(SOLUBLES))])
    return dX, dZ


def _settler_outflow(c5, TSS_f, X_layer, Z_layer):
    """Composition of a settler outflow: solubles of the layer, particulates scaled from tank 5."""
    out = [None] * N_COMP
    ratio = X_layer / (TSS_f + 1e-30)
    for k in PARTICULATE_IDX:
        out[k] = c5[k] * ratio
    for s, k in enumerate(SOLUBLE_IDX):
        out[k] = Z_layer[s]
    return ca.vertcat(*out)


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

    tanks = [x[k * N_COMP:(k + 1) * N_COMP] for k in range(N_TANKS)]
    X = [x[N_REACTOR_STATES + j] for j in range(N_LAYERS)]
    n_sol = len(SOLUBLES)
    base = N_REACTOR_STATES + N_LAYERS
    Z = [[x[base + j * n_sol + s] for s in range(n_sol)] for j in range(N_LAYERS)]

    c5 = tanks[-1]
    TSS_f = tss_of(c5)
    underflow = _settler_outflow(c5, TSS_f, X[-1], Z[-1])
    effluent = _settler_outflow(c5, TSS_f, X[0], Z[0])
    Q_u = Q_r + Q_w
    Q_f = Q_in + Q_r          # settler feed = flow leaving tank 5 minus the internal recycle
    Q_e = Q_f - Q_u

    nu = asm1_stoichiometry(asm)
    Q_tank = Q_in + Q_a + Q_r
    dx_tanks, rhos = [], []
    inflow = (Q_in * c_in + Q_a * c5 + Q_r * underflow) / Q_tank  # mixed inlet of tank 1
    for k in range(N_TANKS):
        V = params.volumes_m3[k]
        rho = asm1_process_rates(tanks[k], asm)
        rhos.append(rho)
        dc = Q_tank / V * (inflow - tanks[k]) + ca.mtimes(nu, rho)
        dc[IDX["S_O"]] += KLa[k] * (params.S_O_sat - tanks[k][IDX["S_O"]])
        dx_tanks.append(dc)
        inflow = tanks[k]

    Z_f = [c5[k] for k in SOLUBLE_IDX]
    dX, dZ = settler_rhs(X, Z, Q_f, Q_e, Q_u, TSS_f, Z_f, st)
    dx = ca.vertcat(*dx_tanks, *dX, *[dZ[j][s] for j in range(N_LAYERS) for s in range(n_sol)])

    rhs = ca.Function("bsm1_rhs", [x, u, d], [dx], ["x", "u", "d"], ["dx"])
    streams = ca.Function(
        "bsm1_streams", [x, u, d],
        [ca.vertcat(effluent, Q_e), ca.vertcat(underflow, Q_u), ca.vertcat(c5, Q_f),
         ca.horzcat(*rhos)],
        ["x", "u", "d"], ["effluent", "underflow", "feed", "rho"])
    return PlantModel(params=params, rhs=rhs, streams=streams, x=x, u=u, d=d, dx=dx)


__all__ = ["PlantModel", "build_plant_model", "INPUT_NAMES", "COMPONENTS",
           "asm1_process_rates", "asm1_stoichiometry", "tss_of", "settling_velocity"]
