"""The DO loop of tank 5 as a control engineer looks at it: sensor and actuator models, FOPDT fit,
SIMC tuning, margins and step-response figures of merit, and a nonlinear closed-loop simulator.

The loop: PI controller -> KLa5 actuator -> plant (KLa5 to S_O,5) -> DO sensor -> PI. Sensor and
actuator follow the BSM1 sensor/actuator models (``../shared/refs/bsm1_reference.json``,
``sensorinit.m``): DO sensor class A, T90 = 1 min as two equal first-order lags; KLa actuator
T90 = 4 min, two lags. Time is in days throughout (frequencies rad/d); the tables convert to minutes.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import casadi as ca
import control
import numpy as np
from scipy.optimize import least_squares
from scipy.special import gammaincinv

from plant.components import N_PLANT_STATES, reactor_index
from plant.loops import PIParameters, bsm1_do_pi, pi_law
from plant.model import INPUT_NAMES, N_INFLUENT, N_INPUTS
from plant.system import PlantError

MINUTE_D = 1.0 / 1440.0
KLA5_INPUT = INPUT_NAMES.index("KLa5")  # where KLa5 sits in the plant inputs u


@dataclass(frozen=True)
class LagChain:
    """n equal first-order lags reaching 90 % of a step after t90_d [d]."""

    t90_d: float
    n: int = 2

    def __post_init__(self):
        if not (self.t90_d > 0 and self.n >= 1):
            raise ValueError(f"LagChain needs t90_d > 0 d and n >= 1, got {self.t90_d}, {self.n}")

    @property
    def time_constant_d(self) -> float:
        """Each lag's time constant [d]: T90 / x with P(n, x) = 0.9 (3.89 for n = 2, as BSM1)."""
        return self.t90_d / float(gammaincinv(self.n, 0.9))

    def tf(self) -> control.TransferFunction:
        T = self.time_constant_d
        return control.tf([1.0], [T, 1.0]) ** self.n


DO_SENSOR = LagChain(t90_d=1 * MINUTE_D, n=2)
"""BSM1 class-A DO sensor (T90 = 1 min, 2 lags); noise is not modelled here."""
KLA_ACTUATOR = LagChain(t90_d=4 * MINUTE_D, n=2)
"""BSM1 KLa5 actuator (T90 = 4 min, 2 lags)."""


def pi_tf(p: PIParameters) -> control.TransferFunction:
    """C(s) = K (1 + 1 / (Ti s)) [(1/d) per g O2/m3]."""
    return control.tf([p.K * p.Ti_d, p.K], [p.Ti_d, 0.0])


def _ss(sys) -> control.StateSpace:
    return sys if isinstance(sys, control.StateSpace) else control.tf2ss(sys)


def loop_transfer(plant: control.LTI, p: PIParameters, sensor: LagChain | None = DO_SENSOR,
                  actuator: LagChain | None = KLA_ACTUATOR) -> control.StateSpace:
    """Open loop L = C A P S (controller, actuator, plant, sensor), kept in state space (the plant
    has ~100 states; a transfer-function polynomial of that order is numerically useless)."""
    L = _ss(pi_tf(p)) * _ss(plant)
    for lag in (actuator, sensor):
        if lag is not None:
            L = L * _ss(lag.tf())
    return L


@dataclass(frozen=True)
class FOPDT:
    """First order plus dead time: gain [output per input unit], tau_d [d], theta_d [d]."""

    gain: float
    tau_d: float
    theta_d: float

    def step(self, t_d: np.ndarray, du: float = 1.0) -> np.ndarray:
        t = np.asarray(t_d, float) - self.theta_d
        return np.where(t > 0, self.gain * du * (1.0 - np.exp(-np.maximum(t, 0) / self.tau_d)), 0.0)


def fit_fopdt(t_d: np.ndarray, y: np.ndarray, du: float) -> FOPDT:
    """Least-squares FOPDT fit of the deviation response ``y`` to a step ``du`` at t = 0."""
    t_d, y = np.asarray(t_d, float), np.asarray(y, float)
    if t_d.shape != y.shape or t_d.size < 5 or du == 0:
        raise ValueError("fit_fopdt: need equal-length t_d and y with >= 5 samples and a non-zero step du")
    k0 = y[-1] / du
    i63 = int(np.argmax(np.abs(y) >= 0.63 * abs(y[-1])))
    tau0 = max(t_d[i63] - t_d[0], (t_d[1] - t_d[0]))
    span = t_d[-1] - t_d[0]

    def resid(v):
        return FOPDT(v[0], v[1], v[2]).step(t_d, du) - y

    sol = least_squares(resid, [k0, tau0, 0.05 * tau0],
                        bounds=([-np.inf, 1e-9 * span, 0.0], [np.inf, 10 * span, 0.5 * span]),
                        x_scale=[abs(k0) or 1.0, tau0, tau0], xtol=1e-12, ftol=1e-12)
    return FOPDT(*map(float, sol.x))


def simc_pi(model: FOPDT, tau_c_d: float, base: PIParameters | None = None) -> PIParameters:
    """SIMC PI tuning (Skogestad 2003): Kc = tau / (k (tau_c + theta)), Ti = min(tau, 4 (tau_c + theta)).

    ``tau_c_d`` is the desired closed-loop time constant [d] (SIMC's 'tight' choice: tau_c = theta).
    Offset and actuator range are taken from ``base`` (default: the BSM1 DO loop); the anti-windup
    tracking time is Ti / 2, as the BSM1 reference tuning has.
    """
    if not tau_c_d > 0:
        raise ValueError(f"simc_pi: tau_c_d must be > 0 d, got {tau_c_d}")
    base = base or bsm1_do_pi()
    kc = model.tau_d / (model.gain * (tau_c_d + model.theta_d))
    ti = min(model.tau_d, 4.0 * (tau_c_d + model.theta_d))
    return dataclasses.replace(base, K=float(kc), Ti_d=float(ti), Tt_d=float(ti / 2))


DEFAULT_W_RAD_D = np.logspace(-1, 7, 6000)
"""Frequency grid for margins and plots [rad/d] (1e-1 .. 1e7 rad/d, i.e. periods of years to 1 s)."""


def frequency_response(sys: control.LTI, w_rad_d: np.ndarray) -> np.ndarray:
    """G(jw) of a SISO system. Large state-space models go through one eigendecomposition of A
    (sum of modal residues), checked against a direct solve at a few frequencies."""
    w = np.asarray(w_rad_d, float)
    if not isinstance(sys, control.StateSpace) or sys.nstates <= 20:
        return np.asarray(sys(1j * w)).ravel()
    A, B, C, D = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    lam, V = np.linalg.eig(A)
    cv, vb = C @ V, np.linalg.solve(V, B)
    resid = (cv.ravel() * vb.ravel())
    resp = (resid[None, :] / (1j * w[:, None] - lam[None, :])).sum(axis=1) + D.item()
    for k in np.linspace(0, w.size - 1, 5).astype(int):
        direct = (C @ np.linalg.solve(1j * w[k] * np.eye(A.shape[0]) - A, B)).item() + D.item()
        if abs(direct - resp[k]) > 1e-6 * max(abs(direct), 1e-12):
            return np.array([(C @ np.linalg.solve(1j * wk * np.eye(A.shape[0]) - A, B)).item() + D.item()
                             for wk in w])
    return resp


def loop_response(plant, p: PIParameters, w_rad_d: np.ndarray = DEFAULT_W_RAD_D,
                  sensor: LagChain | None = DO_SENSOR, actuator: LagChain | None = KLA_ACTUATOR) -> control.FRD:
    """Frequency response of the open loop L = C A P S as a python-control FRD.

    ``plant``: an LTI model, or its response P(jw) already evaluated on ``w_rad_d`` (for sweeps).
    """
    w = np.asarray(w_rad_d, float)
    pjw = np.asarray(plant, complex) if isinstance(plant, np.ndarray) else frequency_response(plant, w)
    resp = pjw * np.asarray(pi_tf(p)(1j * w)).ravel()
    for lag in (actuator, sensor):
        if lag is not None:
            resp = resp * np.asarray(lag.tf()(1j * w)).ravel()
    return control.frd(resp, w)


def loop_metrics(L: control.LTI, w_rad_d: np.ndarray | None = None) -> dict:
    """Gain margin [-], phase margin [deg], crossover frequencies [rad/d], Ms = max |S| [-].

    python-control's ``stability_margins`` on the loop's frequency response (an FRD as given, or
    evaluated over ``w_rad_d``, default ``DEFAULT_W_RAD_D``), robust for high-order loops.
    """
    if isinstance(L, control.FRD):
        frd = L
    else:
        w = DEFAULT_W_RAD_D if w_rad_d is None else np.asarray(w_rad_d, float)
        frd = control.frd(frequency_response(L, w), w)
    resp = np.asarray(frd.frdata if hasattr(frd, "frdata") else frd.fresp).ravel()
    gm, pm, sm, wpc, wgc, wms = control.stability_margins(frd)
    S = 1.0 / (1.0 + resp)
    return {"gain_margin": float(gm), "phase_margin_deg": float(pm), "w_gain_crossover_rad_d": float(wgc),
            "w_phase_crossover_rad_d": float(wpc), "Ms": float(np.abs(S).max())}


def step_metrics(t_d: np.ndarray, y: np.ndarray, y0: float, y1: float, band: float = 0.02) -> dict:
    """Rise time (10-90 %) [d], settling time into +-band of the step [d], overshoot [%]."""
    t_d, y = np.asarray(t_d, float), np.asarray(y, float)
    step = y1 - y0
    frac = (y - y0) / step
    i10, i90 = np.argmax(frac >= 0.1), np.argmax(frac >= 0.9)
    rise = t_d[i90] - t_d[i10] if frac.max() >= 0.9 else np.inf
    outside = np.nonzero(np.abs(y - y1) > band * abs(step))[0]
    if outside.size == 0:
        settle = 0.0
    elif outside[-1] == y.size - 1:
        settle = np.inf
    else:
        settle = t_d[outside[-1] + 1] - t_d[0]
    return {"rise_time_d": float(rise), "settling_time_d": float(settle),
            "overshoot_percent": float(max(0.0, 100 * (frac.max() - 1.0)))}


def closed_loop_tracking(plant: control.LTI, p: PIParameters, sensor=DO_SENSOR, actuator=KLA_ACTUATOR):
    """Linear closed loop from the set-point to the true S_O (r -> A P y, measured through S)."""
    forward = _ss(pi_tf(p)) * _ss(plant)
    if actuator is not None:
        forward = forward * _ss(actuator.tf())
    S = _ss(sensor.tf()) if sensor is not None else 1
    return control.feedback(forward, S)


class DOLoopSimulator:
    """The nonlinear plant with the tank-5 DO loop: PI (with or without anti-windup), actuator and
    sensor lag chains, integrated with CVODES in steps of ``dt_d``.

    The other plant inputs (Q_a, Q_r, Q_w, KLa1..4) are held at the values given to ``run``.
    With ``open_loop=True`` the actuator is driven by a manual KLa5 instead of the PI.
    """

    def __init__(self, model, pi: PIParameters | None = None, *, sensor: LagChain | None = DO_SENSOR,
                 actuator: LagChain | None = KLA_ACTUATOR, anti_windup: bool = True, open_loop: bool = False,
                 rtol: float = 1e-8, atol: float = 1e-8):
        self.model, self.pi = model, pi or bsm1_do_pi()
        self.sensor, self.actuator = sensor, actuator
        self.anti_windup, self.open_loop = anti_windup, open_loop
        self.n_act = actuator.n if actuator else 0
        self.n_sen = sensor.n if sensor else 0
        self.n_states = N_PLANT_STATES + self.n_act + self.n_sen + 1
        self._integrator = self._build(rtol, atol)

    def _split(self, z):
        x = z[:N_PLANT_STATES]
        a = z[N_PLANT_STATES:N_PLANT_STATES + self.n_act]
        s = z[N_PLANT_STATES + self.n_act:N_PLANT_STATES + self.n_act + self.n_sen]
        return x, a, s, z[self.n_states - 1]

    def _build(self, rtol, atol):
        p = self.pi
        z = ca.SX.sym("z", self.n_states)
        sp, u_man, dt = ca.SX.sym("sp"), ca.SX.sym("u_man"), ca.SX.sym("dt")
        u_fixed, d = ca.SX.sym("u", N_INPUTS), ca.SX.sym("d", N_INFLUENT)
        x, a, s, integral = self._split(z)
        so = x[reactor_index(5, "S_O")]
        measured = s[-1] if self.n_sen else so
        u_pi, d_int = pi_law(sp, measured, integral, p)
        if not self.anti_windup:
            # Without anti-windup the integrator does not see the actuator's range: its derivative
            # is that of the same PI with an unbounded output (u = u_raw, no back-calculation term).
            _, d_int = pi_law(sp, measured, integral, dataclasses.replace(p, u_min=-np.inf, u_max=np.inf))
        command = u_man if self.open_loop else u_pi
        kla5 = a[-1] if self.n_act else command
        da = []
        if self.n_act:
            Ta = self.actuator.time_constant_d
            da = [(command - a[0]) / Ta] + [(a[k - 1] - a[k]) / Ta for k in range(1, self.n_act)]
        ds = []
        if self.n_sen:
            Ts = self.sensor.time_constant_d
            ds = [(so - s[0]) / Ts] + [(s[k - 1] - s[k]) / Ts for k in range(1, self.n_sen)]
        u = [u_fixed[i] for i in range(N_INPUTS)]
        u[KLA5_INPUT] = kla5  # the other inputs are held at the values given to run()
        dz = ca.vertcat(self.model.rhs(x, ca.vertcat(*u), d), *da, *ds, 0 if self.open_loop else d_int)
        par = ca.vertcat(sp, u_man, u_fixed, d, dt)
        self._outputs = ca.Function("do_loop_outputs", [z, par], [ca.vertcat(so, measured, kla5, command)])
        dae = {"x": z, "p": par, "ode": dt * dz}
        return ca.integrator("do_loop", "cvodes", dae, 0.0, 1.0,
                             {"abstol": atol, "reltol": rtol, "max_num_steps": 100000})

    def initial_state(self, x: np.ndarray, u: np.ndarray, setpoint_g_m3: float) -> np.ndarray:
        """Loop states consistent with plant state x and inputs u: lags settled, PI output = u[KLa5]
        (the integral that makes ``pi_law``'s unsaturated output equal to that KLa5)."""
        so = float(x[reactor_index(5, "S_O")])
        kla = float(u[KLA5_INPUT])
        integral = kla - self.pi.offset - self.pi.K * (setpoint_g_m3 - so)
        return np.concatenate([x, np.full(self.n_act, kla), np.full(self.n_sen, so), [integral]])

    def run(self, z0: np.ndarray, u: np.ndarray, influent: np.ndarray, setpoints_g_m3, dt_d: float,
            manual_kla5=None) -> dict:
        """Integrate len(setpoints) steps of dt_d [d]; influent rows (n, 14) and plant inputs u
        (8 or (n, 8); its KLa5 entry is ignored) held over each step.

        Returns samples at t_k = k dt_d (k = 0..n): S_O [g/m3], measured DO [g/m3], KLa5 applied
        [1/d], controller command [1/d]. Raises PlantError with time and state on failure.
        """
        sps = np.asarray(setpoints_g_m3, float)
        n = sps.size
        influent = np.broadcast_to(np.asarray(influent, float), (n, N_INFLUENT))
        U = np.broadcast_to(np.asarray(u, float), (n, N_INPUTS))
        man = np.broadcast_to(np.asarray(U[0, KLA5_INPUT] if manual_kla5 is None else manual_kla5, float), (n,))
        z = np.asarray(z0, float).copy()
        out = np.empty((n + 1, 4))
        for k in range(n):
            par = np.concatenate([[sps[k], man[k]], U[k], influent[k], [dt_d]])
            out[k] = np.asarray(self._outputs(z, par)).ravel()
            try:
                z = np.asarray(self._integrator(x0=z, p=par)["xf"]).ravel()
            except RuntimeError as exc:
                raise PlantError(f"DO-loop simulation failed at t = {k * dt_d:.6f} d: "
                                 f"{str(exc).splitlines()[-1]}", k * dt_d, z.copy()) from None
            if not np.all(np.isfinite(z)):
                raise PlantError(f"DO-loop simulation gave non-finite states at t = {(k + 1) * dt_d:.6f} d",
                                 (k + 1) * dt_d, z.copy())
        out[n] = np.asarray(self._outputs(z, np.concatenate([[sps[-1], man[-1]], U[-1], influent[-1], [dt_d]]))).ravel()
        return {"t_d": dt_d * np.arange(n + 1), "S_O": out[:, 0], "measured": out[:, 1], "KLa5": out[:, 2],
                "command": out[:, 3], "final_state": z}


__all__ = ["LagChain", "DO_SENSOR", "KLA_ACTUATOR", "FOPDT", "fit_fopdt", "simc_pi", "pi_tf", "loop_transfer",
           "loop_response", "frequency_response", "DEFAULT_W_RAD_D", "loop_metrics", "step_metrics",
           "closed_loop_tracking", "DOLoopSimulator", "MINUTE_D"]
