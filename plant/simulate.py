"""The one simulation loop for every controller, and the result object it returns."""
from __future__ import annotations

import inspect
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .components import N_COMP, N_PLANT_STATES
from .control import ControllerError, Observation, checked_decision, controller_name, optional
from .evaluation import EvaluationInput, assess, tss
from .files import arrays_sha256, atomic_write
from .handles import check_handles
from .influent import Influent
from .model import INPUT_NAMES
from .operation import N_OPERATION, OP, Operation
from .sensors import noise_for_run
from .simulator import NEGATIVE_STATE_TOLERANCE, PlantError, Simulator, map_rows
from .system import SYSTEM_STATE_NAMES


@dataclass
class SimulationResult:
    """Samples of a simulation at t_k = t_0 + k dt, k = 0..n.

    t_d (n+1,) [d]; states (n+1, 149) system states; operations (n+1, 19) operation vectors in
    effect from t_k (slots ``plant.operation.OPERATION_SLOTS``); influent (n+1, 14); inputs (n+1, 8)
    plant inputs applied at t_k (``plant.model.INPUT_NAMES``: Q_a, Q_r, Q_w [m3/d], KLa1..5 [1/d]);
    weather: labels per sample or None; infos: per-decision numeric info (e.g. solve_time_s), each an
    array of length n; steps: per-step values of the step summary (e.g. cost_EUR), each of length n;
    traces: named series kept by ``compact`` (length n+1 for samples, n for steps); meta: JSON-able
    description (settings, evaluation, controller state).

    A compact result (``compact``) drops the full arrays (states etc. are None) and keeps the named
    traces and the final state; ``trace(name)`` reads either kind by name.
    """

    t_d: np.ndarray
    states: np.ndarray | None
    operations: np.ndarray | None
    influent: np.ndarray | None
    inputs: np.ndarray | None
    weather: tuple | None = None
    infos: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    steps: dict = field(default_factory=dict)
    traces: dict = field(default_factory=dict)
    end_state: np.ndarray | None = None

    ARRAYS = ("t_d", "states", "operations", "influent", "inputs", "end_state")

    @property
    def n_steps(self) -> int:
        return int(self.t_d.size - 1)

    @property
    def dt_d(self) -> float:
        return float(self.t_d[1] - self.t_d[0])

    @property
    def final_state(self) -> np.ndarray:
        """The system state at the last sample (149,)."""
        if self.end_state is not None:
            return np.array(self.end_state, float)
        return self.states[-1].copy()

    def index_of(self, t_d: float) -> int:
        """Sample index of time ``t_d`` [d] (nearest sample)."""
        k = int(round((t_d - self.t_d[0]) / self.dt_d))
        if not 0 <= k < self.t_d.size:
            raise ValueError(f"t = {t_d} d is outside the simulated span "
                             f"[{self.t_d[0]}, {self.t_d[-1]}] d")
        return k

    def trace(self, name: str) -> np.ndarray:
        """A named series: a kept trace, a step value ('cost_EUR'), a decision info, a system state
        ('tank5.S_NH'), an operation slot ('DO5_setpoint_g_m3') or a plant input ('KLa5')."""
        if name in self.traces:
            return self.traces[name]
        if name in self.steps:
            return self.steps[name]
        if name in self.infos:
            return self.infos[name]
        index = self.meta.get("state_names") or SYSTEM_STATE_NAMES
        if self.states is not None and name in index:
            return self.states[:, index.index(name)]
        if self.operations is not None and name in OP:
            return self.operations[:, OP[name]]
        if self.inputs is not None and name in INPUT_NAMES:
            return self.inputs[:, INPUT_NAMES.index(name)]
        avail = sorted(self.traces) + sorted(self.steps) + sorted(self.infos)
        if self.states is not None:
            avail += ["<system state name, e.g. tank5.S_NH>", "<operation slot, e.g. DO5_setpoint_g_m3>",
                      "<input, e.g. KLa5>"]
        raise KeyError(f"no trace {name!r} in this result; available: {avail}")

    def compact(self, names=()) -> SimulationResult:
        """A result without the full arrays: the step values, infos, the named traces and the final state."""
        traces = {n: np.asarray(self.trace(n)) for n in names}
        return SimulationResult(self.t_d.copy(), None, None, None, None, self.weather, dict(self.infos),
                                dict(self.meta), dict(self.steps), traces, self.final_state)

    def arrays(self) -> dict:
        """{name: array} of everything ``save`` writes but the metadata (the states and the like, the
        infos, steps and traces under their prefixes)."""
        arrays = {k: getattr(self, k) for k in self.ARRAYS if getattr(self, k) is not None}
        arrays.update({f"info__{k}": v for k, v in self.infos.items()})
        arrays.update({f"step__{k}": v for k, v in self.steps.items()})
        arrays.update({f"trace__{k}": v for k, v in self.traces.items()})
        return arrays

    def content_sha256(self) -> str:
        """The SHA-256 of the result's numbers (``arrays``: names, dtypes, shapes and bytes, in name order)
        and its weather labels: what a stored run's file carries and is checked against on loading."""
        return arrays_sha256(self.arrays(), json.dumps(list(self.weather) if self.weather is not None
                                                       else None).encode())

    def save(self, path) -> None:
        """Write one compressed .npz atomically (``plant.files.atomic_write``); a failed write raises
        ``FileWriteError`` naming the file."""
        path = Path(path)
        arrays = self.arrays()
        meta = dict(self.meta, weather=list(self.weather) if self.weather is not None else None)
        atomic_write(path, lambda tmp: np.savez_compressed(tmp, meta=np.array(json.dumps(meta)), **arrays))

    @classmethod
    def load(cls, path) -> SimulationResult:
        """Read a saved result; any unreadable, truncated or inconsistent file raises ValueError naming it."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                parts = {pre: {k[len(pre):]: z[k] for k in z.files if k.startswith(pre)}
                         for pre in ("info__", "step__", "trace__")}
                arrays = {k: (z[k] if k in z.files else None) for k in cls.ARRAYS}
        except Exception as exc:  # zipfile, zlib, OSError, JSON, missing keys: all mean "not readable"
            raise ValueError(f"{path}: not a readable simulation result ({type(exc).__name__}: {exc})") from None
        if arrays["t_d"] is None:
            raise ValueError(f"{path}: not a simulation result (no t_d)")
        w = meta.pop("weather", None)
        res = cls(arrays["t_d"], arrays["states"], arrays["operations"], arrays["influent"], arrays["inputs"],
                  tuple(w) if w is not None else None, parts["info__"], meta, parts["step__"], parts["trace__"],
                  arrays["end_state"])
        n = res.t_d.size
        for name in ("states", "operations", "influent", "inputs"):
            a = getattr(res, name)
            if a is not None and a.shape[0] != n:
                raise ValueError(f"{path}: field {name} has {a.shape[0]} rows, expected {n}")
        for kind, group in (("info", res.infos), ("step", res.steps)):
            for k, v in group.items():
                if v.shape[0] != n - 1:
                    raise ValueError(f"{path}: {kind} {k!r} has {v.shape[0]} values, expected {n - 1}")
        if res.weather is not None and len(res.weather) != n:
            raise ValueError(f"{path}: {len(res.weather)} weather labels for {n} samples")
        return res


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
                                 f"limits (plant.parameters.ActuatorLimits): {'; '.join(bad)}")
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
    meta = {"controller": name, "handles": list(check_handles(optional(controller, "handles"))),
            "influent": influent.source, "interpolation": sim.interpolation,
            "rtol": sim.rtol, "atol": sim.atol, "oracle": bool(oracle), "noise_seed": int(noise_seed),
            "instrumentation": sim.instrumentation.describe()}
    try:
        controller.reset(seed=seed)
    except Exception as exc:
        raise ControllerError(f"controller {name!r}: reset(seed={seed!r}) raised {type(exc).__name__}: {exc}",
                              name, float(run.t[0])) from exc
    limits, checked = sim.params.actuators, None
    while not run.done:
        obs = run.observation()
        t0 = time.perf_counter()
        try:
            decision = controller.act(obs)
            elapsed = time.perf_counter() - t0
            operation, info = checked_decision(decision, controller, float(obs.t_d), limits, checked)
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


def stream_samples(sim: Simulator, result: SimulationResult, k0: int, k1: int):
    """Effluent and underflow compositions with flows at samples k0..k1-1 (each (n, 14))."""
    eff, und = map_rows(sim.model.streams, result.states[k0:k1, :N_PLANT_STATES], result.inputs[k0:k1],
                        result.influent[k0:k1], outputs=(0, 1))
    return eff, und


def tss_inventory_kg(sim: Simulator, x: np.ndarray) -> float:
    """TSS mass [kg SS] in the reactors and the settler for plant/system state ``x``."""
    p = sim.params
    c = x[:5 * N_COMP].reshape(5, N_COMP)
    reactors = float(np.sum(tss(c) * np.asarray(p.volumes_m3)))
    st = p.settler
    settler = float(np.sum(x[5 * N_COMP:5 * N_COMP + st.n_layers]) * st.area_m2 * st.layer_height_m)
    return (reactors + settler) / 1000.0


def evaluate(sim: Simulator, result: SimulationResult, t_start_d: float, t_end_d: float) -> dict:
    """BSM1 performance criteria over samples with t in [t_start_d, t_end_d)."""
    k0, k1 = result.index_of(t_start_d), result.index_of(t_end_d)
    if k1 <= k0:
        raise ValueError(f"evaluate: empty window [{t_start_d}, {t_end_d}) d")
    eff, und = stream_samples(sim, result, k0, k1)
    U = result.inputs[k0:k1]
    inp = EvaluationInput(
        effluent=eff[:, :N_COMP], underflow=und[:, :N_COMP], Q_e=eff[:, N_COMP],
        Q_w=U[:, INPUT_NAMES.index("Q_w")], Q_r=U[:, INPUT_NAMES.index("Q_r")],
        Q_a=U[:, INPUT_NAMES.index("Q_a")], KLa=U[:, [INPUT_NAMES.index(f"KLa{j}") for j in range(1, 6)]],
        influent=result.influent[k0:k1],
        tss_inventory_start_kg=tss_inventory_kg(sim, result.states[k0]),
        tss_inventory_end_kg=tss_inventory_kg(sim, result.states[k1]), dt=result.dt_d)
    return assess(inp, sim.params)


__all__ = ["simulate", "Stepping", "SimulationResult", "Tape", "evaluate", "stream_samples", "tss_inventory_kg"]
