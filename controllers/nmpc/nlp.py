"""The NMPC's optimal-control problem, transcribed for IPOPT: Radau IIA collocation of the reduced
prediction model over the horizon, the set-point blocked into moves, soft effluent constraints by
slacks, a move penalty; built once per controller (``transcribe``), then solved every decision with
new parameters (start state, frozen particulates, inputs, forecast, the set-point in effect)."""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from plant.economics.cost import CostParameters
from plant.infrastructure import jit as plant_jit

from .prediction import FROZEN_INDICES
from .settings import Q_A_SCALE_M3_D, NMPCSettings


@dataclass
class TranscribedNLP:
    """The built NLP: ``solver`` (cold start) and ``warm_solver`` (warm start from the previous
    multipliers), the block ``sizes`` of the decision vector (z, sp, sl) and constraints (g, path),
    the variable and constraint ``bounds``, the collocation ``times`` [d from the decision] and
    whether the solver's functions were JIT-compiled (``jit_used``)."""

    solver: ca.Function
    warm_solver: ca.Function
    sizes: dict
    bounds: dict
    times: np.ndarray
    jit_used: bool


def _radau(degree: int):
    """Collocation points tau (with 0 first), derivative matrix D[j, i] = l_j'(tau_i), quadrature b."""
    tau = np.r_[0.0, ca.collocation_points(degree, "radau")]
    n = tau.size
    D = np.zeros((n, n))
    for j in range(n):
        others = np.delete(tau, j)
        coeff = np.poly(others) / np.prod(tau[j] - others)
        D[j] = np.polyval(np.polyder(coeff), tau)
    inner = tau[1:]
    b = np.zeros(degree)
    for j in range(degree):
        others = np.delete(inner, j)
        coeff = np.poly(others) / np.prod(inner[j] - others)
        b[j] = np.polyval(np.polyint(coeff), 1.0)
    return tau, D, b


def transcribe(fn: ca.Function, settings: NMPCSettings, cost: CostParameters, ipopt_options: dict,
               jit: bool, expand: bool = False) -> TranscribedNLP:
    """The NLP of ``settings`` on the reduced model ``fn`` (``prediction.reduced_model``) with the fines
    and limits of ``cost``; ``ipopt_options`` override the defaults; ``jit`` compiles it where a C
    compiler is found; ``expand`` expands its MX graph (the mapped elements) to SX before IPOPT
    differentiates it (the same problem; ``python -m experiments.benchmark --nmpc`` times both)."""
    s = settings
    nz, deg, N = fn.size1_in(0), s.degree, s.n_elements
    n_sp, n_do = fn.size1_in(1), fn.size1_out(5)  # the handles per move: DO set-points, then Q_a
    tau, D, b = _radau(deg)
    elements = _element_function(fn, s, cost, D, b).map(N)
    nlp = _horizon_nlp(elements, s, nz, n_sp, n_do, fn.size1_in(4))
    solver, warm_solver, jit_used = _solvers(nlp, s, ipopt_options, jit, expand)
    n_z = nz * deg * N
    sizes = dict(z=n_z, sp=n_sp * s.n_moves, sl=2 * N, g=nz * deg * N, path=(2 + n_do) * deg * N, n_sp=n_sp)
    z_lb = np.r_[np.zeros(nz - 1), -np.inf]  # concentrations >= 0; the loop integral is free
    sp_lb = [s.setpoint_min_g_m3] * n_do + [s.q_a_min_m3_d] * (n_sp - n_do)
    sp_ub = [s.setpoint_max_g_m3] * n_do + [s.q_a_max_m3_d] * (n_sp - n_do)
    lbx = np.r_[np.tile(z_lb, deg * N), np.tile(sp_lb, s.n_moves), np.zeros(2 * N)]
    ubx = np.r_[np.full(n_z, np.inf), np.tile(sp_ub, s.n_moves), np.full(2 * N, np.inf)]
    path_lb = np.tile([-np.inf, -np.inf] + [0.0] * n_do, deg * N)
    path_ub = np.tile([0.0, 0.0] + [s.kla_max_d] * n_do, deg * N)
    bounds = dict(lbx=lbx, ubx=ubx, lbg=np.r_[np.zeros(sizes["g"]), path_lb],
                  ubg=np.r_[np.zeros(sizes["g"]), path_ub])
    h = s.element_d
    times = np.array([k * h + h * tau[i] for k in range(N) for i in range(1, deg + 1)])
    return TranscribedNLP(solver, warm_solver, sizes, bounds, times, jit_used)


def _element_function(fn: ca.Function, s: NMPCSettings, cost: CostParameters, D, b) -> ca.Function:
    """One collocation element: its collocation equations, its cost (the economic rate and the slacks'
    fines at their slopes) and its path constraints (the effluent limits, KLa)."""
    nz, deg, n_sp = fn.size1_in(0), s.degree, fn.size1_in(1)
    h = s.element_d
    Zc = ca.SX.sym("Zc", nz, deg)
    z0 = ca.SX.sym("z0", nz)
    sp = ca.SX.sym("sp", n_sp)
    pf = ca.SX.sym("pf", len(FROZEN_INDICES))
    u = ca.SX.sym("u", 8)
    Dc = ca.SX.sym("Dc", fn.size1_in(4), deg)  # the influent (14) and, under a time-varying tariff, the price
    sl = ca.SX.sym("sl", 2)
    Z = ca.horzcat(z0, Zc)
    g, element_cost, path = [], 0, []
    for i in range(1, deg + 1):
        dz, rate, snh, ntot, qe, kla = fn(Z[:, i], sp, pf, u, Dc[:, i - 1])
        g.append(ca.mtimes(Z, D[:, i]) - h * dz)
        element_cost += h * b[i - 1] * rate
        slope_nh = cost.fine_S_NH.db * qe / 1000.0
        slope_nt = cost.fine_N_tot.db * qe / 1000.0
        element_cost += h * b[i - 1] * s.slack_weight * (slope_nh * sl[0] + slope_nt * sl[1])
        path += [snh - cost.fine_S_NH.limit - sl[0], ntot - cost.fine_N_tot.limit - sl[1], *ca.vertsplit(kla)]
    return ca.Function("element", [z0, Zc, sp, pf, u, Dc, sl], [ca.vertcat(*g), element_cost, ca.vertcat(*path)])


def _horizon_nlp(elements: ca.Function, s: NMPCSettings, nz: int, n_sp: int, n_do: int, nd: int) -> dict:
    """The NLP over the horizon: the mapped elements chained, the set-point moves and their penalty."""
    deg, N = s.degree, s.n_elements
    Zall = ca.MX.sym("Z", nz, deg * N)
    SP = ca.MX.sym("SP", n_sp * s.n_moves)  # move-major: move j's handles at j n_sp .. (j + 1) n_sp - 1
    SL = ca.MX.sym("SL", 2, N)
    P_z0 = ca.MX.sym("p_z0", nz)
    P_f = ca.MX.sym("p_f", len(FROZEN_INDICES))
    P_u = ca.MX.sym("p_u", 8)
    P_d = ca.MX.sym("p_d", nd, deg * N)
    P_sp_prev = ca.MX.sym("p_sp_prev", n_sp)
    starts = ca.horzcat(P_z0, Zall[:, deg - 1::deg][:, :N - 1]) if N > 1 else P_z0
    colloc = [Zall[:, k * deg:(k + 1) * deg] for k in range(N)]
    if n_sp == 1:
        sp_el = ca.horzcat(*[SP[k // s.elements_per_move] for k in range(N)])
    else:
        sp_el = ca.horzcat(*[SP[(k // s.elements_per_move) * n_sp:(k // s.elements_per_move + 1) * n_sp]
                             for k in range(N)])
    G, C, PATH = elements(starts, ca.horzcat(*colloc), sp_el, ca.repmat(P_f, 1, N), ca.repmat(P_u, 1, N),
                          P_d, SL)
    if n_sp == 1:
        moves = ca.vertcat(P_sp_prev, SP)
        J = ca.sum2(C) + s.move_penalty_EUR * ca.sumsqr(moves[1:] - moves[:-1])
    else:  # each handle's moves in its own scale: a Q_a change of Q_A_SCALE costs as 1 g/m3 of DO
        moves = ca.horzcat(P_sp_prev, ca.reshape(SP, n_sp, s.n_moves))
        scale = ca.DM([1.0] * n_do + [1.0 / Q_A_SCALE_M3_D] * (n_sp - n_do))
        J = ca.sum2(C) + s.move_penalty_EUR * ca.sumsqr(ca.diag(scale) @ (moves[:, 1:] - moves[:, :-1]))
    w = ca.vertcat(ca.vec(Zall), SP, ca.vec(SL))
    p = ca.vertcat(P_z0, P_f, P_u, ca.vec(P_d), P_sp_prev)
    return {"x": w, "p": p, "f": J, "g": ca.vertcat(ca.vec(G), ca.vec(PATH))}


def _solvers(nlp: dict, s: NMPCSettings, ipopt_options: dict, jit: bool, expand: bool) -> tuple:
    """(the cold solver, the warm-started one, whether JIT compiled them): IPOPT on ``nlp``; the warm
    one starts from the previous multipliers with a small barrier parameter."""
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.max_iter": 200, "ipopt.tol": 1e-6,
            "ipopt.acceptable_tol": 1e-4, "ipopt.max_cpu_time": s.max_cpu_s,
            "ipopt.mu_strategy": "adaptive", "ipopt.sb": "yes", "expand": bool(expand)}
    opts.update({f"ipopt.{k}" if not k.startswith("ipopt.") else k: v for k, v in ipopt_options.items()})
    jit_used = False
    if jit:
        jo = plant_jit.options(None)
        if jo is not None:
            opts.update(jo)
            jit_used = True
    with plant_jit.oracle_build():
        solver = ca.nlpsol("nmpc", "ipopt", nlp, opts)
    warm_opts = dict(opts, **{"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-4,
                              "ipopt.warm_start_bound_push": 1e-6, "ipopt.warm_start_mult_bound_push": 1e-6,
                              "ipopt.mu_strategy": "monotone"})
    return solver, ca.nlpsol("nmpc_warm", "ipopt", nlp, warm_opts), jit_used


__all__ = ["TranscribedNLP", "transcribe"]
