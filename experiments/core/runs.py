"""One closed-loop run as data (``RunSettings``) and the one function that makes it (``execute``).

Every study describes each of its runs by a ``RunSettings``: the plant (parameters, loop tunings,
integrator), the influent scenario, the controller (a ``ControllerSpec``), the operation cost, the
start state and what to keep. The store key of a run is the hash of that whole object, so a run is
reused for exactly the settings that made it. Runs can build on other runs: a start state taken
from the end of another run (``FromRun``), a controller that starts from what another run taught it
(``RunSettings.trained_by``); those runs are part of the settings, and so of the key.
"""
from __future__ import annotations

import dataclasses
import os
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
import threadpoolctl

from controllers.registry import ControllerContext, ControllerSpec
from plant.bsm1.evaluation import evaluate
from plant.bsm1.simulator import PlantSetup
from plant.bsm1.steady_state import steady_state
from plant.economics.cost import CostParameters, StepCost
from plant.inputs.influent import STEPS_PER_DAY
from plant.inputs.scenarios import RandomWeather, WeatherWeek, Window
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
from plant.simulation.contract import optional
from plant.simulation.loop import Tape, simulate
from plant.simulation.result import SimulationResult

DEFAULT_TRACES = ("DO5_setpoint_g_m3", "tank5.S_NH", "tank5.S_O", "KLa5")


@dataclass(frozen=True)
class SteadyStart:
    """Start from the steady state with the tank-5 DO loop (and the BSM1 nitrate loop) on the mean influent
    of the run's first days.

    Attributes:
        do_setpoint_g_m3: The tank-5 DO set-point [g O2/m3].
        mean_days: The days of the influent averaged [d].
    """

    do_setpoint_g_m3: float = 2.0
    mean_days: float = 7.0


@dataclass(frozen=True)
class BenchmarkStart:
    """The BSM1 protocol's start: the steady state of the BSM1 default closed loop on the first sample of an
    influent, whatever the run's controller. It is found on the run's plant without the ammonium
    cascade; the cascade's integral, where the plant has one, starts at zero. Every controller so starts
    from the one state the BSM1 default starts from.

    Attributes:
        influent: A scenario (the official constant influent).
        do_setpoint_g_m3: The tank-5 DO set-point [g O2/m3] (the nitrate loop at 1 g N/m3).
    """

    influent: object
    do_setpoint_g_m3: float = 2.0


@dataclass(frozen=True)
class FromRun:
    """Start from the final state of another run.

    Attributes:
        run: That run (``RunSettings``).
    """

    run: RunSettings


@dataclass(frozen=True)
class RunSettings:
    """One closed-loop run. Two fields save work and change no number (they are not part of the key):
    ``tape_days`` and ``replay_from``.

    Attributes:
        plant: The plant (``plant.bsm1.simulator.PlantSetup``).
        scenario: The influent (``RandomWeather``, ``WeatherWeek``, ``Window``, ...).
        controller: The controller (``controllers.registry.ControllerSpec``).
        cost: ``CostParameters`` of the per-step cost (the reward of a learning controller).
        start: ``SteadyStart``, ``BenchmarkStart`` or ``FromRun``.
        seed: The controller's seed (and the sensor noise's).
        days: Run length [d] (None: the whole scenario).
        decision_every: Steps per decision [-].
        trained_by: A run whose final controller state this run's controller starts from.
        traces: Named series kept in the store.
        snapshot_days: Times [d from the run's start] at which a learning controller's state is kept
            (``meta['controller_snapshots']``, e.g. an agent's Q weights at the end of each year).
        label: A readable name for files and bars (not part of the key).
        evaluate_from_d: The BSM1 evaluation (``meta['evaluation']``) over the run from this time [d from
            its start] to its end (None: the whole run).
        extra_costs: More ``CostParameters`` whose per-step costs are kept too, in ``steps`` under
            '<i>.<term>' (i = 0, 1, ... their place in the tuple; None: only ``cost``).
        estimator_start: Where a state estimator of the controller starts, a start as ``start`` is (a
            ``FromRun``: that run's final state; a ``BenchmarkStart`` or ``SteadyStart``: the state it
            names; None: the estimator's own nominal start; ``ControllerContext.estimator_start``).
        tape_days: Where > 0, the run's first tape_days [d] are stored as a ``plant.simulation.loop.Tape`` beside
            it (``tape_of``).
        replay_from: A run whose stored tape this run replays for as long as its controller applies the same
            operations (an agent instructed by the operator, replaying the operator's run: ``replayable``),
            simulating the rest; without a stored tape it simulates everything.
    """

    plant: PlantSetup
    scenario: RandomWeather | WeatherWeek | Window
    controller: ControllerSpec
    cost: CostParameters = CostParameters()
    start: SteadyStart | BenchmarkStart | FromRun = SteadyStart()
    seed: int = 0
    days: float | None = None
    decision_every: int = 1
    trained_by: RunSettings | None = None
    traces: tuple = DEFAULT_TRACES
    snapshot_days: tuple = ()
    label: str = field(default="", metadata={"store_key": False})
    evaluate_from_d: float | None = field(default=None, metadata={"store_key": "unless_none"})
    extra_costs: tuple | None = field(default=None, metadata={"store_key": "unless_none"})
    estimator_start: SteadyStart | BenchmarkStart | FromRun | None = field(
        default=None, metadata={"store_key": "unless_none"})
    tape_days: float = field(default=0.0, metadata={"store_key": False})
    replay_from: RunSettings | None = field(default=None, metadata={"store_key": False})

    def __post_init__(self):
        if not (isinstance(self.decision_every, int) and self.decision_every >= 1):
            raise ValueError(f"RunSettings.decision_every must be an integer >= 1, got {self.decision_every!r}")
        if self.days is not None and not self.days > 0:
            raise ValueError(f"RunSettings.days must be None or > 0 d, got {self.days!r}")
        if self.evaluate_from_d is not None and not (isinstance(self.evaluate_from_d, (int, float))
                                                     and self.evaluate_from_d >= 0):
            raise ValueError(f"RunSettings.evaluate_from_d must be None or a time >= 0 d, got {self.evaluate_from_d!r}")
        if self.extra_costs is not None and not all(isinstance(c, CostParameters) for c in self.extra_costs):
            raise ValueError(f"RunSettings.extra_costs must be None or a tuple of CostParameters, got "
                             f"{self.extra_costs!r}")
        if not all(isinstance(d, (int, float)) and d > 0 for d in self.snapshot_days):
            raise ValueError(f"RunSettings.snapshot_days must be times > 0 d, got {self.snapshot_days!r}")
        if not (isinstance(self.tape_days, (int, float)) and self.tape_days >= 0):
            raise ValueError(f"RunSettings.tape_days must be a time >= 0 d, got {self.tape_days!r}")
        if self.replay_from is not None and not replayable(self, self.replay_from):
            raise ValueError(f"RunSettings.replay_from: run {self.label or self.controller.describe()} cannot replay "
                             f"{self.replay_from.label or self.replay_from.controller.describe()}: they differ in more "
                             "than their controller (plant, influent, cost, start, seed and decision interval must "
                             "be the same)")

    def n_steps(self, influent) -> int:
        return len(influent) if self.days is None else int(round(self.days * STEPS_PER_DAY))


@dataclass(frozen=True)
class TapeOf:
    """The store key of a run's tape: its first ``steps`` steps (``RunSettings.tape_days``)."""

    run: RunSettings
    steps: int


REPLAY_FIELDS = ("plant", "scenario", "cost", "start", "seed", "decision_every", "extra_costs")
"""What a run and the run it replays must share: the plant, its influent and start, the noise (seed) and
the step summary (cost); the controller, the length, the traces and what is kept may differ."""


def replayable(rs: RunSettings, donor: RunSettings) -> bool:
    """Whether ``rs`` may replay the tape of ``donor`` (the same ``REPLAY_FIELDS``)."""
    return all(getattr(rs, f) == getattr(donor, f) for f in REPLAY_FIELDS)


def tape_key(rs: RunSettings) -> TapeOf:
    return TapeOf(rs, int(round(rs.tape_days * STEPS_PER_DAY)))


def tape_of(rs: RunSettings, store) -> Tape | None:
    """The stored tape of the run ``rs``, or None (none stored, or a store that keeps none)."""
    load = getattr(store, "load_artifact", None)
    if not callable(load) or rs.tape_days <= 0:
        return None
    found = load(tape_key(rs))
    if found is None:
        return None
    _, arrays = found
    steps = {k[len("step__"):]: v for k, v in arrays.items() if k.startswith("step__")}
    try:
        return Tape(arrays["states"], arrays["operations"], steps)
    except (KeyError, ValueError) as exc:  # a tape file of another layout: simulate instead, and say so
        warnings.warn(f"store: the tape of {rs.label or rs.controller.describe()} is unusable ({exc}); the run "
                      "that replays it simulates every step", RuntimeWarning, stacklevel=2)
        return None


def _save_tape(rs: RunSettings, result: SimulationResult, store) -> None:
    save = getattr(store, "save_artifact", None)
    if rs.tape_days <= 0 or not callable(save):
        return
    tape = Tape.of(result, tape_key(rs).steps)
    save(tape_key(rs), {"n_steps": tape.n_steps},
         {"states": tape.states, "operations": tape.operations, **{f"step__{k}": v for k, v in tape.steps.items()}})


def made(prior: RunSettings, store=None) -> SimulationResult:
    """The result of a run another run builds on: from ``store`` (made and stored there if missing), or
    made now without a store."""
    return store.get_or_run(prior, execute, store=store) if store is not None else execute(prior)


def start_state(rs: RunSettings, sim, influent, store=None) -> np.ndarray:
    """The system state ``rs`` starts from."""
    return state_of(rs.start, rs, sim, influent, store)


def state_of(start, rs: RunSettings, sim, influent, store=None) -> np.ndarray:
    """The system state a start of ``rs`` names (``rs.start`` or ``rs.estimator_start``)."""
    if isinstance(start, FromRun):
        return made(start.run, store).final_state
    if isinstance(start, BenchmarkStart):
        plain = dataclasses.replace(rs.plant, loops=dataclasses.replace(rs.plant.loops, nh4_tank5=None))
        psim = plain.simulator()
        x = steady_state(psim, DEFAULT_CLOSED_LOOP.with_do_setpoint(start.do_setpoint_g_m3),
                         start.influent.influent().data[0])
        return np.r_[x, np.zeros(sim.n_states - psim.n_states)]
    op = DEFAULT_CLOSED_LOOP.with_do_setpoint(start.do_setpoint_g_m3)
    n = max(1, int(round(start.mean_days * STEPS_PER_DAY)))
    return steady_state(sim, op, influent.data[:n].mean(axis=0))


def controller_for(rs: RunSettings, sim, influent, store=None, x0: np.ndarray | None = None):
    """The run's controller, its estimator started and its teacher's state restored; ``x0``: the run's start
    state where already found (an estimator that starts where the plant does reuses it)."""
    if rs.estimator_start is None:
        guess = None
    elif x0 is not None and rs.estimator_start == rs.start:
        guess = x0
    else:
        guess = state_of(rs.estimator_start, rs, sim, influent, store)
    ctrl = rs.controller.build(ControllerContext.of_run(sim, influent, rs.cost, rs.plant, estimator_start=guess))
    if rs.trained_by is not None:
        teacher = made(rs.trained_by, store)
        state = teacher.meta.get("controller_state")
        if state is None or not callable(optional(ctrl, "set_state")):
            raise ValueError(f"run {rs.label or rs.controller.describe()}: trained_by names a run whose controller "
                             "left no state, or this controller cannot take one (needs set_state)")
        ctrl.set_state(state)
    return ctrl


def one_blas_thread() -> None:
    """BLAS on one thread in this process, for every run (``execute`` calls it first).

    Two reasons:
    - numbers: the EKF's products and ``expm`` and IPOPT's linear algebra (the NMPC) round differently
      on one and on several OpenBLAS threads; with one thread everywhere a run's numbers do not depend
      on the cores of the machine, nor on whether it ran in a worker or in this process (tested);
    - speed: the runs are the parallelism, one per core; workers with OpenBLAS on as many threads as
      cores contend for them (``python -m experiments.benchmark --nmpc`` measures both cases).
    NumPy's and SciPy's OpenBLAS are set through threadpoolctl; CasADi's own copy (loaded with its
    IPOPT plugin, not known to threadpoolctl by its file name) is registered with it as an OpenBLAS
    library where already loaded, and ``OPENBLAS_NUM_THREADS=1`` covers it where loaded later."""
    if os.environ.get("OPENBLAS_NUM_THREADS") != "1":  # once per process: a library loaded later reads it
        os.environ["OPENBLAS_NUM_THREADS"] = "1"
    _register_casadi_openblas()
    threadpoolctl.threadpool_limits(limits=1, user_api="blas")


_CASADI_REGISTERED = False


def _register_casadi_openblas() -> None:
    global _CASADI_REGISTERED
    if not _CASADI_REGISTERED:
        class CasadiOpenBLAS(threadpoolctl.OpenBLASController):
            filename_prefixes = ("libcasadi-tp-openblas",)

        threadpoolctl.register(CasadiOpenBLAS)
        _CASADI_REGISTERED = True


def execute(rs: RunSettings, store=None, on_step=None) -> SimulationResult:
    """Make the run: a compact ``SimulationResult`` with the per-step cost terms (``steps``), the
    decision infos, the named ``traces``, the BSM1 evaluation over the whole run
    (``meta['evaluation']``) and the controller's final state (``meta['controller_state']``). BLAS runs
    on one thread (``one_blas_thread``), in a worker or in this process alike."""
    one_blas_thread()
    started, cpu_started = time.perf_counter(), time.process_time()
    influent = rs.scenario.influent()
    n = rs.n_steps(influent)
    t0 = float(influent.t_d[0])
    rs.cost.energy_tariff.check_span(t0, t0 + n * influent.dt_d)  # a price series too short: before any work
    sim = rs.plant.simulator()
    x0 = start_state(rs, sim, influent, store)
    ctrl = controller_for(rs, sim, influent, store, x0)
    snapshots, when = {}, {int(round(d * STEPS_PER_DAY)): d for d in rs.snapshot_days}
    get_state = optional(ctrl, "get_state")

    def after_step(k_done, n_total):
        if k_done in when and callable(get_state):
            snapshots[f"{when[k_done]:g}"] = get_state()
        if on_step is not None:
            on_step(k_done, n_total)

    # a controller that reads the true state is an oracle by its own spec (named so in its label);
    # every other controller sees only the plant's sensors
    oracle = bool(optional(ctrl, "reads_true_state"))
    summary = StepCost(rs.cost) if rs.extra_costs is None else StepCosts(rs.cost, rs.extra_costs)
    tape = tape_of(rs.replay_from, store) if rs.replay_from is not None else None
    if tape is not None and not np.array_equal(tape.states[0], x0):
        tape = None  # made from another start state (e.g. an edited start run): simulate everything
    res = simulate(sim, ctrl, influent, x0, n_steps=n, decision_every=rs.decision_every, seed=rs.seed,
                   step_summary=summary, on_step=after_step if when else on_step, oracle=oracle, tape=tape)
    _save_tape(rs, res, store)
    t_from = res.t_d[0] if rs.evaluate_from_d is None else res.t_d[0] + rs.evaluate_from_d
    ev = evaluate(sim, res, t_from, res.t_d[-1])
    out = res.compact(rs.traces)
    out.meta.update(evaluation=_plain(ev), controller_name=ctrl.name,
                    controller_state=get_state() if callable(get_state) else None,
                    controller_snapshots=snapshots, compute_s=time.perf_counter() - started,
                    cpu_s=time.process_time() - cpu_started,
                    n_fallbacks=int(optional(ctrl, "n_fallbacks")),
                    failures=[list(map(str, f)) for f in optional(ctrl, "failures")][:50])
    return out


class StepCosts:
    """The per-step cost of ``cost`` (``StepCost``'s terms, as the controller sees them) and of each of
    ``extra`` (``CostParameters``), the latter under '<i>.<term>'."""

    def __init__(self, cost: CostParameters, extra: tuple):
        self.main, self.extra = StepCost(cost), [StepCost(c) for c in extra]

    def check_span(self, t0_d: float, t1_d: float) -> None:
        for s in (self.main, *self.extra):
            s.check_span(t0_d, t1_d)

    def __call__(self, sim, x_prev, x_next, op, d0, d1, dt, *, t_d: float | None = None) -> dict:
        out = self.main(sim, x_prev, x_next, op, d0, d1, dt, t_d=t_d)
        for i, s in enumerate(self.extra):
            out.update({f"{i}.{k}": v for k, v in s(sim, x_prev, x_next, op, d0, d1, dt, t_d=t_d).items()})
        return out


def _plain(obj):
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.integer, np.floating, np.bool_)):
        return obj.item()
    return obj


__all__ = ["RunSettings", "SteadyStart", "BenchmarkStart", "FromRun", "StepCosts", "execute", "DEFAULT_TRACES",
           "TapeOf", "replayable", "tape_of", "REPLAY_FIELDS"]
