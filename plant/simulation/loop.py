"""The one simulation loop for every controller, and the result object it returns."""
from __future__ import annotations

import inspect
import time
from dataclasses import dataclass

import numpy as np

from plant.bsm1.layout import N_PLANT_STATES
from plant.bsm1.simulator import NEGATIVE_STATE_TOLERANCE, Simulator
from plant.errors import PlantError
from plant.inputs.influent import Influent
from plant.instrumentation.handles import check_handles
from plant.instrumentation.noise import noise_for_run
from plant.instrumentation.operation import N_OPERATION, Operation
from plant.simulation.contract import ControllerError, Observation, checked_decision, controller_name, optional
from plant.simulation.result import SimulationResult


@dataclass(frozen=True)
class Tape:
    """What a finished run did over its first ``n_steps`` steps, for another run to replay instead of
    simulating them again: ``states`` (n_steps + 1, n_states), the system states at samples 0..n_steps;
    ``operations`` (n_steps, N_OPERATION), the operation vectors in effect over steps 0..n_steps-1;
    ``steps``: {key: (n_steps,)} the step summaries (e.g. the step cost). A run replays a tape while its
    controller's operation is, to the last bit, the one the tape's run applied: the plant then goes
    through the same states, so taking them from the tape gives the numbers simulating them would.
    The first operation that differs ends the replay for good. The tape must come from a run of the
    same plant, influent, start state, noise and step summary (``Stepping`` checks the start state)."""

    states: np.ndarray
    operations: np.ndarray
    steps: dict

    def __post_init__(self):
        n = self.operations.shape[0]
        if self.states.shape[0] != n + 1 or any(np.shape(v) != (n,) for v in self.steps.values()):
            raise ValueError(f"Tape: {self.states.shape[0]} states, {n} operations and step series of "
                             f"{sorted({np.shape(v)[0] for v in self.steps.values()})} values; expected n + 1 "
                             "states for n operations and n values per step series")

    @property
    def n_steps(self) -> int:
        return int(self.operations.shape[0])

    @classmethod
    def of(cls, result: SimulationResult, n_steps: int) -> Tape:
        """The tape of the first ``n_steps`` steps of a full (not compact) ``result``."""
        if result.states is None:
            raise ValueError("Tape.of: a compact result has no states; make the tape from the full result")
        n = min(int(n_steps), result.n_steps)
        return cls(result.states[:n + 1].copy(), result.operations[:n].copy(),
                   {k: np.asarray(v[:n], float).copy() for k, v in result.steps.items()})


class Stepping:
    """The simulation loop one decision interval at a time: what ``simulate`` runs, open for callers
    that decide from outside (a Gymnasium environment, an interactive session).

    ``observation()`` is what a controller would see now; ``advance(operation, info)`` applies the
    operation for the next decision interval (``decision_every`` steps, fewer at the end) and
    returns that interval's summed step summary (or None without a summary); ``result(meta)`` is the
    ``SimulationResult`` of the steps made so far. Arguments as for ``simulate``. Design choice:
    ``simulate`` is this class driven by a controller, so a run made step by step from outside is
    the same arithmetic, in the same order, as a run of ``simulate``.
    """

    def __init__(self, sim: Simulator, influent: Influent, x0: np.ndarray, *, n_steps: int | None = None,
                 decision_every: int = 1, step_summary=None, on_step=None, noise_seed: int = 0,
                 oracle: bool = False, tape: Tape | None = None):
        if decision_every < 1:
            raise ValueError(f"simulate: decision_every must be >= 1, got {decision_every}")
        x0 = np.asarray(x0, float).ravel()
        if x0.size != sim.f.size1_in(0):
            raise ValueError(f"simulate: x0 must have {sim.f.size1_in(0)} entries (system state), got {x0.size}")
        names = sim.state_names
        if not np.isfinite(x0).all():
            i = int(np.flatnonzero(~np.isfinite(x0))[0])
            raise ValueError(f"simulate: the start state x0 has {names[i]} = {float(x0[i])!r}; "
                             "every state must be finite")
        if x0[:N_PLANT_STATES].min() < -NEGATIVE_STATE_TOLERANCE:
            i = int(np.argmin(x0[:N_PLANT_STATES]))
            raise ValueError(f"simulate: the start state x0 has {names[i]} = {x0[i]:g} (state units); plant states "
                             f"must be >= -{NEGATIVE_STATE_TOLERANCE:g}, as the simulator requires of every state")
        dt = influent.dt_d
        n = len(influent) if n_steps is None else int(n_steps)
        if n < 1:
            raise ValueError(f"simulate: n_steps must be >= 1, got {n}")
        if n > len(influent):  # the last sample may be held over the last step, no further
            raise ValueError(f"simulate: the influent {influent.source!r} has {len(influent)} samples "
                             f"({(len(influent) - 1) * dt:g} d from t = {influent.t_d[0]:g} d); the run needs {n} "
                             f"steps ({n * dt:g} d): give a longer influent or fewer steps")
        idx = np.minimum(np.arange(n + 1), len(influent) - 1)
        self.sim, self.influent, self.dt_d, self.n_steps = sim, influent, dt, n
        self.decision_every, self.step_summary, self.on_step = decision_every, step_summary, on_step
        self._summary_takes_t = _takes_t_d(step_summary)
        self.D = influent.data[idx]
        self.weather = None if influent.weather is None else tuple(influent.weather[i] for i in idx)
        self.t = influent.t_d[0] + dt * np.arange(n + 1)
        if callable(getattr(step_summary, "check_span", None)):  # e.g. a price series too short: before any step
            step_summary.check_span(float(self.t[0]), float(self.t[-1]))
        self.X = np.empty((n + 1, x0.size))
        self.OPS = np.empty((n + 1, N_OPERATION))
        self.X[0] = x0
        self.infos: dict = {}
        self.steps: dict = {}
        self.oracle = bool(oracle)
        inst = sim.instrumentation
        self.noise = noise_for_run(inst, noise_seed, float(self.t[0]), n, dt)
        stateful = inst.stateful_sensors
        self._loop_rows = list(sim.functions.loop_noise_rows)
        self._noisy_loops = bool(self._loop_rows) and inst.noise
        self._signals = inst.signals
        self._sd = np.array([s.noise_sd if not s.ideal and inst.noise else 0.0 for s in inst.sensors])
        self._noise_row = np.array([stateful.index(s) if not s.ideal else -1 for s in inst.sensors])
        self._lo = np.array([-np.inf if s.ideal else s.range_min for s in inst.sensors])
        self._hi = np.array([np.inf if s.ideal else s.range_max for s in inst.sensors])
        self.saturations = dict.fromkeys(self._signals, 0)
        self.k = 0  # steps made
        self.last_interval: dict | None = None  # the summary of the decision interval just finished
        self._op_vec = None
        self._operation = None
        self.replayed = 0  # steps taken from the tape
        self._tape = tape
        if tape is not None:
            if tape.states.shape[1] != x0.size or not np.array_equal(tape.states[0], x0):
                raise ValueError("simulate: the tape starts from another state than x0 (or another plant); a tape "
                                 "replays only a run of the same plant from the same start")
            if (step_summary is None) != (not tape.steps):
                raise ValueError("simulate: the tape's step summaries and this run's step_summary do not match "
                                 "(one has them, the other not)")

    @property
    def done(self) -> bool:
        return self.k >= self.n_steps

    def measurements(self, k: int | None = None) -> dict:
        """The measured signals at sample ``k`` (default: now) by name: each sensor's filter output plus
        its noise, saturated to its range (ideal sensors: the true value)."""
        k = self.k if k is None else k
        y = self.sim.read_sensors(self.X[k], self.D[k])
        if self._sd.any():
            e = self.noise.at(self.t[k])
            y = y + np.where(self._noise_row >= 0, e[np.maximum(self._noise_row, 0)], 0.0) * self._sd
        return dict(zip(self._signals, np.minimum(self._hi, np.maximum(self._lo, y)).tolist(), strict=True))

    def observation(self) -> Observation:
        """What a controller sees at the current decision time: the measured signals, and the true
        system state only where the run allows an oracle (``oracle=True``)."""
        k = self.k
        m = self.measurements(k)
        for name, v, lo, hi in zip(self._signals, m.values(), self._lo, self._hi, strict=True):
            if v <= lo or v >= hi:
                self.saturations[name] += 1
        return Observation(self.t[k], self.X[k] if self.oracle else None, self.D[k],
                           None if self.weather is None else self.weather[k], self.last_interval, m)

    def advance(self, operation: Operation, info: dict | None = None, *, limits_checked: bool = False) -> dict | None:
        """Apply ``operation`` over the next decision interval; record the numbers of ``info`` at
        this decision; return the interval's summed step summary (None without a summary). The
        operation is checked against the plant's actuator limits unless the caller did
        (``limits_checked``: ``simulate`` does, naming the controller)."""
        if self.done:
            raise RuntimeError(f"simulate: the run is over (all {self.n_steps} steps made)")
        if not isinstance(operation, Operation):
            raise TypeError(f"the decision is {type(operation).__name__}, expected an Operation")
        n, k0 = self.n_steps, self.k
        if operation is not self._operation:  # an Operation is frozen: the same object, the same vector
            bad = [] if limits_checked else self.sim.params.actuators.violations(operation)
            if bad:
                raise ValueError(f"simulate: the operation at t = {self.t[k0]:.4f} d is outside the plant's actuator "
                                 f"limits (plant.bsm1.parameters.ActuatorLimits): {'; '.join(bad)}")
            self._operation, self._op_vec = operation, operation.vector()
        op_vec = self._op_vec
        for key, val in (info or {}).items():
            if isinstance(val, (int, float, bool, np.integer, np.floating, np.bool_)):
                _series(self.infos, key, n)[k0] = float(val)
        X, D, t, interval = self.X, self.D, self.t, None
        for k in range(k0, min(n, k0 + self.decision_every)):
            self.OPS[k] = op_vec
            tape = self._tape
            if tape is not None and not (k < tape.n_steps and np.array_equal(op_vec, tape.operations[k])):
                tape = self._tape = None  # the run does something else from here on: simulate, for good
            if tape is not None:  # the same state and operation as the tape's run: its next state
                X[k + 1] = tape.states[k + 1]
                self.replayed += 1
            else:
                knots = self.noise.knots(t[k], self.dt_d)[self._loop_rows] if self._noisy_loops else None
                try:
                    X[k + 1] = self.sim.step(X[k], op_vec, D[k], D[k + 1], self.dt_d, t_d=t[k], noise_knots=knots)
                except PlantError as exc:
                    exc.partial = _result(self.sim, t[:k + 1], X[:k + 1], self.OPS[:k + 1], D[:k + 1],
                                          None if self.weather is None else self.weather[:k + 1],
                                          {key: v[:k] for key, v in self.infos.items()},
                                          {key: v[:k] for key, v in self.steps.items()}, {}, self._loop_noise(k + 1))
                    raise
            if self.step_summary is not None:
                if tape is not None:
                    summary = {key: float(v[k]) for key, v in tape.steps.items()}
                elif self._summary_takes_t:
                    summary = self.step_summary(self.sim, X[k], X[k + 1], op_vec, D[k], D[k + 1], self.dt_d, t_d=t[k])
                else:
                    summary = self.step_summary(self.sim, X[k], X[k + 1], op_vec, D[k], D[k + 1], self.dt_d)
                for key, val in summary.items():
                    _series(self.steps, key, n)[k] = float(val)
                # over a decision interval of several steps the controller sees the sum (e.g. its cost)
                interval = dict(summary) if interval is None else {key: interval[key] + float(val)
                                                                    for key, val in summary.items()}
            self.k = k + 1
            if self.on_step is not None:
                self.on_step(k + 1, n)
        self.last_interval = interval
        return interval

    def result(self, meta: dict | None = None) -> SimulationResult:
        """The result of the steps made so far (all of them once ``done``)."""
        k = self.k
        ops = self.OPS[:k + 1].copy()
        ops[k] = self._op_vec
        meta = dict(meta or {})
        meta.setdefault("sensor_saturations", dict(self.saturations))
        return _result(self.sim, self.t[:k + 1], self.X[:k + 1], ops, self.D[:k + 1],
                       None if self.weather is None else self.weather[:k + 1],
                       {key: v[:k] for key, v in self.infos.items()},
                       {key: v[:k] for key, v in self.steps.items()}, meta, self._loop_noise(k + 1))

    def _loop_noise(self, n: int) -> np.ndarray | None:
        """The in-loop sensors' standard-normal noise at the first ``n`` samples (n, n_loop_noise)."""
        if not self._noisy_loops:
            return None
        return self.noise.at(self.t[:n])[self._loop_rows].T


def simulate(sim: Simulator, controller, influent: Influent, x0: np.ndarray, *,
             n_steps: int | None = None, decision_every: int = 1, seed: int | None = None,
             step_summary=None, on_step=None, oracle: bool = False, noise_seed: int | None = None,
             tape: Tape | None = None) -> SimulationResult:
    """Run ``controller`` on the plant over ``influent`` from system state ``x0``.

    One step is one influent sample interval (15 min for BSM1 files). Every ``decision_every``
    steps the controller gets an Observation and returns the Operation for the next steps.
    ``step_summary(sim, x_prev, x_next, op, d0, d1, dt)``, if given, returns a dict of numbers (it is
    also given the step's start time as ``t_d=`` [d] where it takes that keyword, and its
    ``check_span(t0_d, t1_d)``, where it has one, is called with the run's span before the first step),
    recorded per step in ``result.steps`` and summed over each decision interval for the controller's
    next ``obs.last_step`` (e.g. the operation cost of the interval, EUR). ``on_step(k_done, n)`` is
    called after every step (progress). The influent's
    last sample is held over the last step; ``n_steps`` (default: the number of influent samples) may
    not exceed the samples. The loop itself is ``Stepping``.

    The controller sees the measured signals of the plant's sensors (``obs.measured``); the true state
    (``obs.state``) only with ``oracle=True``. ``noise_seed`` seeds the sensor noise (default: ``seed``,
    or 0 without one); with the instrumentation's ``noise_source="official"`` the noise is the official
    BSM1 file read from the run's start instead (no seed; at most 14 d). ``tape``: a ``Tape`` of a run of
    the same plant, influent, start, noise and step summary; its steps are replayed while the controller
    applies the operations it applied (``meta['replayed_steps']`` counts them), the same numbers as
    simulating them.
    """
    if optional(controller, "reads_true_state") and not oracle:
        raise ValueError(f"controller {getattr(controller, 'name', controller)!r} reads the true plant state: "
                         "run it with oracle=True (and name it an oracle in every table), or give it an estimator")
    if noise_seed is None:
        noise_seed = 0 if seed is None else int(seed)
    run = Stepping(sim, influent, x0, n_steps=n_steps, decision_every=decision_every, step_summary=step_summary,
                   on_step=on_step, noise_seed=noise_seed, oracle=oracle, tape=tape)
    name = controller_name(controller)
    meta = {"controller": name,
            "influent": influent.source, "interpolation": sim.interpolation,
            "rtol": sim.rtol, "atol": sim.atol, "oracle": bool(oracle), "noise_seed": int(noise_seed),
            "instrumentation": sim.instrumentation.describe()}
    try:
        controller.reset(seed=seed)
    except Exception as exc:
        raise ControllerError(f"controller {name!r}: reset(seed={seed!r}) raised {type(exc).__name__}: {exc}",
                              name, float(run.t[0])) from exc
    declared = check_handles(optional(controller, "handles"))  # read once: the run's handles
    meta["handles"] = list(declared)
    limits, checked = sim.params.actuators, None
    while not run.done:
        obs = run.observation()
        t0 = time.perf_counter()
        try:
            decision = controller.act(obs)
            elapsed = time.perf_counter() - t0
            operation, info = checked_decision(decision, controller, float(obs.t_d), limits, checked, declared)
            checked = operation
        except Exception as exc:
            err = exc if isinstance(exc, ControllerError) else ControllerError(
                f"controller {name!r} at t = {obs.t_d:.4f} d: act() raised {type(exc).__name__}: {exc}",
                name, float(obs.t_d))
            err.partial = run.result(dict(meta))  # the run up to the failing decision
            if err is exc:
                raise
            raise err from exc
        run.advance(operation, dict(info, decision_time_s=elapsed), limits_checked=True)
    if tape is not None:
        meta["replayed_steps"] = run.replayed
    return run.result(meta)


def _takes_t_d(step_summary) -> bool:
    """Whether ``step_summary`` takes the step's start time as the keyword ``t_d``."""
    if step_summary is None:
        return False
    try:
        params = inspect.signature(step_summary).parameters
    except (TypeError, ValueError):
        return False
    return "t_d" in params or any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())


def _series(group: dict, key: str, n: int) -> np.ndarray:
    """The per-step series ``key`` of ``group`` (NaN where not recorded), made at its first value."""
    arr = group.get(key)
    if arr is None:
        arr = group[key] = np.full(n, np.nan)
    return arr


def _result(sim, t, X, OPS, D, weather, infos, steps, meta, loop_noise=None) -> SimulationResult:
    U = sim.applied_inputs(X, OPS, D, loop_noise)
    meta.setdefault("state_names", list(sim.state_names))
    return SimulationResult(t, X, OPS, D, U, weather, infos, meta, steps)


__all__ = ["simulate", "Stepping", "Tape"]
