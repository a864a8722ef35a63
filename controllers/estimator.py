"""An extended Kalman filter of the whole integrated system from the measured signals only.

Built from the plant's own CasADi system (``plant.system.Simulator``: the same model, loops, sensors
and actuators the plant runs), so the NMPC can plan from an estimate instead of the true state.

Every decision it
1. predicts: the estimate is integrated over the interval just finished with the operation that was
   applied and the influent at both ends (``Simulator.step``, no noise); the covariance with the
   transition matrix expm(A dt) of the right-hand side's Jacobian A at the interval's start, plus
   the process noise Q;
2. updates with the measured signals: y = h(x) + v, h the sensors' noise-free readings
   (``Simulator.measure``: the last filter state of a non-ideal sensor), v of the sensor's noise sd;
   Joseph form; the plant states are kept >= 0.

Tuning (``EKFSettings``, chosen here, documented in the comparison report):
- initial sd: ``initial_rel_sd`` of each state (20 %) plus ``abs_sd``;
- process noise per day: (``process_rel_sd_per_d`` (5 %) of each state + ``abs_sd``)^2 * dt: it
  lets the slow particulates drift toward what the sensors imply;
- measurement sd: each sensor's noise sd, at least ``min_measurement_sd_share`` (1 %) of its range
  (an ideal sensor has no noise, and a zero sd would make the update singular);
- a divergence guard: a measurement whose normalised innovation |y - h| / sqrt(S) exceeds
  ``innovation_bound_sd`` in any signal is not used (the prediction stands); a step that yields a
  non-finite state or covariance, or whose prediction fails, falls back to the last good estimate
  and covariance. Both are counted (``n_rejected``) and kept with their time (``failures``), never
  silently.

The influent is the one the observation carries (what the NMPC's forecast starts from); a plant
that measured only its flow would need a second estimator for it -- left open here.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.linalg import expm

from plant.components import N_PLANT_STATES
from plant.parameters import _check_fields
from plant.system import Simulator


@dataclass(frozen=True)
class EKFSettings:
    """initial_rel_sd: initial sd as a share of each state (-); process_rel_sd_per_d: process-noise sd
    per day as a share of each state (1/d); abs_sd: absolute sd added to both (state units);
    min_measurement_sd_share: measurement sd floor as a share of the sensor's range (-);
    innovation_bound_sd: largest accepted normalised innovation (sd units)."""

    initial_rel_sd: float = 0.2
    process_rel_sd_per_d: float = 0.05
    abs_sd: float = 0.01
    min_measurement_sd_share: float = 0.01
    innovation_bound_sd: float = 8.0

    def __post_init__(self):
        _check_fields(self, positive=("initial_rel_sd", "process_rel_sd_per_d", "abs_sd", "min_measurement_sd_share",
                                      "innovation_bound_sd"))


class ExtendedKalmanFilter:
    """The EKF over ``sim``'s system state. ``reset(x0)`` starts it at the guess ``x0``; ``update(obs,
    op_vec, d_prev, dt_d)`` takes the observation after an interval of ``dt_d`` [d] run with operation
    vector ``op_vec`` from influent ``d_prev``, and returns the estimate."""

    def __init__(self, sim: Simulator, settings: EKFSettings | None = None):
        self.sim, self.settings = sim, settings or EKFSettings()
        xs = ca.SX.sym("xs", sim.n_states)
        op = ca.SX.sym("op", sim.f.size1_in(1))
        d = ca.SX.sym("d", sim.f.size1_in(2))
        self._A = ca.Function("ekf_A", [xs, op, d], [ca.jacobian(sim.f(xs, op, d), xs)])
        self._H = ca.Function("ekf_H", [xs, d], [ca.jacobian(sim.measure(xs, d), xs)])
        inst = sim.instrumentation
        self.signals = inst.signals
        self._r = np.array([max(s.noise_sd if inst.noise else 0.0,
                                self.settings.min_measurement_sd_share * (s.range_max - s.range_min))
                            for s in inst.sensors]) ** 2
        # estimated: the solubles of the reactors and the settler, the loop, sensor and actuator states;
        # carried by the model alone: the particulates and the settler's TSS, which move over days and
        # are not observable from these sensors in hours (estimating them was measured to blow the
        # settler's TSS up within 8 h: the linearised settling fluxes have growing modes)
        names = sim.state_names
        self._uncertain = np.array([not (n.startswith("tank") and n.split(".")[1].startswith("X_"))
                                    and not (n.startswith("settler") and n.endswith(".TSS")) for n in names])
        self._mask = np.outer(self._uncertain, self._uncertain).astype(float)
        self.n_rejected = 0
        self.failures: list = []
        self.x = self.P = None

    def reset(self, x0: np.ndarray) -> None:
        s = self.settings
        self.x = np.asarray(x0, float).copy()
        self.P = np.diag(np.where(self._uncertain, (s.initial_rel_sd * np.abs(self.x) + s.abs_sd) ** 2, 0.0))
        self.n_rejected, self.failures = 0, []

    def update(self, obs, op_vec: np.ndarray, d_prev: np.ndarray, dt_d: float) -> np.ndarray:
        if self.x is None:
            raise RuntimeError("ExtendedKalmanFilter.update before reset(x0)")
        s, x_good, P_good = self.settings, self.x, self.P
        d_now = np.asarray(obs.influent, float)
        try:
            A = np.asarray(self._A(x_good, op_vec, d_prev))
            Phi = expm(A * dt_d)
            x = self.sim.step(x_good, op_vec, d_prev, d_now, dt_d, t_d=obs.t_d - dt_d)
            q = np.where(self._uncertain, ((s.process_rel_sd_per_d * np.abs(x) + s.abs_sd) ** 2) * dt_d, 0.0)
            # a reduced-order filter: the carried states keep no covariance, so no update reaches them (the
            # linearised settler can have growing modes at the sludge blanket, which would blow them up)
            P = (Phi @ P_good @ Phi.T + np.diag(q)) * self._mask
            y = np.array([obs.measured(n) for n in self.signals])
            H = np.asarray(self._H(x, d_now))
            h = np.asarray(self.sim.measure(x, d_now)).ravel()
            S = H @ P @ H.T + np.diag(self._r)
            innov = y - h
            z = np.abs(innov) / np.sqrt(np.diag(S))
            if not np.all(np.isfinite(z)):
                raise FloatingPointError("non-finite innovation")
            if not np.all(z <= s.innovation_bound_sd):  # an outlier: no update, the prediction stands
                worst = int(np.argmax(z))
                self.n_rejected += 1
                self.failures.append((float(obs.t_d), f"estimator: innovation of {self.signals[worst]} is "
                                      f"{z[worst]:.3g} sd (bound {s.innovation_bound_sd:g}); update skipped"))
                self.x, self.P = x, 0.5 * (P + P.T)
                return x.copy()
            K = np.linalg.solve(S, H @ P).T
            x = x + K @ innov
            IKH = np.eye(x.size) - K @ H
            P = IKH @ P @ IKH.T + K @ np.diag(self._r) @ K.T
            x[:N_PLANT_STATES] = np.maximum(x[:N_PLANT_STATES], 0.0)
            if not (np.all(np.isfinite(x)) and np.all(np.isfinite(P))):
                raise FloatingPointError("non-finite estimate or covariance")
        except (FloatingPointError, np.linalg.LinAlgError, RuntimeError) as exc:
            self.n_rejected += 1
            self.failures.append((float(obs.t_d), f"estimator: {exc}; kept the last good estimate"))
            return x_good.copy()
        self.x, self.P = x, 0.5 * (P + P.T)
        return x.copy()


__all__ = ["EKFSettings", "ExtendedKalmanFilter"]
