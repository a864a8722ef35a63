"""An extended Kalman filter of the whole integrated system from the measured signals only.

Built from the plant's own CasADi system (``plant.bsm1.simulator.Simulator``: the same model, loops, sensors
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
- a divergence guard: a reading whose normalised innovation |y - h| / sqrt(H P H' + R) exceeds
  ``innovation_bound_sd`` is not used (the other readings are); a signal refused in
  ``reinit_after_rejections`` updates running means the estimate has lost the plant, not that the
  sensor lies: the covariance then starts afresh around the estimate and every reading is used
  (without this a wrong start is refused forever: measured, an NH4 estimate 15 g/m3 off for a whole
  day); a step that yields a non-finite state or covariance, or whose prediction fails, falls back to
  the last good estimate and covariance. Each is counted (``n_rejected``, ``n_reinitialised``,
  ``n_failed``) and kept with its time (``failures``), never silently.

The influent is the one the observation carries (what the NMPC's forecast starts from); a plant
that measured only its flow would need a second estimator for it -- left open here.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.linalg import expm

from plant.bsm1.layout import N_PLANT_STATES
from plant.bsm1.simulator import Simulator
from plant.infrastructure.checks import check_fields


@dataclass(frozen=True)
class EKFSettings:
    """The extended Kalman filter's tuning.

    Attributes:
        initial_rel_sd: Initial standard deviation as a share of each state [-].
        process_rel_sd_per_d: Process-noise standard deviation per day as a share of each state [1/d].
        abs_sd: Absolute standard deviation added to both [state units].
        min_measurement_sd_share: Measurement standard-deviation floor as a share of the sensor's range [-].
        innovation_bound_sd: Largest accepted normalised innovation [standard deviations].
        reinit_after_rejections: After this many updates running in which a signal's reading was refused,
            the covariance starts afresh (0: never).
    """

    initial_rel_sd: float = 0.2
    process_rel_sd_per_d: float = 0.05
    abs_sd: float = 0.01
    min_measurement_sd_share: float = 0.01
    innovation_bound_sd: float = 8.0
    reinit_after_rejections: int = 4

    def __post_init__(self):
        check_fields(self, positive=("initial_rel_sd", "process_rel_sd_per_d", "abs_sd", "min_measurement_sd_share",
                                      "innovation_bound_sd"))
        if not (isinstance(self.reinit_after_rejections, int) and self.reinit_after_rejections >= 0):
            raise ValueError(f"EKFSettings.reinit_after_rejections must be an integer >= 0 (0: never), got "
                             f"{self.reinit_after_rejections!r}")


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
        self.n_rejected = self.n_reinitialised = self.n_failed = 0
        self.failures: list = []
        self.x = self.P = None
        self._streak = np.zeros(len(self.signals), int)

    @property
    def estimated(self) -> np.ndarray:
        """Indices of the system states the filter estimates (the others are carried by the model)."""
        return np.flatnonzero(self._uncertain)

    def reset(self, x0: np.ndarray, P_estimated: np.ndarray | None = None) -> None:
        """Start at the guess ``x0`` with the covariance ``P_estimated`` of the ``estimated`` states (None:
        the initial sd of ``EKFSettings``)."""
        self.x = np.asarray(x0, float).copy()
        if P_estimated is None:
            self.P = self._initial_P(self.x)
        else:
            idx = self.estimated
            if np.shape(P_estimated) != (len(idx), len(idx)):
                raise ValueError(f"ExtendedKalmanFilter.reset: P_estimated must be {len(idx)}x{len(idx)} (the "
                                 f"estimated states), got {np.shape(P_estimated)}")
            self.P = np.zeros((len(self.x), len(self.x)))
            self.P[np.ix_(idx, idx)] = P_estimated
        self.n_rejected = self.n_reinitialised = self.n_failed = 0
        self.failures = []
        self._streak = np.zeros(len(self.signals), int)

    def _initial_P(self, x: np.ndarray) -> np.ndarray:
        s = self.settings
        return np.diag(np.where(self._uncertain, (s.initial_rel_sd * np.abs(x) + s.abs_sd) ** 2, 0.0))

    def update(self, obs, op_vec: np.ndarray, d_prev: np.ndarray, dt_d: float) -> np.ndarray:
        """Predict over the interval of ``dt_d`` [d] just run, then correct with ``obs``."""
        return self._step(obs, (op_vec, d_prev, dt_d))

    def correct(self, obs) -> np.ndarray:
        """Correct the current estimate with ``obs`` (no prediction: the first observation)."""
        return self._step(obs, None)

    def _step(self, obs, interval) -> np.ndarray:
        if self.x is None:
            raise RuntimeError("ExtendedKalmanFilter.update before reset(x0)")
        s, x_good, P_good = self.settings, self.x, self.P
        d_now = np.asarray(obs.influent, float)
        try:
            if interval is None:
                x, P = x_good.copy(), P_good.copy()
            else:
                op_vec, d_prev, dt_d = interval
                A = np.asarray(self._A(x_good, op_vec, d_prev))
                Phi = expm(A * dt_d)
                x = self.sim.step(x_good, op_vec, d_prev, d_now, dt_d, t_d=obs.t_d - dt_d)
                q = np.where(self._uncertain, ((s.process_rel_sd_per_d * np.abs(x) + s.abs_sd) ** 2) * dt_d, 0.0)
                # a reduced-order filter: the carried states keep no covariance, so no update reaches them (the
                # linearised settler can have growing modes at the sludge blanket, which would blow them up)
                P = (Phi @ P_good @ Phi.T + np.diag(q)) * self._mask
            y = np.array([obs.measured(n) for n in self.signals])
            H = np.asarray(self._H(x, d_now))
            h = self.sim.read_sensors(x, d_now)
            z = np.abs(y - h) / np.sqrt(np.diag(H @ P @ H.T) + self._r)
            if not np.all(np.isfinite(z)):
                raise FloatingPointError("non-finite innovation")
            out = z > s.innovation_bound_sd
            self._streak = np.where(out, self._streak + 1, 0)
            if s.reinit_after_rejections and np.any(self._streak >= s.reinit_after_rejections):
                # a reading refused again and again is the estimate that is wrong, not the sensor: start the
                # covariance afresh around the estimate and use every reading
                worst = int(np.argmax(self._streak))
                self.failures.append((float(obs.t_d), f"estimator: {self.signals[worst]} refused "
                                      f"{int(self._streak[worst])} times running; covariance re-initialised"))
                self.n_reinitialised += 1
                P = self._initial_P(x)
                out[:] = False
                self._streak[:] = 0
            if np.any(out):  # outliers: those readings are not used, the others are
                worst = int(np.argmax(np.where(out, z, -np.inf)))
                self.n_rejected += 1
                self.failures.append((float(obs.t_d), f"estimator: innovation of {self.signals[worst]} is "
                                      f"{z[worst]:.3g} sd (bound {s.innovation_bound_sd:g}); "
                                      f"{int(out.sum())} reading(s) not used"))
            use = ~out
            if np.any(use):
                Hu, R = H[use], np.diag(self._r[use])
                S = Hu @ P @ Hu.T + R
                K = np.linalg.solve(S, Hu @ P).T
                x = x + K @ (y - h)[use]
                IKH = np.eye(x.size) - K @ Hu
                P = IKH @ P @ IKH.T + K @ R @ K.T
                x[:N_PLANT_STATES] = np.maximum(x[:N_PLANT_STATES], 0.0)
            if not (np.all(np.isfinite(x)) and np.all(np.isfinite(P))):
                raise FloatingPointError("non-finite estimate or covariance")
        except (FloatingPointError, np.linalg.LinAlgError, RuntimeError) as exc:
            self.n_failed += 1
            self.failures.append((float(obs.t_d), f"estimator: {exc}; kept the last good estimate"))
            return x_good.copy()
        self.x, self.P = x, 0.5 * (P + P.T)
        return x.copy()


__all__ = ["EKFSettings", "ExtendedKalmanFilter"]
