"""Economic NMPC of the tank-5 DO set-point, built with CasADi from the one plant model.

Every decision (15 min) it minimises the predicted operation cost in EUR over a horizon (default
24 h) with the set-point blocked into moves (default 1 h), solved by IPOPT, warm-started from the
previous solution shifted by one decision.

Prediction model: a reduction of the BSM1 model, derived symbolically from ``model.rhs`` and
``model.streams`` (no second copy of the kinetics):
- the reactor solubles are states, except S_O,5, which the fast DO loop holds at the
  set-point; KLa5 is the value that keeps dS_O,5/dt = 0 (exact, the O2 balance is affine in KLa5),
  bounded to the actuator range;
- particulates of the reactors and the settler TSS are frozen at the measured state (they move
  over days);
- in the settler only S_NO, S_NH and S_ND of the feed layer and the clarification zone above it
  are transported layer by layer (the effluent's N fines see them, and the clarifier delays the
  effluent by hours); everything else passes it as a splitter (tank-5 values);
- Q_a and the other inputs are held at their current values (or, with ``predict_nitrate_loop``,
  Q_a follows the plant's own nitrate PI law with its integral as a state).
Transcription: Radau IIA collocation (stiffly accurate, L-stable; default degree 2, one element
per hour), so the stiff oxygen dynamics of tanks 3-4 are handled implicitly.

Objective: cost [EUR] = integral of (energy + sludge + smoothed fines) + soft constraints on the
effluent (S_NH <= 4, N_tot <= 18 g/m3) with slack weight ``slack_weight`` times the above-limit fine
slope, + a small penalty on set-point moves. State source: the plant (oracle).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from plant.builtin_influent import builtin_influent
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
from plant.control import Observation
from plant.cost import CostParameters, plant_cost_rates
from plant.evaluation import tkn
from plant.influent import Influent
from plant.loops import LocalLoops, pi_law
from plant.model import INPUT_NAMES, N_INFLUENT, N_INPUTS
from plant.parameters import SettlerParameters
from plant.system import DEFAULT_CLOSED_LOOP, SYSTEM_STATE_INDEX, Operation, _jit_options, jit_build_dir

from .estimator import EKFSettings

ESTIMATED_SIGNALS = ("tank5.S_NH", "tank5.S_NO", "tank5.S_O", "settler.layer1.S_NH", "settler.layer1.S_NO",
                     "settler.layer1.TSS")
"""States the operation cost depends on most (effluent N and solids, the aerated tank), whose estimates
an estimating NMPC reports per decision (``info['estimate.<name>']``)."""

FORECAST_MODES = ("perfect", "diurnal", "persistence")
STATE_SOURCES = ("oracle", "ekf")
"""Where the NMPC's start state comes from: the true plant state (an oracle) or the EKF of the
measured signals (``controllers.estimator``)."""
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


@dataclass(frozen=True)
class NMPCSettings:
    """horizon_d: prediction horizon, d.  move_d: set-point move length (blocking), d.
    decision_d: interval between decisions, d.  element_d: collocation element length (a divisor of
    move_d), d.  degree: Radau collocation degree.
    setpoint_min/max_g_m3: DO set-point bounds, g O2/m3.  kla_max_d: KLa5 actuator limit, 1/d.
    fine_smoothing_g_m3: width of the smoothed fine, g/m3.  slack_weight: soft-constraint weight
    relative to the above-limit fine slope, -.  move_penalty_EUR: cost per (g/m3)^2 of set-point
    change between moves, EUR.  max_cpu_s: solver time limit per decision (then fallback), s.
    forecast: 'perfect', 'diurnal' or 'persistence'.  predict_nitrate_loop: model Q_a by the plant's
    nitrate PI loop instead of holding it (measured on four 24-h rain-week plans: no better cost
    prediction, so off by default).  state_source: 'oracle' (the true plant state) or 'ekf' (an
    extended Kalman filter of the plant's measured signals).  ekf: the filter's tuning
    (``controllers.estimator.EKFSettings``; used with state_source='ekf')."""

    horizon_d: float = 1.0
    move_d: float = 1 / 24
    decision_d: float = 1 / 96
    element_d: float = 1 / 24
    degree: int = 2
    setpoint_min_g_m3: float = 0.5
    setpoint_max_g_m3: float = 3.0
    kla_max_d: float = 360.0
    fine_smoothing_g_m3: float = 0.1
    slack_weight: float = 2.0
    move_penalty_EUR: float = 1.0
    max_cpu_s: float = 10.0
    forecast: str = "perfect"
    predict_nitrate_loop: bool = False
    state_source: str = "oracle"
    ekf: EKFSettings = EKFSettings()

    def __post_init__(self):
        if isinstance(self.ekf, dict):  # from JSON / the registry
            object.__setattr__(self, "ekf", EKFSettings(**self.ekf))
        if not isinstance(self.ekf, EKFSettings):
            raise ValueError(f"NMPCSettings.ekf must be EKFSettings (or a dict of its fields), got {self.ekf!r}")
        checks = [
            ("decision_d", self.decision_d > 0, "> 0 d"),
            ("move_d", self.move_d >= self.decision_d - 1e-12, "at least one decision interval"),
            ("element_d", 0 < self.element_d <= self.move_d + 1e-12, "> 0 and at most move_d"),
            ("horizon_d", self.horizon_d >= self.move_d - 1e-12, "at least one move (move_d)"),
            ("degree", self.degree in (1, 2, 3, 4, 5), "a collocation degree 1..5"),
            ("setpoint_min_g_m3", 0 < self.setpoint_min_g_m3 < self.setpoint_max_g_m3 <= 8,
             "0 < setpoint_min < setpoint_max <= 8 g/m3"),
            ("kla_max_d", self.kla_max_d > 0, "> 0 1/d"),
            ("fine_smoothing_g_m3", self.fine_smoothing_g_m3 > 0, "> 0 g/m3"),
            ("slack_weight", self.slack_weight >= 1, ">= 1 (at least the above-limit slope)"),
            ("move_penalty_EUR", self.move_penalty_EUR >= 0, ">= 0 EUR"),
            ("max_cpu_s", self.max_cpu_s > 0, "> 0 s"),
            ("forecast", self.forecast in FORECAST_MODES, f"one of {FORECAST_MODES}"),
            ("state_source", self.state_source in STATE_SOURCES, f"one of {STATE_SOURCES}"),
        ]
        for name, ok, expected in checks:
            if not ok:
                raise ValueError(f"NMPCSettings.{name} must be {expected}, got {getattr(self, name)!r}")
        for name in ("horizon_d", "move_d"):
            ratio = getattr(self, name) / self.element_d
            if abs(ratio - round(ratio)) > 1e-6:
                raise ValueError(f"NMPCSettings.{name} must be a whole number of elements "
                                 f"({self.element_d} d), got {getattr(self, name)}")

    @property
    def n_elements(self) -> int:
        return int(round(self.horizon_d / self.element_d))

    @property
    def elements_per_move(self) -> int:
        return int(round(self.move_d / self.element_d))

    @property
    def n_moves(self) -> int:
        return -(-self.n_elements // self.elements_per_move)


# ----------------------------------------------------------------------------- forecasts

class Forecast:
    """Influent rows (n, 14) at future times, given the time and the current sample."""

    mode = "persistence"

    def __call__(self, t_d: float, current: np.ndarray, times_d: np.ndarray) -> np.ndarray:
        return np.repeat(np.asarray(current, float)[None], len(times_d), axis=0)


class PerfectForecast(Forecast):
    """The true future influent (an upper bound on what a forecast can give)."""

    mode = "perfect"

    def __init__(self, influent: Influent):
        self.influent = influent

    def __call__(self, t_d, current, times_d):
        t = np.clip(np.asarray(times_d, float), self.influent.t_d[0], self.influent.t_d[-1])
        return np.column_stack([np.interp(t, self.influent.t_d, self.influent.data[:, j])
                                for j in range(self.influent.data.shape[1])])


class DiurnalForecast(Forecast):
    """The built-in dry-weather day at the same time of day (weekday profile)."""

    mode = "diurnal"

    def __init__(self):
        day = builtin_influent(["dry"])
        self._t = day.t_d
        self._data = day.data

    def __call__(self, t_d, current, times_d):
        phase = np.mod(np.asarray(times_d, float), 1.0)
        return np.column_stack([np.interp(phase, self._t, self._data[:, j], period=1.0)
                                for j in range(self._data.shape[1])])


def make_forecast(mode: str, influent: Influent | None = None) -> Forecast:
    if mode == "perfect":
        if influent is None:
            raise ValueError("the perfect forecast needs the influent the plant will see")
        return PerfectForecast(influent)
    if mode == "diurnal":
        return DiurnalForecast()
    if mode == "persistence":
        return Forecast()
    raise ValueError(f"unknown forecast mode {mode!r}; expected one of {FORECAST_MODES}")


# ----------------------------------------------------------------------------- prediction model

def _frozen_indices() -> list[int]:
    idx = [reactor_index(t, c) for t in range(1, N_TANKS + 1) for c in PARTICULATES]
    return idx + [settler_tss_index(j) for j in range(N_LAYERS)]


FROZEN_INDICES = tuple(_frozen_indices())


def reduced_model(model, cost: CostParameters, smoothing: float, nitrate_loop=None):
    """CasADi Function (z[50], sp, p_frozen[40], u[8], d[14]) -> (dz/dt, cost rate [EUR/d],
    effluent S_NH, N_tot [g/m3], Q_e [m3/d], KLa5 [1/d]) of the reduced prediction model.

    z = the 49 plant states of STATE_INDICES and the integral of the nitrate PI loop, which sets
    Q_a as in the plant (``nitrate_loop``: its PIParameters and set-point; None holds u's Q_a).
    """
    z = ca.SX.sym("z", len(STATE_INDICES) + 1)
    sp = ca.SX.sym("sp")
    pf = ca.SX.sym("p", len(FROZEN_INDICES))
    u = ca.SX.sym("u", N_INPUTS)
    d = ca.SX.sym("d", N_INFLUENT)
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
    energy, sludge, fines = plant_cost_rates(model, x, uk, d, cost, smooth_width=smoothing)
    eff = model.streams(x, uk, d)[0]
    n_tot = tkn(eff[:N_COMP], model.params.asm1) + eff[IDX["S_NO"]]
    return ca.Function("nmpc_model", [z, sp, pf, u, d],
                       [dz, energy + sludge + fines, eff[IDX["S_NH"]], n_tot, eff[N_COMP], kla5],
                       ["z", "sp", "p", "u", "d"], ["dz", "cost_rate", "S_NH_e", "N_tot_e", "Q_e", "KLa5"])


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


class EconomicNMPC:
    """The NMPC behind the Controller interface (``act`` returns the Operation and an info dict).
    Without an ``estimator`` it plans from the true plant state (an oracle: ``reads_true_state``);
    with one (``controllers.estimator.ExtendedKalmanFilter``) from its estimate of the measured
    signals, started at ``estimator_start`` (a system state guess)."""

    def __init__(self, model, settings: NMPCSettings | None = None, cost: CostParameters | None = None,
                 forecast: Forecast | None = None, base: Operation = DEFAULT_CLOSED_LOOP,
                 name: str | None = None, ipopt_options: dict | None = None, jit: bool = False,
                 loops: LocalLoops | None = None, estimator=None, estimator_start: np.ndarray | None = None):
        self.settings = s = settings or NMPCSettings()
        if estimator is not None and estimator_start is None:
            raise ValueError("EconomicNMPC: an estimator needs estimator_start (the system state it starts from)")
        self.estimator, self.estimator_start = estimator, estimator_start
        self.reads_true_state = estimator is None
        self._est_prev = None  # (t_d, operation vector, influent) of the last decision, for the estimator
        self._x_hat = None
        self._estimated = {n: SYSTEM_STATE_INDEX[n] for n in ESTIMATED_SIGNALS}
        self.cost = cost or CostParameters()
        if forecast is None:
            if s.forecast == "perfect":
                raise ValueError("EconomicNMPC: forecast 'perfect' needs forecast=PerfectForecast(influent)")
            forecast = make_forecast(s.forecast)
        self.forecast = forecast
        if self.forecast.mode != s.forecast:
            raise ValueError(f"EconomicNMPC: settings.forecast is {s.forecast!r} but the forecast given is "
                             f"{self.forecast.mode!r}")
        if model.params.settler.feed_index_top != SettlerParameters().feed_index_top:
            raise ValueError("EconomicNMPC: the prediction model assumes the BSM1 settler feed layer "
                             f"(layer {SettlerParameters().feed_layer} from the bottom)")
        self.base = base
        self.model = model
        self.name = name or f"NMPC ({s.forecast} forecast, {'EKF state' if estimator is not None else 'oracle state'})"
        self.nitrate_pi = (loops or LocalLoops()).nitrate_tank2  # the plant's own nitrate loop
        loop = ((self.nitrate_pi, base.NO_setpoint_g_m3)
                if s.predict_nitrate_loop and base.NO_setpoint_g_m3 is not None else None)
        self._fn = reduced_model(model, self.cost, s.fine_smoothing_g_m3, loop)
        self.jit_used = False
        self._build(ipopt_options or {}, jit)
        self.reset()

    # -- NLP
    def _build(self, ipopt_options: dict, jit: bool) -> None:
        s = self.settings
        nz, deg, N = len(STATE_INDICES) + 1, s.degree, s.n_elements
        tau, D, b = _radau(deg)
        h = s.element_d
        Zc = ca.SX.sym("Zc", nz, deg)
        z0 = ca.SX.sym("z0", nz)
        sp = ca.SX.sym("sp")
        pf = ca.SX.sym("pf", len(FROZEN_INDICES))
        u = ca.SX.sym("u", 8)
        Dc = ca.SX.sym("Dc", 14, deg)
        sl = ca.SX.sym("sl", 2)
        Z = ca.horzcat(z0, Zc)
        g, cost, path = [], 0, []
        for i in range(1, deg + 1):
            dz, rate, snh, ntot, qe, kla = self._fn(Z[:, i], sp, pf, u, Dc[:, i - 1])
            g.append(ca.mtimes(Z, D[:, i]) - h * dz)
            cost += h * b[i - 1] * rate
            slope_nh = self.cost.fine_S_NH.db * qe / 1000.0
            slope_nt = self.cost.fine_N_tot.db * qe / 1000.0
            cost += h * b[i - 1] * s.slack_weight * (slope_nh * sl[0] + slope_nt * sl[1])
            path += [snh - self.cost.fine_S_NH.limit - sl[0], ntot - self.cost.fine_N_tot.limit - sl[1], kla]
        element = ca.Function("element", [z0, Zc, sp, pf, u, Dc, sl], [ca.vertcat(*g), cost, ca.vertcat(*path)])
        elements = element.map(N)

        Zall = ca.MX.sym("Z", nz, deg * N)
        SP = ca.MX.sym("SP", s.n_moves)
        SL = ca.MX.sym("SL", 2, N)
        P_z0 = ca.MX.sym("p_z0", nz)
        P_f = ca.MX.sym("p_f", len(FROZEN_INDICES))
        P_u = ca.MX.sym("p_u", 8)
        P_d = ca.MX.sym("p_d", 14, deg * N)
        P_sp_prev = ca.MX.sym("p_sp_prev")
        starts = ca.horzcat(P_z0, Zall[:, deg - 1::deg][:, :N - 1]) if N > 1 else P_z0
        colloc = [Zall[:, k * deg:(k + 1) * deg] for k in range(N)]
        sp_el = ca.horzcat(*[SP[k // s.elements_per_move] for k in range(N)])
        G, C, PATH = elements(starts, ca.horzcat(*colloc), sp_el, ca.repmat(P_f, 1, N), ca.repmat(P_u, 1, N),
                              P_d, SL)
        moves = ca.vertcat(P_sp_prev, SP)
        J = ca.sum2(C) + s.move_penalty_EUR * ca.sumsqr(moves[1:] - moves[:-1])
        w = ca.vertcat(ca.vec(Zall), SP, ca.vec(SL))
        p = ca.vertcat(P_z0, P_f, P_u, ca.vec(P_d), P_sp_prev)
        g_all = ca.vertcat(ca.vec(G), ca.vec(PATH))
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.max_iter": 200, "ipopt.tol": 1e-6,
                "ipopt.acceptable_tol": 1e-4, "ipopt.max_cpu_time": s.max_cpu_s,
                "ipopt.mu_strategy": "adaptive", "ipopt.sb": "yes"}
        opts.update({f"ipopt.{k}" if not k.startswith("ipopt.") else k: v for k, v in ipopt_options.items()})
        if jit:
            jo = _jit_options()
            if jo is not None:
                opts.update(jo)
                self.jit_used = True
        nlp = {"x": w, "p": p, "f": J, "g": g_all}
        with jit_build_dir():
            self._solver = ca.nlpsol("nmpc", "ipopt", nlp, opts)
        # warm start with the previous multipliers and a small barrier parameter
        warm_opts = dict(opts, **{"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-4,
                                  "ipopt.warm_start_bound_push": 1e-6, "ipopt.warm_start_mult_bound_push": 1e-6,
                                  "ipopt.mu_strategy": "monotone"})
        self._warm_solver = ca.nlpsol("nmpc_warm", "ipopt", nlp, warm_opts)
        n_z = nz * deg * N
        self._n = dict(z=n_z, sp=s.n_moves, sl=2 * N, g=nz * deg * N, path=3 * deg * N)
        z_lb = np.r_[np.zeros(nz - 1), -np.inf]  # concentrations >= 0; the loop integral is free
        lbx = np.r_[np.tile(z_lb, deg * N), np.full(s.n_moves, s.setpoint_min_g_m3), np.zeros(2 * N)]
        ubx = np.r_[np.full(n_z, np.inf), np.full(s.n_moves, s.setpoint_max_g_m3), np.full(2 * N, np.inf)]
        path_lb = np.tile([-np.inf, -np.inf, 0.0], deg * N)
        path_ub = np.tile([0.0, 0.0, s.kla_max_d], deg * N)
        self._bounds = dict(lbx=lbx, ubx=ubx, lbg=np.r_[np.zeros(self._n["g"]), path_lb],
                            ubg=np.r_[np.zeros(self._n["g"]), path_ub])
        self._times = np.array([k * h + h * tau[i] for k in range(N) for i in range(1, deg + 1)])

    def reset(self, *, seed: int | None = None) -> None:
        self._w = None
        self._lam = None
        self._plan = None
        self._applied = None  # the set-point the plant was last given [g O2/m3]
        self.n_fallbacks = 0
        self.n_solves = 0
        self.failures: list = []  # (t_d, solver status, active constraints) of every fallback
        self._est_prev = None
        self._x_hat = None

    def _initial_guess(self, z0: np.ndarray) -> np.ndarray:
        s = self.settings
        if self._w is None:
            sp0 = np.full(s.n_moves, 1.5)
            return np.r_[np.tile(z0, s.degree * s.n_elements), sp0, np.zeros(2 * s.n_elements)]
        n = self._n
        Z = self._w[:n["z"]].reshape(s.degree * s.n_elements, -1)
        shift = int(round(s.decision_d / s.element_d)) if s.decision_d >= s.element_d else 0
        if shift:  # shift by the elements one decision spans; shorter decisions keep the old grid
            Z = np.vstack([Z[s.degree * shift:], np.repeat(Z[-1:], s.degree * shift, axis=0)])
        # moves are blocked from the decision time on: after one decision, new move i lies mostly
        # in old move i, so the old moves are kept as they are
        sp = self._w[n["z"]:n["z"] + n["sp"]]
        sl = self._w[n["z"] + n["sp"]:].reshape(s.n_elements, 2)
        if shift:
            sl = np.vstack([sl[shift:], np.repeat(sl[-1:], shift, axis=0)])
        return np.r_[Z.ravel(), sp, sl.ravel()]

    def plan(self, obs: Observation) -> dict:
        """Solve the NLP at the observation; returns the plan and solver information."""
        s = self.settings
        xs = self.system_state(obs)
        x = xs[:N_PLANT_STATES]
        z0 = np.r_[np.maximum(x[list(STATE_INDICES)], 0.0), xs[SYSTEM_STATE_INDEX["loop.I_NO2"]]]
        pf = x[list(FROZEN_INDICES)]
        u = self._inputs_of(obs)
        D = self.forecast(obs.t_d, obs.influent, obs.t_d + self._times)
        # moves are penalised from the set-point the plant has now (after a fallback: the replayed one)
        prev = self._applied if self._applied is not None else float(
            np.clip(x[_DO5], s.setpoint_min_g_m3, s.setpoint_max_g_m3))
        p = np.r_[z0, pf, u, D.ravel(), prev]  # D rows are times: row-major = CasADi's column-major vec
        w0 = self._initial_guess(z0)
        warm = {} if self._lam is None else {"lam_x0": self._lam[0], "lam_g0": self._lam[1]}
        solver = self._solver if self._lam is None else self._warm_solver
        t0 = time.perf_counter()
        sol = solver(x0=w0, p=p, **self._bounds, **warm)
        elapsed = time.perf_counter() - t0
        stats = solver.stats()
        w = np.asarray(sol["x"]).ravel()
        n = self._n
        if stats["success"]:
            self._lam = (np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel())
        return {"w": w, "setpoints_g_m3": w[n["z"]:n["z"] + n["sp"]], "status": stats["return_status"],
                "influent_forecast": D, "inputs": u,
                "success": bool(stats["success"]), "iterations": int(stats["iter_count"]),
                "solve_time_s": elapsed, "predicted_cost_EUR": float(sol["f"])}

    def predicted(self, obs: Observation, res: dict) -> dict:
        """The plan's predicted trajectory at the collocation times: t [d], effluent S_NH and N_tot
        [g/m3], cost rate [EUR/d], KLa5 [1/d], set-point [g/m3]."""
        s = self.settings
        n = self._n
        x = self.system_state(obs)[:N_PLANT_STATES]
        Z = res["w"][:n["z"]].reshape(s.degree * s.n_elements, -1)
        D, u = res["influent_forecast"], res["inputs"]  # as the plan saw them
        pf = x[list(FROZEN_INDICES)]
        sps = res["setpoints_g_m3"][(np.arange(len(self._times)) // s.degree) // s.elements_per_move]
        out = {k: [] for k in ("S_NH_e", "N_tot_e", "cost_rate", "KLa5")}
        for k in range(len(self._times)):
            _, rate, snh, ntot, _, kla = self._fn(Z[k], sps[k], pf, u, D[k])
            for key, v in zip(("cost_rate", "S_NH_e", "N_tot_e", "KLa5"), (rate, snh, ntot, kla), strict=True):
                out[key].append(float(v))
        return {"t_d": obs.t_d + self._times, "setpoint_g_m3": sps, **{k: np.array(v) for k, v in out.items()}}

    def _active_constraints(self, res: dict) -> str:
        s = self.settings
        if "w" not in res:
            return "no iterate"
        n = self._n
        sl = res["w"][n["z"] + n["sp"]:].reshape(s.n_elements, 2)
        sp = res["setpoints_g_m3"]
        at_min = int(np.sum(sp <= s.setpoint_min_g_m3 + 1e-6))
        at_max = int(np.sum(sp >= s.setpoint_max_g_m3 - 1e-6))
        return (f"set-point at its lower bound in {at_min} and upper bound in {at_max} of {len(sp)} moves; "
                f"largest S_NH slack {sl[:, 0].max():.3g} g/m3, N_tot slack {sl[:, 1].max():.3g} g/m3")

    def _inputs_of(self, obs: Observation) -> np.ndarray:
        """The plant inputs at the observation (Q_a from the nitrate loop's current output)."""
        op = self.base
        if op.NO_setpoint_g_m3 is not None:
            xs = self.system_state(obs)
            q_a = float(pi_law(op.NO_setpoint_g_m3, xs[SYSTEM_STATE_INDEX["tank2.S_NO"]],
                               xs[SYSTEM_STATE_INDEX["loop.I_NO2"]], self.nitrate_pi)[0])
        else:
            q_a = op.Q_a_m3_d
        values = {"Q_a": q_a, "Q_r": op.Q_r_m3_d, "Q_w": op.Q_w_m3_d,
                  **{f"KLa{k + 1}": v for k, v in enumerate(op.KLa_d)}}
        return np.array([values[n] for n in INPUT_NAMES], float)

    def system_state(self, obs: Observation) -> np.ndarray:
        """The system state the plan starts from: the true one (oracle) or the estimator's."""
        if self.estimator is None:
            if obs.state is None:
                raise ValueError(f"{self.name}: no true state in the observation and no estimator")
            return np.asarray(obs.state, float)
        if self._x_hat is None or self._x_hat[0] != obs.t_d:
            raise RuntimeError(f"{self.name}: the estimate is not for t = {obs.t_d} d (call act)")
        return self._x_hat[1]

    def _estimate(self, obs: Observation) -> dict:
        """Advance the estimator to ``obs``; its info numbers."""
        est = self.estimator
        if self._est_prev is None:
            est.reset(self.estimator_start)
            n_before = 0
            x = est.correct(obs)
        else:
            t_prev, op_prev, d_prev = self._est_prev
            n_before = len(est.failures)
            x = est.update(obs, op_prev, d_prev, obs.t_d - t_prev)
        self.failures.extend((t, msg, "") for t, msg in est.failures[n_before:])
        self._x_hat = (obs.t_d, x)
        return {"estimator_rejected": est.n_rejected, "estimator_reinitialised": est.n_reinitialised,
                "estimator_failed": est.n_failed}

    def act(self, obs: Observation) -> tuple[Operation, dict]:
        s = self.settings
        self.n_solves += 1
        est_info = self._estimate(obs) if self.estimator is not None else {}
        try:
            res = self.plan(obs)
            ok = res["success"] and res["solve_time_s"] <= s.max_cpu_s
        except RuntimeError as exc:  # CasADi/IPOPT evaluation failure
            res = {"status": f"error: {str(exc).splitlines()[-1]}", "success": False, "iterations": 0,
                   "solve_time_s": float("nan"), "predicted_cost_EUR": float("nan")}
            ok = False
        if ok:
            self._w = res["w"]
            self._plan = {"setpoints_g_m3": res["setpoints_g_m3"], "t_d": obs.t_d}
            sp = float(res["setpoints_g_m3"][0])
        else:
            self.n_fallbacks += 1
            self.failures.append((obs.t_d, res["status"], self._active_constraints(res)))
            if self._plan is not None:  # the previous plan, at the current time
                k = int((obs.t_d - self._plan["t_d"]) / s.move_d + 1e-9)
                sp = float(self._plan["setpoints_g_m3"][min(k, len(self._plan["setpoints_g_m3"]) - 1)])
            else:
                sp = float(np.clip(self.base.DO_setpoints_g_m3[2] or 2.0, s.setpoint_min_g_m3, s.setpoint_max_g_m3))
        sp = float(np.clip(sp, s.setpoint_min_g_m3, s.setpoint_max_g_m3))  # IPOPT may relax a bound by ~1e-8
        self._applied = sp
        # numbers only (the Controller contract); a failed solve's status is in self.failures
        info = {"solver_success": bool(res["success"]), "iterations": res["iterations"],
                "solve_time_s": res["solve_time_s"], "fallback": not ok, "n_fallbacks": self.n_fallbacks,
                "predicted_cost_EUR": res["predicted_cost_EUR"], "DO_setpoint_g_m3": sp, **est_info}
        operation = self.base.with_do_setpoint(sp)
        if self.estimator is not None:
            self._est_prev = (obs.t_d, operation.vector(), np.asarray(obs.influent, float))
            for name, i in self._estimated.items():
                info[f"estimate.{name}"] = float(self._x_hat[1][i])
        return operation, info


__all__ = ["EconomicNMPC", "NMPCSettings", "Forecast", "PerfectForecast", "DiurnalForecast", "make_forecast",
           "reduced_model", "FORECAST_MODES", "STATE_INDICES", "FROZEN_INDICES"]
