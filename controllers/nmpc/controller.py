"""``EconomicNMPC``: the NMPC behind the Controller interface -- the decision loop around the NLP
(``nlp``), with its warm start, its fallback to the previous plan where a solve fails, and its state
source: the true plant state (an oracle) or an estimator of the measured signals
(``controllers.estimator``), kept apart as do-mpc keeps model, optimizer and estimator."""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from plant.bsm1.layout import N_PLANT_STATES, reactor_index
from plant.bsm1.model import INPUT_NAMES
from plant.bsm1.system import SYSTEM_STATE_INDEX
from plant.economics.cost import CostParameters
from plant.instrumentation.handles import decision_key
from plant.instrumentation.loops import LocalLoops, pi_law
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP, Operation
from plant.simulation.contract import Observation
from plant.units.settler import SettlerParameters

from .forecasts import Forecast, make_forecast
from .nlp import transcribe
from .prediction import DO5_INDEX, FROZEN_INDICES, reduced_model, state_indices
from .settings import ESTIMATED_SIGNALS, NMPCSettings


class EconomicNMPC:
    """The NMPC behind the Controller interface (``act`` returns the Operation and an info dict).
    Without an ``estimator`` it plans from the true plant state (an oracle: ``reads_true_state``);
    with one (``controllers.estimator.ExtendedKalmanFilter``) from its estimate of the measured
    signals, started at ``estimator_start`` (a system state guess), or carried on from the end of
    an earlier run (``get_state``/``set_state``)."""

    def __init__(self, model, settings: NMPCSettings | None = None, cost: CostParameters | None = None,
                 forecast: Forecast | None = None, base: Operation = DEFAULT_CLOSED_LOOP,
                 name: str | None = None, ipopt_options: dict | None = None, jit: bool = False,
                 loops: LocalLoops | None = None, estimator=None, estimator_start: np.ndarray | None = None,
                 expand: bool = False):
        self.settings = s = settings or NMPCSettings()
        if estimator is not None and estimator_start is None:
            raise ValueError("EconomicNMPC: an estimator needs estimator_start (the system state it starts from)")
        self.estimator, self.estimator_start = estimator, estimator_start
        self.reads_true_state = estimator is None
        self._est_prev = None  # (t_d, operation vector, influent) of the last decision, for the estimator
        self._x_hat = None
        self._carried = None  # the estimator's state at the end of an earlier run (set_state)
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
                if s.predict_nitrate_loop and base.NO_setpoint_g_m3 is not None and not s.plans_q_a else None)
        self.handles = s.handles
        self._indices = state_indices(s.do_tanks)
        self._fn = reduced_model(model, self.cost, s.fine_smoothing_g_m3, loop, s.do_tanks, s.plans_q_a)
        self._lo = np.array([s.setpoint_min_g_m3] * len(s.do_tanks) + [s.q_a_min_m3_d] * s.plans_q_a)
        self._hi = np.array([s.setpoint_max_g_m3] * len(s.do_tanks) + [s.q_a_max_m3_d] * s.plans_q_a)
        self._priced = self.cost.flat_price_EUR_kWh is None
        self._build(ipopt_options or {}, jit, expand)
        self.reset()

    def _build(self, ipopt_options: dict, jit: bool, expand: bool = False) -> None:
        nlp = transcribe(self._fn, self.settings, self.cost, ipopt_options, jit, expand)
        self._solver, self._warm_solver, self.jit_used = nlp.solver, nlp.warm_solver, nlp.jit_used
        self._n, self._bounds, self._times = nlp.sizes, nlp.bounds, nlp.times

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
        self._now = None  # (plant state, inputs) of the last plan

    def _initial_guess(self, z0: np.ndarray) -> np.ndarray:
        s = self.settings
        if self._w is None:
            sp0 = np.full(s.n_moves, 1.5) if len(self._lo) == 1 else np.tile(self._start_values(), s.n_moves)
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
        z0 = np.r_[np.maximum(x[list(self._indices)], 0.0), xs[SYSTEM_STATE_INDEX["loop.I_NO2"]]]
        pf = x[list(FROZEN_INDICES)]
        u = self._inputs_of(obs)
        self._now = (x, u)  # what a first plan's start values come from
        D = self.forecast(obs.t_d, obs.influent, obs.t_d + self._times)
        if self._priced:  # the tariff's price at each collocation time (a day-ahead price is known)
            D = np.column_stack([D, self.cost.energy_tariff.price_at(obs.t_d + self._times)])
        # moves are penalised from the set-point the plant has now (after a fallback: the replayed one)
        if len(self._lo) == 1:
            prev = self._applied if self._applied is not None else float(
                np.clip(x[DO5_INDEX], s.setpoint_min_g_m3, s.setpoint_max_g_m3))
        else:
            prev = self._applied if self._applied is not None else self._start_values()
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

    def _start_values(self) -> np.ndarray:
        """The handles' values where no plan and no applied decision say otherwise: each planned tank's
        DO now (clipped to the bounds), the Q_a the plant has now."""
        s = self.settings
        if self._now is None:  # no plan yet made (a failure before one): the base's values
            return np.array([2.0] * len(s.do_tanks) + [self.base.Q_a_m3_d] * s.plans_q_a)
        x, u = self._now
        values = [float(np.clip(x[reactor_index(t, "S_O")], s.setpoint_min_g_m3, s.setpoint_max_g_m3))
                  for t in s.do_tanks]
        if s.plans_q_a:
            values.append(float(np.clip(u[INPUT_NAMES.index("Q_a")], s.q_a_min_m3_d, s.q_a_max_m3_d)))
        return np.array(values)

    def operation_of(self, values) -> Operation:
        """The operation that applies one move's ``values`` (the DO set-points of the planned tanks
        [g O2/m3], then Q_a [m3/d] where planned) on the base operation."""
        s = self.settings
        op = self.base
        for t, sp in zip(s.do_tanks, values, strict=False):
            op = op.with_do_setpoint(float(sp), t)
        if s.plans_q_a:
            op = dataclasses.replace(op, NO_setpoint_g_m3=None, Q_a_m3_d=float(values[len(s.do_tanks)]))
        return op

    def predicted(self, obs: Observation, res: dict) -> dict:
        """The plan's predicted trajectory at the collocation times: t [d], effluent S_NH and N_tot
        [g/m3], cost rate [EUR/d], the KLa of each planned tank (``KLa3``-``KLa5``) [1/d], the set-point
        [g/m3] (one column per handle where it plans more than one)."""
        s = self.settings
        n = self._n
        x = self.system_state(obs)[:N_PLANT_STATES]
        Z = res["w"][:n["z"]].reshape(s.degree * s.n_elements, -1)
        D, u = res["influent_forecast"], res["inputs"]  # as the plan saw them
        pf = x[list(FROZEN_INDICES)]
        n_sp = len(self._lo)
        moves = res["setpoints_g_m3"].reshape(-1, n_sp)
        sps = moves[(np.arange(len(self._times)) // s.degree) // s.elements_per_move]
        kla_keys = tuple(f"KLa{t}" for t in s.do_tanks)
        out = {k: [] for k in ("S_NH_e", "N_tot_e", "cost_rate", *kla_keys)}
        for k in range(len(self._times)):
            _, rate, snh, ntot, _, kla = self._fn(Z[k], sps[k], pf, u, D[k])
            values = (rate, snh, ntot, *np.asarray(kla).ravel())
            for key, v in zip(("cost_rate", "S_NH_e", "N_tot_e", *kla_keys), values, strict=True):
                out[key].append(float(np.asarray(v).ravel()[-1]))
        setpoints = sps[:, 0] if n_sp == 1 else sps
        return {"t_d": obs.t_d + self._times, "setpoint_g_m3": setpoints, **{k: np.array(v) for k, v in out.items()}}

    def _active_constraints(self, res: dict) -> str:
        s = self.settings
        if "w" not in res:
            return "no iterate"
        n = self._n
        sl = res["w"][n["z"] + n["sp"]:].reshape(s.n_elements, 2)
        sp = res["setpoints_g_m3"].reshape(-1, len(self._lo))[:, :len(s.do_tanks)].ravel()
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

    def get_state(self) -> dict | None:
        """The estimator's state for a run that carries on from this one's end (plain JSON data; None for
        the oracle, which carries nothing): the estimate [state units] and covariance (of the estimated
        states) at the last decision, the operation and influent applied after it and the decision
        interval [d] (the next run's first observation is one decision interval later: the runs are
        contiguous, ``RunSettings.start`` a ``FromRun`` of this one)."""
        est = self.estimator
        if est is None:
            return None
        if self._est_prev is None or est.x is None:
            return self._carried
        idx = est.estimated
        return {"x": est.x.tolist(), "P": est.P[np.ix_(idx, idx)].tolist(), "operation": self._est_prev[1].tolist(),
                "influent": self._est_prev[2].tolist(), "dt_d": float(self.settings.decision_d)}

    def set_state(self, state: dict | None) -> None:
        """Carry the estimator on from ``state`` (``get_state`` of an earlier run) at the next run's first
        decision, instead of starting it at ``estimator_start``; None: start it there."""
        if state is None or self.estimator is None:
            self._carried = None
            return
        n, k = self.estimator.sim.n_states, len(self.estimator.estimated)
        if np.shape(state.get("x")) != (n,) or np.shape(state.get("P")) != (k, k):
            raise ValueError(f"{self.name}: set_state needs an estimate of {n} states and a {k}x{k} covariance, "
                             f"got {np.shape(state.get('x'))} and {np.shape(state.get('P'))}")
        self._carried = state

    def _estimate(self, obs: Observation) -> dict:
        """Advance the estimator to ``obs``; its info numbers."""
        est = self.estimator
        if self._est_prev is None and self._carried is not None:
            c = self._carried
            est.reset(np.asarray(c["x"], float), np.asarray(c["P"], float))
            n_before = 0
            x = est.update(obs, np.asarray(c["operation"], float), np.asarray(c["influent"], float), c["dt_d"])
        elif self._est_prev is None:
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
        n_sp = len(self._lo)
        if ok:
            self._w = res["w"]
            self._plan = {"setpoints_g_m3": res["setpoints_g_m3"], "t_d": obs.t_d}
            values = res["setpoints_g_m3"][:n_sp]
        else:
            self.n_fallbacks += 1
            self.failures.append((obs.t_d, res["status"], self._active_constraints(res)))
            if self._plan is not None:  # the previous plan, at the current time
                k = int((obs.t_d - self._plan["t_d"]) / s.move_d + 1e-9)
                plan = self._plan["setpoints_g_m3"].reshape(-1, n_sp)
                values = plan[min(k, len(plan) - 1)]
            elif n_sp == 1:
                values = [float(np.clip(self.base.DO_setpoints_g_m3[2] or 2.0, s.setpoint_min_g_m3,
                                        s.setpoint_max_g_m3))]
            else:
                values = self._start_values()
        # IPOPT may relax a bound by ~1e-8
        values = [float(np.clip(v, lo, hi)) for v, lo, hi in zip(values, self._lo, self._hi, strict=True)]
        sp = values[s.do_tanks.index(5)]
        self._applied = sp if n_sp == 1 else np.array(values)
        # numbers only (the Controller contract); a failed solve's status is in self.failures
        info = {"solver_success": bool(res["success"]), "iterations": res["iterations"], "fallback": not ok,
                "n_fallbacks": self.n_fallbacks, "DO_setpoint_g_m3": sp, **est_info}
        if n_sp > 1:
            info.update({decision_key(f"DO{t}"): v for t, v in zip(s.do_tanks, values, strict=False) if t != 5})
            if s.plans_q_a:
                info[decision_key("Q_a")] = values[-1]
        for key in ("solve_time_s", "predicted_cost_EUR"):  # left out where the solver failed: not computed
            if math.isfinite(res[key]):
                info[key] = res[key]
        operation = self.operation_of(values) if n_sp > 1 else self.base.with_do_setpoint(sp)
        if self.estimator is not None:
            self._est_prev = (obs.t_d, operation.vector(), np.asarray(obs.influent, float))
            for name, i in self._estimated.items():
                info[f"estimate.{name}"] = float(self._x_hat[1][i])
        return operation, info


__all__ = ["EconomicNMPC"]
