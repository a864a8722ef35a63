"""The settings of one training (``TrainingSettings``).

Choices made here:
- the action space follows the algorithm and each can express every set-point of the range (``DO_SETPOINT_
  RANGE_G_M3``, 0.5-3 g O2/m3): DQN picks one of a 0.1 g/m3 grid over it (``DQN_SETPOINTS_G_M3``), SAC
  and TD3 a set-point in it (their policies squash their actions into the box), PPO a normalised action
  in [-1, 1] mapped onto it (its Gaussian policy starts at the middle of the range, not clipped at a bound);
- the reward can have a baseline (``reward_baseline_g_m3``): the same episode's cost under a constant
  set-point, from a shadow plant run alongside, is subtracted: it does not depend on the actions, so the
  optimal policy is the same, and the reward is what the actions change, no longer a weather-driven
  swing of +- 0.2 around -1.2 on which the difference between two set-points is 1e-3;
- the episodes: training, validation and evaluation are disjoint sets of weather seeds
  (``experiments.rl_training.episodes``); the validation episodes are chosen by their weather so that
  the policy kept is the best on dry, rain and storm weeks alike;
- the observation is the preset agent's measured signals divided by fixed scales and the reward minus
  the interval's operation cost (the preset's cost form) over a fixed scale, as for the online agent,
  so that a policy trained here and one learned online read the same numbers;
- an episode is the preset's run (its warm-up and weather) over ``episode_days``; environment k of
  training seed s draws every episode's seed from the training seeds with its own generator (seeded
  10000 + 100 s + k), so no training episode is a validation or an evaluation episode;
- both cores: ``n_envs`` environments step in their own processes (Stable-Baselines3's
  ``SubprocVecEnv``), the gradient steps run in the main process;
- the observation variants (``OBSERVATIONS``) add what drives the load to the paper's state, each by
  name: the time of day (sine and cosine), the weather label (one-hot), both; ``blind`` observes a
  constant, so the best policy it can learn is a constant set-point: the sanity floor a training must
  pass (it must find the best constant);
- model selection: with ``validation_seeds`` the policy is evaluated, deterministic, after every
  checkpoint interval on that many validation episodes of ``validation_days`` (storm, rain, dry
  weather, ``episodes.validation_episodes``), and the best one is kept, as RL Baselines3 Zoo's
  evaluation callback does;
- the reward is -(cost - baseline - ``reward_offset_EUR``) / ``reward_scale_EUR``; an offset moves every
  return by the same amount and changes no optimal policy;
- the fields added after the first trainings leave the store key while at their defaults (which are
  Stable-Baselines3's own where it has one).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from controllers.deep_rl import CONTINUOUS_BOUNDS_G_M3, DeepRLSettings
from controllers.rl_interface import MULTI_HANDLES
from plant.inputs.influent import STEPS_PER_DAY
from plant.instrumentation.operation import DO_SETPOINT_RANGE_G_M3
from plant.simulation.solver import SolverSettings

TRAINING_ALGORITHMS = ("dqn", "sac", "td3", "ppo")
DQN_SETPOINTS_G_M3 = tuple(round(DO_SETPOINT_RANGE_G_M3[0] + 0.1 * k, 2) for k in range(
    int(round((DO_SETPOINT_RANGE_G_M3[1] - DO_SETPOINT_RANGE_G_M3[0]) / 0.1)) + 1))
"""DQN's actions: the DO set-points of the range on a 0.1 g/m3 grid [g O2/m3]."""
DECISION_INTERVALS_MIN = (15.0, 60.0)
"""The decision intervals a training may take [min]."""
STEP_MIN = 24 * 60 / STEPS_PER_DAY
"""The plant's step, one influent sample [min]."""
REWARD_BASELINE_G_M3 = 1.0
"""The study's reward baseline: the constant DO set-point of the shadow plant [g O2/m3] (a round value
near the two-year best constant; any constant leaves the optimal policy unchanged, one near it leaves
the least weather in the reward)."""
EPISODE_DAYS = 56
"""The study's training episodes [d]: four 14-day weather blocks of the paper preset."""
EPISODE_SEED_BASE = 10_000
_AGENT = DeepRLSettings()
OBSERVATIONS = {"paper": {}, "blind": {"blind": True}, "time_of_day": {"observe_time_of_day": True},
                "weather": {"observe_weather": True},
                "time_of_day_weather": {"observe_time_of_day": True, "observe_weather": True}}
"""The observation variants: the environment's options each adds to the paper's state (the preset agent's
signals); 'paper' is the default arm."""
MULTI_OBSERVATION = "time_of_day"
"""The observation variant of the multi-handle agents (on the environment's ``MULTI_HANDLES``, the DO of
every aerated tank and the internal recycle, as the literature's: Croll et al. 2023, 2024): the paper's
state and the time of day."""
_NEW = {"store_key": "unless_default"}


def _new(default):
    """A field added with the tuning: out of the store key at its default (see the module docstring)."""
    return field(default=default, metadata=_NEW)


@dataclass(frozen=True)
class TrainingSettings:
    """One training of a Stable-Baselines3 agent in a preset's environment. The fields shared with
    ``controllers.deep_rl.DeepRLSettings`` mean what they mean there.

    Attributes:
        algo: 'dqn', 'sac', 'td3' or 'ppo'.
        preset: The study preset of the environment ('paper', ...).
        seed: The training's seed (networks, exploration, episodes).
        days: Simulated days per environment [d].
        n_envs: Environments stepped in parallel processes.
        episode_days: The episode, the first this many days of the preset's run [d].
        checkpoint_every_d: Simulated days per environment between checkpoints [d].
        signals: Measured signals of the observation.
        obs_scales: Their scales [g/m3].
        reward_scale_EUR: The reward is -cost / this [EUR per decision interval].
        gamma: Discount per decision [-].
        learning_rate: Adam step [-].
        batch_size: Transitions per gradient step.
        buffer_size: Replay transitions.
        learning_starts: Transitions before the first gradient step.
        train_every: Decisions per environment between training calls.
        gradient_steps: Gradient steps per call.
        net_arch: Hidden layer sizes.
        epsilon: DQN's exploration rate [-].
        action_noise_g_m3: TD3's exploration noise [g O2/m3].
        n_steps: PPO's rollout length per environment [decisions].
        observation: The observation variant, a name of ``OBSERVATIONS``.
        handles: What the action sets (``controllers.rl_interface.BOX_HANDLES``); more than ('DO5',)
            needs a box action (not DQN).
        reward_offset_EUR: The reward is -(cost - this) / ``reward_scale_EUR`` [EUR per decision interval].
        ent_coef: SAC's entropy coefficient: 'auto' (learned from 1.0), 'auto_<start>' (learned from
            <start>) or a fixed number as text, e.g. '0.01' [-].
        target_update: DQN's transitions between target-network copies [-].
        n_epochs: PPO's passes over each rollout [-].
        ppo_ent_coef: PPO's entropy bonus [-].
        validation_seeds: Validation episodes after every checkpoint interval, the best policy kept
            (0: keep the last one) [-].
        validation_days: Length of each validation episode [d].
        episode_skip_d: Every episode (training and validation) starts at this day of the preset's run
            [d] (``skip_days`` of the environment: past the preset's warm-up, each episode is random weather).
        solver: How the plant is integrated (None: the preset's, ``experiments.setups.presets.STUDY_SOLVER``).
        reward_baseline_g_m3: The constant DO set-point of the reward's shadow plant [g O2/m3] (None: no
            baseline; ``experiments.gym.env.EnvOptions``).
        decision_interval_min: Time between decisions [min], one of ``DECISION_INTERVALS_MIN``.
        target_entropy: SAC's entropy target [-] (None: Stable-Baselines3's, -1 per action dimension).
        reward: What the reward is minus: 'cost' or 'energy_violations' (``EnvOptions.reward``).
        violation_weight_EUR_per_g_m3_d: The weight of the effluent's excess over its limits (reward
            'energy_violations') [EUR per g/m3 d].
    """

    algo: str = "sac"
    preset: str = "paper"
    seed: int = 0
    days: int = 730
    n_envs: int = 2
    episode_days: int = 730
    checkpoint_every_d: int = 28
    signals: tuple = _AGENT.signals
    obs_scales: tuple = _AGENT.obs_scales
    reward_scale_EUR: float = _AGENT.reward_scale_EUR
    gamma: float = _AGENT.gamma
    learning_rate: float = _AGENT.learning_rate
    batch_size: int = _AGENT.batch_size
    buffer_size: int = _AGENT.buffer_size
    learning_starts: int = _AGENT.learning_starts
    train_every: int = _AGENT.train_every
    gradient_steps: int = _AGENT.gradient_steps
    net_arch: tuple = _AGENT.net_arch
    epsilon: float = _AGENT.epsilon
    action_noise_g_m3: float = _AGENT.action_noise_g_m3
    n_steps: int = 384
    observation: str = _new("paper")
    handles: tuple = _new(("DO5",))
    reward_offset_EUR: float = _new(0.0)
    ent_coef: str = _new("auto")
    target_update: int = _new(10_000)
    n_epochs: int = _new(10)
    ppo_ent_coef: float = _new(0.0)
    validation_seeds: int = _new(0)
    validation_days: int = _new(14)
    episode_skip_d: int = _new(0)
    solver: SolverSettings | None = _new(None)
    reward_baseline_g_m3: float | None = _new(None)
    decision_interval_min: float = _new(15.0)
    target_entropy: float | None = _new(None)
    reward: str = _new("cost")
    violation_weight_EUR_per_g_m3_d: float = _new(0.0)

    def __post_init__(self):
        for name in ("signals", "obs_scales", "net_arch", "handles"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        bad = []
        if self.algo not in TRAINING_ALGORITHMS:
            bad.append(f"algo must be one of {list(TRAINING_ALGORITHMS)}, got {self.algo!r}")
        for name in ("days", "n_envs", "episode_days", "checkpoint_every_d", "n_steps", "target_update", "n_epochs",
                     "validation_days"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                bad.append(f"{name} must be an integer >= 1, got {v!r}")
        for name in ("seed", "validation_seeds", "episode_skip_d"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                bad.append(f"{name} must be an integer >= 0, got {v!r}")
        if self.observation not in OBSERVATIONS:
            bad.append(f"observation must be one of {list(OBSERVATIONS)}, got {self.observation!r}")
        if self.handles != ("DO5",) and self.algo == "dqn":
            bad.append(f"handles {list(self.handles)}: DQN picks one of the discrete tank-5 set-points; more "
                       "handles need sac, td3 or ppo")
        if not isinstance(self.reward_offset_EUR, (int, float)) or isinstance(self.reward_offset_EUR, bool):
            bad.append(f"reward_offset_EUR must be a number [EUR], got {self.reward_offset_EUR!r}")
        if not _entropy_ok(self.ent_coef):
            bad.append(f"ent_coef must be 'auto', 'auto_<start>' or a number > 0 as text (e.g. '0.01'), "
                       f"got {self.ent_coef!r}")
        if not (isinstance(self.ppo_ent_coef, (int, float)) and self.ppo_ent_coef >= 0):
            bad.append(f"ppo_ent_coef must be a number >= 0, got {self.ppo_ent_coef!r}")
        if self.decision_interval_min not in DECISION_INTERVALS_MIN:
            bad.append(f"decision_interval_min must be one of {list(DECISION_INTERVALS_MIN)} min, got "
                       f"{self.decision_interval_min!r}")
        if self.reward_baseline_g_m3 is not None and not (isinstance(self.reward_baseline_g_m3, (int, float))
                                                          and 0 < self.reward_baseline_g_m3 <= 8):
            bad.append(f"reward_baseline_g_m3 must be None or a DO set-point in (0, 8] g O2/m3, got "
                       f"{self.reward_baseline_g_m3!r}")
        if self.target_entropy is not None and not isinstance(self.target_entropy, (int, float)):
            bad.append(f"target_entropy must be None or a number, got {self.target_entropy!r}")
        if bad:
            raise ValueError("rl_training: " + "; ".join(bad))
        if self.algo == "ppo" and self.checkpoint_decisions % self.n_steps:
            raise ValueError(f"rl_training: checkpoint_every_d ({self.checkpoint_every_d} d = "
                             f"{self.checkpoint_decisions} decisions) must be a whole number of PPO "
                             f"rollouts (n_steps {self.n_steps})")
        if self.checkpoint_decisions % self.train_every:
            raise ValueError(f"rl_training: checkpoint_every_d must be a whole number of training intervals "
                             f"(train_every {self.train_every} decisions)")
        self.agent()  # the shared fields are checked by the online agent's settings

    def study(self):
        """The preset's study settings, its plant integrated by ``solver`` where given."""
        from ..setups.presets import preset
        return preset(self.preset, self.solver)

    def agent(self) -> DeepRLSettings:
        """The online agent's settings with these values (its checks apply; PPO is checked as SAC)."""
        shared = {f.name for f in dataclasses.fields(DeepRLSettings)} & {f.name for f in dataclasses.fields(self)}
        return DeepRLSettings(**{k: getattr(self, k) for k in shared if k != "algo"},
                              algo="sac" if self.algo == "ppo" else self.algo)

    @property
    def action_space(self) -> dict:
        """The environment's action options for this algorithm: DQN a 0.1 g/m3 grid over the set-point
        range, the others a box over it (PPO's normalised to [-1, 1])."""
        if self.algo == "dqn":
            return {"action_space": "discrete", "setpoints_g_m3": DQN_SETPOINTS_G_M3}
        more = {"handles": self.handles} if self.handles != ("DO5",) else {}
        norm = {"normalized_actions": True} if self.algo == "ppo" else {}
        return {"action_space": "box", "setpoint_bounds_g_m3": CONTINUOUS_BOUNDS_G_M3, **more, **norm}

    @property
    def interface_options(self) -> dict:
        """The observation interface's options: the signals, the observation variant's and the action's."""
        return {"signals": self.signals, **OBSERVATIONS[self.observation], **self.action_space}

    @property
    def env_options(self) -> dict:
        """The environment's options: the interface's, where the episodes start, the decision interval and
        the reward."""
        skip = {"skip_days": self.episode_skip_d} if self.episode_skip_d else {}
        reward = {"reward": self.reward, "violation_weight_EUR_per_g_m3_d": self.violation_weight_EUR_per_g_m3_d,
                  "reward_baseline_g_m3": self.reward_baseline_g_m3}
        return {**self.interface_options, **skip, **reward, "decision_interval_min": self.decision_interval_min}

    @property
    def observation_scales(self) -> tuple:
        """The scale of each observation element: ``obs_scales`` for the signals [g/m3], 1 for what a
        variant adds (a one-hot, a sine, the constant)."""
        if self.observation == "blind":
            return (1.0,)
        extra = OBSERVATIONS[self.observation]
        n = 3 * bool(extra.get("observe_weather")) + 2 * bool(extra.get("observe_time_of_day"))
        return tuple(self.obs_scales) + (1.0,) * n

    def entropy(self):
        """SAC's ``ent_coef`` as Stable-Baselines3 takes it: 'auto...' as is, a number as a float."""
        return self.ent_coef if self.ent_coef.startswith("auto") else float(self.ent_coef)

    @property
    def steps_per_decision(self) -> int:
        """Plant steps (15 min) per decision."""
        return int(round(self.decision_interval_min / STEP_MIN))

    @property
    def checkpoint_decisions(self) -> int:
        """Decisions per environment between checkpoints (and validations)."""
        return self.checkpoint_every_d * STEPS_PER_DAY // self.steps_per_decision

    @property
    def decisions(self) -> int:
        """Decisions per environment over the training."""
        return self.days * STEPS_PER_DAY // self.steps_per_decision

    def label(self) -> str:
        variant = "" if self.observation == "paper" else f"_{self.observation}"
        multi = "" if self.handles == ("DO5",) else "_" + "-".join(self.handles)
        weight = f"_w{self.violation_weight_EUR_per_g_m3_d:g}" if self.reward == "energy_violations" else ""
        return f"{self.algo}{variant}{multi}{weight}_seed{self.seed}"


def _entropy_ok(v) -> bool:
    if not isinstance(v, str):
        return False
    text = v[5:] if v.startswith("auto_") else ("1" if v == "auto" else v)
    try:
        return float(text) > 0
    except ValueError:
        return False


__all__ = ["TrainingSettings", "TRAINING_ALGORITHMS", "EPISODE_SEED_BASE", "OBSERVATIONS", "DQN_SETPOINTS_G_M3",
           "DECISION_INTERVALS_MIN", "STEP_MIN", "REWARD_BASELINE_G_M3", "EPISODE_DAYS",
           "MULTI_HANDLES", "MULTI_OBSERVATION"]
