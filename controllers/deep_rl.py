"""A deep reinforcement-learning agent of Stable-Baselines3 that learns online as a controller (the
optional extra ``rl``), reading the measured signals through ``controllers.rl_interface.Interface`` (as
the Gymnasium environment does, so a policy sees the same numbers in a study as in the environment):

- ``DeepRLAgent`` (``make("deep_rl", algo="sac", instruction_time_d=90)``): an off-policy agent
  (DQN, SAC or TD3) that learns online from the plant it controls, from its first decision, as the
  ITPI agent does; for the first ``instruction_time_d`` days the operator acts and its transitions
  go into the agent's replay buffer (the deep-RL analogue of ITPI's instruction), and the agent
  trains on them. The policy it ends with is saved and run frozen by ``controllers.policy_files``.

The observation is the interface's vector divided by ``obs_scales`` (fixed scales, saved beside the
policy: a running normalisation would make the policy depend on the order it saw the data); the
reward is minus the operation cost of the decision interval [EUR] divided by ``reward_scale_EUR``.

Choices made here:
- the action space follows the algorithm: DQN picks one of the ITPI agent's three DO set-points
  (1.20, 1.50, 1.85 g O2/m3), SAC and TD3 a continuous tank-5 DO set-point in [0.5, 3] g O2/m3
  (the bounds of ABAC's DO set-point and of the NMPC);
- the agent learns inside the study's own loop: ``act`` adds the last transition to the replay
  buffer and makes ``gradient_steps`` gradient steps every ``train_every`` decisions, once
  ``learning_starts`` transitions are in (before that it acts uniformly at random, unless instructed);
  this is Stable-Baselines3's own ``train`` on its own buffer, driven by our loop instead of its
  ``learn`` (which would need to drive the plant itself);
- ``gamma`` defaults to the ITPI agent's (0.92105 per 15 min, a horizon of about 14 h), so both
  agents weigh the future alike; the networks are small (64, 64): the state has two signals;
- reproducible: the networks, the exploration and the replay sampling are seeded from the run's
  seed; torch runs on ``torch_threads`` threads (1: the studies run one run per core, and the sums
  of a one-thread matrix product are in a fixed order);
- ``get_state``/``set_state`` keep the trained policy's parameters (not the replay buffer nor the
  optimiser's moments), so a study's stored run holds the policy at its end; ``frozen()`` is that
  policy, acting greedily (DQN) or on its mean (SAC, TD3).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from plant.instrumentation.operation import DO_SETPOINT_RANGE_G_M3, Operation
from plant.simulation.contract import Observation

from .itpi import ACTIONS_G_M3, ITPISettings
from .operator import Operator, OperatorSettings
from .policy_files import save_policy
from .rl_interface import Interface
from .sb3 import OFF_POLICY, quiet_logger, sb3_modules, spaces_env

ALGORITHMS = OFF_POLICY
"""The off-policy algorithms an online agent can use (their replay buffer takes the instruction)."""
CONTINUOUS_BOUNDS_G_M3 = DO_SETPOINT_RANGE_G_M3


@dataclass(frozen=True)
class DeepRLSettings:
    """A deep-RL agent learning online in a study's run (Stable-Baselines3).

    Attributes:
        algo: 'dqn' (the ITPI set-points), 'sac' or 'td3' (a DO set-point in [0.5, 3] g O2/m3).
        instruction_time_d: Days during which the operator acts and the agent learns from it [d].
        learning: Train online (False with no instruction: act with the initial or restored policy).
        signals: Measured signals of the observation.
        obs_scales: Their scales [g/m3] (the observation is signal / scale).
        reward_scale_EUR: The reward is -cost / this [EUR per decision interval].
        gamma: Discount per decision [-].
        learning_rate: Adam step [-].
        buffer_size: Replay transitions [-].
        batch_size: Transitions per gradient step [-].
        learning_starts: Transitions before the first gradient step (and random actions before it,
            unless instructed) [-].
        train_every: Decisions between training calls [-].
        gradient_steps: Gradient steps per call [-].
        net_arch: Hidden layer sizes [-].
        epsilon: DQN's exploration rate after ``learning_starts`` [-].
        action_noise_g_m3: TD3's Gaussian exploration noise on the set-point [g O2/m3].
        target_update: DQN's decisions between target-network copies [-].
        torch_threads: Torch's threads [-].
        operator: The instructing operator's settings (``controllers.operator.OperatorSettings``).
    """

    algo: str = "sac"
    instruction_time_d: float = 0.0
    learning: bool = True
    signals: tuple = ("tank5.S_NH", "tank5.S_O")
    obs_scales: tuple = (10.0, 2.0)
    reward_scale_EUR: float = 5.0
    gamma: float = ITPISettings().gamma
    learning_rate: float = 3e-4
    buffer_size: int = 100_000
    batch_size: int = 64
    learning_starts: int = 960
    train_every: int = 4
    gradient_steps: int = 1
    net_arch: tuple = (64, 64)
    epsilon: float = 0.05
    action_noise_g_m3: float = 0.1
    target_update: int = 960
    torch_threads: int = 1
    operator: OperatorSettings = field(default_factory=OperatorSettings)

    def __post_init__(self):
        if isinstance(self.operator, dict):
            object.__setattr__(self, "operator", OperatorSettings(**self.operator))
        for name in ("signals", "obs_scales", "net_arch"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        bad = []
        if self.algo not in ALGORITHMS:
            bad.append(f"algo must be one of {list(ALGORITHMS)}, got {self.algo!r}")
        if not (isinstance(self.instruction_time_d, (int, float)) and self.instruction_time_d >= 0):
            bad.append(f"instruction_time_d must be >= 0 d, got {self.instruction_time_d!r}")
        if len(self.obs_scales) != len(self.signals) or not all(
                isinstance(s, (int, float)) and s > 0 for s in self.obs_scales):
            bad.append(f"obs_scales must be one positive scale [g/m3] per signal {list(self.signals)}, "
                       f"got {list(self.obs_scales)}")
        if not self.reward_scale_EUR > 0:
            bad.append(f"reward_scale_EUR must be > 0 EUR, got {self.reward_scale_EUR!r}")
        if not 0 < self.gamma < 1:
            bad.append(f"gamma must be in (0, 1), got {self.gamma!r}")
        for name in ("buffer_size", "batch_size", "train_every", "gradient_steps", "target_update",
                     "torch_threads"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                bad.append(f"{name} must be an integer >= 1, got {v!r}")
        if isinstance(self.learning_starts, bool) or not isinstance(self.learning_starts, int) \
                or self.learning_starts < 0:
            bad.append(f"learning_starts must be an integer >= 0, got {self.learning_starts!r}")
        if not self.net_arch or not all(isinstance(n, int) and n > 0 for n in self.net_arch):
            bad.append(f"net_arch must be positive layer sizes, got {list(self.net_arch)}")
        if not 0 <= self.epsilon <= 1:
            bad.append(f"epsilon must be in [0, 1], got {self.epsilon!r}")
        if not self.action_noise_g_m3 >= 0:
            bad.append(f"action_noise_g_m3 must be >= 0 g O2/m3, got {self.action_noise_g_m3!r}")
        if bad:
            raise ValueError("DeepRLSettings: " + "; ".join(bad))

    def interface(self) -> Interface:
        if self.algo == "dqn":
            return Interface(signals=self.signals, action_space="discrete", setpoints_g_m3=ACTIONS_G_M3,
                             owner="deep_rl")
        return Interface(signals=self.signals, action_space="box", setpoint_bounds_g_m3=CONTINUOUS_BOUNDS_G_M3,
                         owner="deep_rl")


def build_model(settings: DeepRLSettings, seed: int):
    """A new Stable-Baselines3 model of ``settings.algo`` for the agent's spaces, seeded with ``seed``."""
    sb3, torch = sb3_modules()
    torch.set_num_threads(settings.torch_threads)
    env = spaces_env(settings.interface())
    common = dict(learning_rate=settings.learning_rate, buffer_size=settings.buffer_size,
                  batch_size=settings.batch_size, gamma=settings.gamma, learning_starts=0, seed=seed, device="cpu",
                  policy_kwargs={"net_arch": list(settings.net_arch)}, verbose=0)
    if settings.algo == "dqn":
        model = sb3.DQN("MlpPolicy", env, target_update_interval=settings.target_update, exploration_fraction=1e-9,
                        exploration_initial_eps=settings.epsilon, exploration_final_eps=settings.epsilon, **common)
    elif settings.algo == "sac":
        model = sb3.SAC("MlpPolicy", env, **common)
    else:
        model = sb3.TD3("MlpPolicy", env, **common)
    model.set_logger(quiet_logger())
    return model


class DeepRLAgent:
    """An off-policy deep-RL agent learning online in the study's loop (see the module docstring)."""

    def __init__(self, settings: DeepRLSettings | None = None, name: str | None = None):
        sb3_modules()  # fail now, with the install line, not at the first decision
        self.settings = s = settings or DeepRLSettings()
        self.interface = s.interface()
        self.scales = np.asarray(s.obs_scales, float)
        self.operator = Operator(s.operator)
        inst = f", {s.instruction_time_d:g} d instruction" if s.instruction_time_d else ""
        self.name = name or f"{s.algo.upper()}{inst}"
        self.model = None
        self._restored: dict | None = None
        self.n_transitions = self.n_updates = 0
        self.reset(seed=0)  # acts at once; a study's run resets it with the run's seed first

    def reset(self, *, seed: int | None = None) -> None:
        """Start an episode. An agent that has learned nothing and restored nothing builds its networks
        from ``seed``; a trained or restored one keeps them, and ``seed`` seeds its sampling (replay
        batches, SAC's actions)."""
        seed = 0 if seed is None else int(seed)
        self.rng = np.random.default_rng([seed, 26])
        if self._fresh():
            self.model = build_model(self.settings, seed)
        else:
            self.model.set_random_seed(seed)
        self._prev = None

    def _fresh(self) -> bool:
        return self.n_transitions == 0 and self._restored is None

    # -- acting and learning ---------------------------------------------------------------------
    def observe(self, obs: Observation) -> np.ndarray:
        """The normalised observation vector (signals / obs_scales)."""
        return (self.interface.observe(obs) / self.scales).astype(np.float32)

    def _buffer_action(self, setpoint: float) -> np.ndarray:
        """The action as the replay buffer keeps it: DQN the index, SAC/TD3 the set-point scaled to [-1, 1]."""
        if self.settings.algo == "dqn":
            return np.array([[self.interface.setpoints_g_m3.index(setpoint)]])
        lo, hi = self.interface.bounds_g_m3
        return np.array([[2.0 * (setpoint - lo) / (hi - lo) - 1.0]], np.float32)

    def policy_action(self, x: np.ndarray, deterministic: bool) -> np.ndarray:
        """The policy's action for one observation: what Stable-Baselines3's ``predict`` returns, by
        the same operations, without its per-call checks and mode switches (a fifth of its time)."""
        _, torch = sb3_modules()
        policy = self.model.policy
        if policy.training:  # ``train`` leaves the networks in training mode
            policy.set_training_mode(False)
        with torch.no_grad():
            a = policy._predict(torch.as_tensor(x.reshape(1, -1)), deterministic=deterministic)
        a = a.cpu().numpy().reshape((-1, *self.model.action_space.shape))
        if self.settings.algo != "dqn":
            space = self.model.action_space
            a = policy.unscale_action(a) if policy.squash_output else np.clip(a, space.low, space.high)
        return a[0]

    def _policy_setpoint(self, x: np.ndarray, explore: bool) -> float:
        s, interface = self.settings, self.interface
        if s.algo == "dqn":
            if explore and self.rng.random() < s.epsilon:
                return interface.setpoints_g_m3[int(self.rng.integers(len(interface.setpoints_g_m3)))]
            return interface.setpoints_g_m3[int(self.policy_action(x, deterministic=True))]
        lo, hi = interface.bounds_g_m3
        a = self.policy_action(x, deterministic=not explore or s.algo == "td3")
        sp = float(np.asarray(a).reshape(-1)[0])
        if explore and s.algo == "td3":
            sp += float(self.rng.normal(0.0, s.action_noise_g_m3))
        return min(max(sp, lo), hi)

    def _learn(self, x_prev, action, cost_EUR: float, x) -> None:
        s = self.settings
        reward = np.array([-cost_EUR / s.reward_scale_EUR], np.float32)
        self.model.replay_buffer.add(x_prev[None], x[None], action, reward, np.array([False]), [{}])
        self.n_transitions += 1
        self.model.num_timesteps = self.n_transitions
        if s.algo == "dqn":
            self.model._on_step()  # target-network copy every target_update decisions
        if self.n_transitions >= max(s.learning_starts, s.batch_size) and self.n_transitions % s.train_every == 0:
            self.model.train(gradient_steps=s.gradient_steps, batch_size=s.batch_size)
            self.n_updates += s.gradient_steps

    def act(self, obs: Observation) -> tuple[Operation, dict]:
        s = self.settings
        x = self.observe(obs)
        if self._prev is not None and s.learning:
            if obs.last_step is None or "cost_EUR" not in obs.last_step:
                raise ValueError(f"{self.name}: the observation has no last_step['cost_EUR']; run "
                                 "simulate(..., step_summary=plant.economics.cost.StepCost())")
            self._learn(*self._prev, float(obs.last_step["cost_EUR"]), x)
        instructed = obs.t_d < s.instruction_time_d
        if instructed:
            sp = self.operator.setpoint_for(obs.weather)
            if s.algo != "dqn":
                sp = min(max(sp, self.interface.bounds_g_m3[0]), self.interface.bounds_g_m3[1])
        elif s.learning and self.n_transitions < s.learning_starts:
            if s.algo == "dqn":
                sp = self.interface.setpoints_g_m3[int(self.rng.integers(len(self.interface.setpoints_g_m3)))]
            else:
                sp = float(self.rng.uniform(*self.interface.bounds_g_m3))
        else:
            sp = self._policy_setpoint(x, explore=s.learning)
        if s.algo == "dqn" and sp not in self.interface.setpoints_g_m3:
            raise ValueError(f"{self.name}: the operator's set-point {sp} g O2/m3 is not one of DQN's actions "
                             f"{self.interface.setpoints_g_m3}")
        self._prev = (x, self._buffer_action(sp))
        operation = self.interface.base.with_do_setpoint(sp)  # sp is one of DQN's actions or within the box
        return operation, {"DO_setpoint_g_m3": sp, "instructed": instructed, "n_updates": self.n_updates}

    # -- state: the policy's parameters --------------------------------------------------------------
    def get_state(self) -> dict:
        """The trained policy: its parameters (lists of float; None for an agent that has learned and
        restored nothing, whose networks come from the seed of its next reset), the algorithm and the
        interface. The replay buffer and the optimiser's moments are not kept: a restored agent acts
        as the original until its next gradient step."""
        params = None if self._fresh() else {
            k: v.detach().cpu().numpy().tolist() for k, v in self.model.policy.state_dict().items()}
        return {"algo": self.settings.algo, "policy": params, "n_transitions": self.n_transitions,
                "n_updates": self.n_updates, "obs_scales": list(self.settings.obs_scales),
                "interface": self.interface.options()}

    def set_state(self, state: dict) -> None:
        if state.get("algo") != self.settings.algo:
            raise ValueError(f"{self.name}: the stored policy is of algorithm {state.get('algo')!r}, this agent "
                             f"is {self.settings.algo!r}")
        if state.get("policy") is None:  # an untrained agent: its networks come from the next reset's seed
            self._restored, self.n_transitions, self.n_updates = None, 0, 0
            return
        self._restored = state
        self._load_policy(state)
        self.n_transitions, self.n_updates = int(state.get("n_transitions", 0)), int(state.get("n_updates", 0))

    def _load_policy(self, state: dict) -> None:
        _, torch = sb3_modules()
        current = self.model.policy.state_dict()
        try:
            loaded = {k: torch.as_tensor(np.asarray(v), dtype=current[k].dtype) for k, v in state["policy"].items()}
            self.model.policy.load_state_dict(loaded)
        except (KeyError, RuntimeError) as exc:
            raise ValueError(f"{self.name}: the stored policy does not fit this agent's networks "
                             f"(net_arch {list(self.settings.net_arch)}): {exc}") from None

    def frozen(self, name: str | None = None) -> DeepRLAgent:
        """A copy that acts greedily with the learned policy and no longer learns or explores."""
        agent = DeepRLAgent(dataclasses.replace(self.settings, instruction_time_d=0.0, learning=False),
                            name or f"{self.name} (frozen)")
        agent.set_state(self.get_state())
        return agent

    def save(self, path) -> Path:
        """Write the policy's weights at ``path`` and its sidecar ``<path>.json`` (``save_policy``);
        ``make("sb3", path=path)`` loads it."""
        return save_policy(self.model, path, self.settings.algo, self.interface, self.settings.obs_scales,
                           net_arch=self.settings.net_arch, n_transitions=self.n_transitions)


__all__ = ["DeepRLAgent", "DeepRLSettings", "ALGORITHMS", "CONTINUOUS_BOUNDS_G_M3", "build_model"]
