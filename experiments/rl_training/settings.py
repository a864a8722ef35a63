"""The settings of one training (``TrainingSettings``) and of the study of trainings (``StudySettings``).

Choices made here:
- the action space follows the algorithm (``controllers.deep_rl``): DQN picks one of the ITPI agent's
  three DO set-points, SAC, TD3 and PPO a continuous tank-5 DO set-point in [0.5, 3] g O2/m3;
- the observation is the preset agent's measured signals divided by fixed scales and the reward minus
  the interval's operation cost (the preset's cost form) over a fixed scale, as for the online agent,
  so that a policy trained here and one learned online read the same numbers;
- an episode is the preset's run (its warm-up and weather) over ``episode_days``; environment k of
  training seed s starts from episode seed 10000 + 100 s + k and draws the next episodes' seeds from
  its own generator, so no training episode is one of the study's seeds 0, 1, ... that evaluate it;
- both cores: ``n_envs`` environments step in their own processes (Stable-Baselines3's
  ``SubprocVecEnv``), the gradient steps run in the main process.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from controllers.deep_rl import CONTINUOUS_BOUNDS_G_M3, DeepRLSettings
from controllers.itpi import ACTIONS_G_M3
from plant.influent import STEPS_PER_DAY

TRAINING_ALGORITHMS = ("dqn", "sac", "td3", "ppo")
EPISODE_SEED_BASE = 10_000
_AGENT = DeepRLSettings()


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

    def __post_init__(self):
        for name in ("signals", "obs_scales", "net_arch"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        bad = []
        if self.algo not in TRAINING_ALGORITHMS:
            bad.append(f"algo must be one of {list(TRAINING_ALGORITHMS)}, got {self.algo!r}")
        for name in ("days", "n_envs", "episode_days", "checkpoint_every_d", "n_steps"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                bad.append(f"{name} must be an integer >= 1, got {v!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            bad.append(f"seed must be an integer >= 0, got {self.seed!r}")
        if bad:
            raise ValueError("rl_training: " + "; ".join(bad))
        if self.algo == "ppo" and self.checkpoint_every_d * STEPS_PER_DAY % self.n_steps:
            raise ValueError(f"rl_training: checkpoint_every_d ({self.checkpoint_every_d} d = "
                             f"{self.checkpoint_every_d * STEPS_PER_DAY} decisions) must be a whole number of PPO "
                             f"rollouts (n_steps {self.n_steps})")
        if self.checkpoint_every_d * STEPS_PER_DAY % self.train_every:
            raise ValueError(f"rl_training: checkpoint_every_d must be a whole number of training intervals "
                             f"(train_every {self.train_every} decisions)")
        self.agent()  # the shared fields are checked by the online agent's settings

    def agent(self) -> DeepRLSettings:
        """The online agent's settings with these values (its checks apply; PPO is checked as SAC)."""
        shared = {f.name for f in dataclasses.fields(DeepRLSettings)} & {f.name for f in dataclasses.fields(self)}
        return DeepRLSettings(**{k: getattr(self, k) for k in shared if k != "algo"},
                              algo="sac" if self.algo == "ppo" else self.algo)

    @property
    def action_space(self) -> dict:
        """The environment's action options for this algorithm."""
        if self.algo == "dqn":
            return {"action_space": "discrete", "setpoints_g_m3": ACTIONS_G_M3}
        return {"action_space": "box", "setpoint_bounds_g_m3": CONTINUOUS_BOUNDS_G_M3}

    @property
    def decisions(self) -> int:
        """Decisions per environment over the training."""
        return self.days * STEPS_PER_DAY

    def label(self) -> str:
        return f"{self.algo}_seed{self.seed}"


__all__ = ["TrainingSettings", "TRAINING_ALGORITHMS", "EPISODE_SEED_BASE"]
