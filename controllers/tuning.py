"""Control-design tools for the plant's loops, as a control engineer uses them: sensor and actuator
lag chains, the PI's transfer function, FOPDT fit, SIMC tuning, margins and step-response figures of
merit (python-control). The DO-loop study (``experiments/do_loop_analysis``) and the ABAC tuning
(``controllers.abac``) are built on them.

The loop: PI controller -> KLa5 actuator -> plant (KLa5 to S_O,5) -> DO sensor -> PI. Sensor and
actuator follow the BSM1 sensor/actuator models (the BSM1 package's ``sensorinit.m``; its numbers in
the shipped ``experiments/data/bsm1_reference.json``, section ``parameters``): DO sensor class A,
T90 = 1 min as two equal first-order lags; KLa actuator T90 = 4 min, two lags. Time is in days
throughout (frequencies rad/d); the tables convert to minutes.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import control
import numpy as np
from scipy.optimize import least_squares
from scipy.special import gammaincinv

from plant.instrumentation.loops import PIParameters, bsm1_do_pi
from plant.instrumentation.sensors import KLA_ACTUATOR as PLANT_KLA_ACTUATOR
from plant.instrumentation.sensors import SENSOR_CLASSES

MINUTE_D = 1.0 / 1440.0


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


DO_SENSOR = LagChain(t90_d=SENSOR_CLASSES["A"].T90_min * MINUTE_D, n=SENSOR_CLASSES["A"].order)
"""The BSM1 class-A DO sensor of ``plant.instrumentation.sensors`` (T90 1 min, 2 lags) as a lag chain; no noise."""
KLA_ACTUATOR = LagChain(t90_d=PLANT_KLA_ACTUATOR.T90_min * MINUTE_D, n=PLANT_KLA_ACTUATOR.order)
"""The BSM1 KLa actuator of ``plant.instrumentation.sensors`` (T90 4 min, 2 lags) as a lag chain."""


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


__all__ = ["LagChain", "DO_SENSOR", "KLA_ACTUATOR", "MINUTE_D", "FOPDT", "fit_fopdt", "simc_pi", "pi_tf",
           "loop_transfer", "frequency_response", "loop_response", "loop_metrics", "step_metrics",
           "closed_loop_tracking", "DEFAULT_W_RAD_D"]
