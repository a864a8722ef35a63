"""``BSM1Env``: one episode of a study's plant as a Gymnasium environment.

An episode with seed s is the study's run with seed s (``BSM1Env.run_settings``: the preset's
``run_settings(arm, s)`` with the agent as the controller): its plant, cost, start state and random
weather drawn with s, over its first ``days``; the agent decides the tank-5 DO set-point every
``decision_interval_min``, the BSM1 default nitrate loop and the local PI loops doing the rest. It is
stepped by the same loop as every study run (``plant.simulation.loop.Stepping``, which ``simulate``
drives), so an agent acting through the environment and the same agent run by ``simulate`` give the
same numbers to the last digit.

Options: the keyword arguments of ``gymnasium.make``, the fields of ``EnvOptions`` (where the episode
comes from and how long it is) and of ``controllers.rl_interface.InterfaceOptions`` (what the agent
observes and how its action acts); any other name, or an invalid value, raises ValueError naming it.
Where a box action sets the DO of more tanks than tank 5 (``handles``), the plant has a DO loop, sensor
and KLa actuator in each of those tanks as tank 5 has (``Instrumentation.with_do_loops``), and every
handle not named keeps the BSM1 default loop.

Choices made here:
- observation: one flat float64 ``Box`` (names in ``observation_names``), so any algorithm takes
  it; float64 keeps the plant's values exact for the adapters; unbounded, since no state has a
  guaranteed upper bound (Gymnasium's checker advises bounds: advice, not a failure);
- reward: minus the operation cost of the decision interval [EUR] (the study's ``StepCost``, summed
  over the interval's steps); ``info`` holds the cost terms (``energy_EUR``, ``sludge_EUR``,
  ``fines_EUR``, ``cost_EUR``), the set-point applied, the time and weather, and the effluent quality
  of the interval: the effluent quality ``EQ_kgPU`` [kg PU] (the BSM1 EQI weights, trapezoid over
  the steps) and its mean rate ``EQ_kgPU_d``, and the effluent concentrations at the interval's end
  [g/m3]; like the cost, the quality at both ends of a step is taken with the interval's operation;
- an episode ends by time only: ``truncated`` at its end, ``terminated`` never (no failure state;
  an integrator failure raises ``PlantError``);
- ``reset(seed=s)`` reproduces the episode exactly (weather, start state, every number); without a
  seed the episode's seed is drawn from the environment's generator and reported in ``info['seed']``;
- the simulator is built once per plant and process (``PlantSetup.simulator``), so resets are cheap;
- the environment pickles and deep-copies (vectorised and multiprocess RL tooling needs it): the
  episode so far is kept and the CasADi functions, which do not pickle, are rebuilt where it is
  restored; a restored environment goes on with exactly the numbers the original would.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import gymnasium
import numpy as np

from controllers.registry import ControllerSpec, spec
from controllers.rl_interface import MULTI_HANDLES, Interface, InterfaceOptions, agent_defaults
from plant.bsm1.evaluation import quality_variables
from plant.bsm1.layout import N_PLANT_STATES
from plant.bsm1.parameters import EvaluationParameters
from plant.economics.cost import StepCost
from plant.infrastructure.casadi_calls import map_rows
from plant.inputs.influent import STEPS_PER_DAY
from plant.simulation.contract import Observation
from plant.simulation.loop import Stepping
from plant.units.components import N_COMP

from ..core.runs import RunSettings, start_state
from . import ENV_ID

STEP_MIN = 24 * 60 / STEPS_PER_DAY  # one influent sample interval [min]
DEFAULT_PRESET = "paper"
EFFLUENT_VARIABLES = ("S_NH", "S_NO", "N_tot", "TSS", "COD", "BOD5")
REWARDS = ("cost", "energy_violations")
"""What an environment's reward is minus (``EnvOptions.reward``)."""
LIMITED = ("S_NH", "N_tot")
"""The effluent variables whose excess over the BSM1 limits the 'energy_violations' reward weighs."""


def _bad(option: str, message: str) -> ValueError:
    return ValueError(f"{ENV_ID} option {option}: {message}")


def study_preset(preset):
    """The ``ITPIStudySettings`` of a preset name (or a ``ITPIStudySettings`` as it is)."""
    from ..setups.itpi import ITPIStudySettings
    if isinstance(preset, ITPIStudySettings):
        return preset
    if not isinstance(preset, str):
        raise _bad("preset", f"expected a preset name or a ITPIStudySettings, got {preset!r}")
    from ..setups.presets import preset as find
    try:
        return find(preset)
    except ValueError as exc:
        raise _bad("preset", str(exc)) from None


@dataclass(frozen=True)
class EnvOptions:
    """The options of ``BSM1Env``: its episode's origin and length here, what the agent observes and does in
    ``interface``. ``EnvOptions.of(**kwargs)`` takes them all by name, as ``gymnasium.make`` passes them.

    Attributes:
        preset: A study preset name ('paper', ...; ``experiments.setups.presets``) or an
            ``ITPIStudySettings``: plant, weather, influent and cost form.
        days: Episode length [d] in whole 15-min steps: the first ``days`` of the preset's run (None: all
            of it). A preset's warm-up (the 'paper' preset's 112 d of constant and dry influent) is part
            of the run, so short episodes on the weather need ``skip_days`` or a preset without one.
        decision_interval_min: Time between decisions [min], a multiple of the 15-min step.
        skip_days: The episode starts at this day of the preset's influent [d], from the steady state on
            the mean influent of the days after it, as a run starts: past a preset's warm-up each
            episode is random weather.
        reward: What the reward is minus: 'cost' (the interval's operation cost of the preset's cost
            form [EUR]) or 'energy_violations' (its energy cost plus ``violation_weight_EUR_per_g_m3_d`` times
            the S_NH and N_tot concentrations above their BSM1 limits integrated over the interval [g/m3 d]:
            the constrained problem of an agent on every handle, its multiplier the weight).
        violation_weight_EUR_per_g_m3_d: The weight of the effluent's excess over its limits [EUR per
            g/m3 d] (reward 'energy_violations').
        reward_baseline_g_m3: Subtract from the reward's objective that of a shadow plant run alongside
            over the same episode (the same weather, start and sensor noise) under a constant DO set-point of
            this [g O2/m3] on the action's tanks: it does not depend on the agent's actions, so the optimal
            policy is the same, and what is left of the reward is what the actions change (None: none).
        interface: What the agent observes and how its action acts (``InterfaceOptions``; its fields
            are options of the environment too).
    """

    preset: object = DEFAULT_PRESET
    days: float | None = None
    decision_interval_min: float = STEP_MIN
    skip_days: int = 0
    reward: str = "cost"
    violation_weight_EUR_per_g_m3_d: float = 0.0
    reward_baseline_g_m3: float | None = None
    interface: InterfaceOptions = InterfaceOptions()

    def __post_init__(self):
        d = self.days
        if d is not None and (isinstance(d, bool) or not isinstance(d, (int, float, np.integer, np.floating))
                              or not d > 0 or not np.isfinite(d)):
            raise _bad("days", f"expected a finite episode length > 0 d, got {d!r}")
        if d is not None:
            n = d * STEPS_PER_DAY
            if abs(n - round(n)) > 1e-6 or round(n) < 1:
                raise _bad("days", f"expected a whole number of {STEP_MIN:g}-min steps, got {d!r} d")
        m = self.decision_interval_min
        ok = isinstance(m, (int, float, np.integer, np.floating)) and not isinstance(m, bool) and m > 0
        if not ok or abs(m / STEP_MIN - round(m / STEP_MIN)) > 1e-9:
            raise _bad("decision_interval_min", f"expected a positive multiple of {STEP_MIN:g} min, got {m!r}")
        s = self.skip_days
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0:
            raise _bad("skip_days", f"expected whole days >= 0, got {s!r}")
        if self.reward not in REWARDS:
            raise _bad("reward", f"expected one of {list(REWARDS)}, got {self.reward!r}")
        w = self.violation_weight_EUR_per_g_m3_d
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not (np.isfinite(w) and w >= 0):
            raise _bad("violation_weight_EUR_per_g_m3_d", f"expected a number >= 0 EUR per g/m3 d, got {w!r}")
        b = self.reward_baseline_g_m3
        if b is not None and (isinstance(b, bool) or not isinstance(b, (int, float)) or not 0 < b <= 8):
            raise _bad("reward_baseline_g_m3", f"expected None or a DO set-point in (0, 8] g O2/m3, got {b!r}")

    @classmethod
    def names(cls) -> tuple:
        """Every option's name: these fields but ``interface``, then the interface's."""
        own = tuple(f.name for f in dataclasses.fields(cls) if f.name != "interface")
        return own + tuple(f.name for f in dataclasses.fields(InterfaceOptions))

    @classmethod
    def of(cls, **options) -> EnvOptions:
        """The options by name (the environment's and the interface's); an unknown name or an invalid value
        raises ValueError naming it."""
        unknown = sorted(set(options) - set(cls.names()))
        if unknown:
            raise ValueError(f"{ENV_ID}: unknown option(s) {unknown}; valid: {', '.join(cls.names())}")
        own = {k: options.pop(k) for k in list(options) if k in {f.name for f in dataclasses.fields(cls)}}
        return cls(**own, interface=InterfaceOptions.of(ENV_ID, **options))


class BSM1Env(gymnasium.Env):
    """The BSM1 plant of a study preset, the tank-5 DO set-point (or, with ``handles``, more) as the
    action (see the module docstring for the options, the reward and ``info``)."""

    metadata = {"render_modes": []}

    def __init__(self, *, render_mode=None, **options):
        if render_mode is not None:
            raise _bad("render_mode", f"this environment does not render; give None, got {render_mode!r}")
        self.options = opts = EnvOptions.of(**options)
        self.study = study_preset(opts.preset)
        self.days = float(self.study.days if opts.days is None else opts.days)
        self.n_steps = int(round(self.days * STEPS_PER_DAY))
        longest = self.study.scenario(0).duration_d
        if opts.skip_days >= longest:
            raise _bad("skip_days", f"expected whole days from 0 to less than the influent's {longest:g} d, got "
                       f"{opts.skip_days!r}")
        self.skip_days = int(opts.skip_days)
        if self.days + self.skip_days > longest:
            raise _bad("days", f"the preset's influent lasts {longest:g} d; an episode of {opts.days!r} d from day "
                       f"{self.skip_days} does not fit")
        self.decision_every = int(round(opts.decision_interval_min / STEP_MIN))
        self.interface = Interface(opts.interface, agent=self.study.agent_settings(),
                                   tariff=self.study.cost.energy_tariff, owner=ENV_ID)
        tanks = tuple(int(h[2:]) for h in self.interface.handles if h.startswith("DO"))
        if self.interface.multi and tanks:  # the DO loops of the action's tanks, instrumented as tank 5's
            plant = self.study.plant
            self.study = dataclasses.replace(self.study, plant=dataclasses.replace(
                plant, instrumentation=plant.instrumentation.with_do_loops(tanks)))
        measured = self.study.plant.instrumentation.signals
        unmeasured = [n for n in self.interface.signals if n not in measured]
        if unmeasured:
            raise _bad("signals", f"{unmeasured} has no sensor in the preset's plant (it measures "
                       f"{', '.join(measured)}); choose measured signals or give a preset (ITPIStudySettings) whose "
                       "plant.instrumentation has a sensor on it")
        self.observation_space, self.action_space = self.interface.observation_space, self.interface.action_space
        self.observation_names = self.interface.observation_names
        self.sim = self.study.plant.simulator()
        self._step_cost = StepCost(self.study.cost)
        self._ev = EvaluationParameters()
        self._limits = dict(self._ev.limits_g_m3)
        self._run: Stepping | None = None
        self._shadow: Stepping | None = None
        self._shadow_op = None
        if opts.reward_baseline_g_m3 is not None:
            op = self.interface.base
            for tank in tanks or (5,):
                op = op.with_do_setpoint(float(opts.reward_baseline_g_m3), tank)
            self._shadow_op = op
        self._influents: dict = {}
        self.episode_seed: int | None = None

    # -- pickling: the CasADi functions are rebuilt (``PlantSetup.simulator``), the episode kept --
    def __getstate__(self):
        state = self.__dict__.copy()
        state["sim"] = None
        for name in ("_run", "_shadow"):
            if getattr(self, name) is not None:
                state[name] = {k: v for k, v in getattr(self, name).__dict__.items() if k != "sim"}
        return state

    def __setstate__(self, state):
        runs = {name: state.pop(name) for name in ("_run", "_shadow")}
        self.__dict__.update(state)
        self.sim = self.study.plant.simulator()
        for name, run in runs.items():
            restored = None
            if run is not None:
                restored = Stepping.__new__(Stepping)
                restored.__dict__.update(run, sim=self.sim)
            setattr(self, name, restored)

    # -- the episode as a study run -------------------------------------------------------------
    def scenario(self, seed: int):
        """The preset's influent scenario drawn with ``seed`` (the episode is its first ``days``)."""
        return self.run_settings(seed).scenario

    def _influent(self, scenario):
        if scenario not in self._influents:  # a few recent ones: a reset with a seed seen before is cheap
            while len(self._influents) >= 4:
                self._influents.pop(next(iter(self._influents)))
            self._influents[scenario] = scenario.influent()
        return self._influents[scenario]

    def run_settings(self, seed: int, controller: ControllerSpec | None = None) -> RunSettings:
        """The study run that an episode with ``seed`` is: the preset's run with ``seed`` over the
        episode's days, ``controller`` acting (default a constant set-point at the start value: in the
        environment the agent acts from outside, and the episode uses only the plant, scenario, cost,
        start, length and decision interval of this)."""
        controller = controller or spec("fixed", do_setpoint_g_m3=self.study.start_do_setpoint_g_m3)
        study_run = self.study.run_settings("operator", seed)  # every study has this arm: its run, another actor
        return dataclasses.replace(study_run, controller=controller, days=self.days,
                                   decision_every=self.decision_every, label=f"gym_seed{seed}")

    def plant_observation(self) -> Observation:
        """What one of our controllers would see now (all states, influent, weather, last interval's
        cost): the adapters hand it to a controller acting in the environment."""
        if self._run is None:
            raise RuntimeError(f"{ENV_ID}: call reset() first")
        return self._run.observation()

    # -- Gymnasium -------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if options:
            raise ValueError(f"{ENV_ID}: reset takes no options, got {sorted(options)}")
        ep = int(seed) if seed is not None else int(self.np_random.integers(0, 2**31 - 1))
        rs = self.run_settings(ep)
        influent = self._influent(rs.scenario)
        if self.skip_days:  # the episode from day skip_days: its start the steady state of the days after
            k = self.skip_days * STEPS_PER_DAY
            influent = influent.slice(k, len(influent))
        x0 = start_state(rs, self.sim, influent)
        self._run = Stepping(self.sim, influent, x0, n_steps=rs.n_steps(influent), decision_every=rs.decision_every,
                             step_summary=self._step_cost, noise_seed=rs.seed)
        if self._shadow_op is not None:  # the same episode under the baseline's constant set-point
            self._shadow = Stepping(self.sim, influent, x0, n_steps=rs.n_steps(influent),
                                    decision_every=rs.decision_every, step_summary=self._step_cost, noise_seed=rs.seed)
        self.episode_seed = ep
        obs = self._run.observation()
        return self.interface.observe(obs), {"t_d": float(obs.t_d), "weather": obs.weather, "seed": ep}

    def step(self, action):
        run = self._run
        if run is None:
            raise RuntimeError(f"{ENV_ID}: call reset() before step()")
        if run.done:
            raise RuntimeError(f"{ENV_ID}: the episode is over (truncated after {run.n_steps} steps); call reset()")
        operation, values = self.interface.decide(action)
        k0 = run.k
        interval = run.advance(operation, values)
        info = {**values, **interval, **self._quality(run, k0, run.k, operation.vector())}
        objective = info["objective_EUR"] = self._objective(info)
        if self._shadow is not None:
            shadow = self._shadow.advance(self._shadow_op)
            base = self._objective({**shadow, **self._quality(self._shadow, k0, self._shadow.k,
                                                              self._shadow_op.vector())})
            info["baseline_objective_EUR"] = base
            objective -= base
        obs = run.observation()
        info.update(t_d=float(obs.t_d), weather=obs.weather)
        return self.interface.observe(obs), -float(objective), False, run.done, info

    def _objective(self, interval: dict) -> float:
        """What the reward is minus over an interval [EUR]: its cost, or its energy cost and the weighted
        excess of the effluent over its limits (``EnvOptions.reward``)."""
        if self.options.reward == "cost":
            return float(interval["cost_EUR"])
        excess = sum(interval[f"excess_{v}_g_m3_d"] for v in LIMITED)
        return float(interval["energy_EUR"]) + self.options.violation_weight_EUR_per_g_m3_d * excess

    def _quality(self, run: Stepping, k0: int, k1: int, op_vec: np.ndarray) -> dict:
        """Effluent quality of the steps k0..k1 of ``run``: EQ [kg PU] and its rate [kg PU/d] (trapezoid of
        the BSM1 EQI load), the effluent concentrations at the end [g/m3] and flow [m3/d], and the
        concentrations of ``LIMITED`` above their limits integrated over the steps [g/m3 d] (trapezoid)."""
        ev = self._ev
        X, D = run.X[k0:k1 + 1], run.D[k0:k1 + 1]
        U = self.sim.applied_inputs(X, op_vec[None, :], D)
        eff = map_rows(self.sim.model.streams, X[:, :N_PLANT_STATES], U, D, outputs=(0,))[0]
        c, q = eff[:, :N_COMP], eff[:, N_COMP]
        qv = quality_variables(c, self.sim.params.asm1, ev.f_BOD_effluent)
        w = dict(ev.eqi_weights)
        load = sum(w[k] * qv[k] for k in ("TSS", "COD", "TKN", "S_NO", "BOD5")) * q / 1000.0  # kg PU/d
        eq = float(np.sum(0.5 * (load[1:] + load[:-1])) * run.dt_d)
        out = {"EQ_kgPU": eq, "EQ_kgPU_d": eq / (run.dt_d * (k1 - k0)), "effluent_Q_m3_d": float(q[-1])}
        out.update({f"effluent_{k}_g_m3": float(qv[k][-1]) for k in EFFLUENT_VARIABLES})
        for v in LIMITED:
            over = np.maximum(qv[v] - self._limits[v], 0.0)
            out[f"excess_{v}_g_m3_d"] = float(np.sum(0.5 * (over[1:] + over[:-1])) * run.dt_d)
        return out


__all__ = ["BSM1Env", "Interface", "study_preset", "agent_defaults", "EnvOptions", "STEP_MIN", "MULTI_HANDLES"]
