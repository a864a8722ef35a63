"""One training: Stable-Baselines3's ``learn`` on vectorised ``BSM1Env`` environments, in chunks of
``checkpoint_every_d`` simulated days with a checkpoint after each.

A checkpoint holds everything the next chunk depends on: the model (networks, optimisers, the last
observations), the replay buffer, each environment mid-episode (``BSM1Env`` pickles its episode), and
the random states of torch, numpy and the action space. These are pickles, so a checkpoint is signed
by this machine's key and read back only where it verifies (``experiments.core.signing``); the new one
is complete before the old one goes (``_save_checkpoint``). A resumed training therefore makes the same
numbers as one that was never interrupted (tested). The finished training leaves ``policy.pt`` (its
weights), its sidecar and the learning curve (the cost of every decision of every environment [EUR]) in
its folder of the store.
"""
from __future__ import annotations

import json
import pickle
import shutil
import warnings
from pathlib import Path

import gymnasium
import numpy as np

from controllers.deep_rl import CONTINUOUS_BOUNDS_G_M3
from controllers.policy_files import save_policy
from controllers.rl_interface import Interface
from controllers.sb3 import OFF_POLICY, quiet_logger, sb3_modules
from plant.infrastructure.files import atomic_write, atomic_write_text

from ..core import signing
from ..core.store import canonical_json, settings_key
from .episodes import EVALUATION_SEEDS, TRAINING_SEEDS, check_disjoint, training_seed, validation_episodes
from .settings import EPISODE_SEED_BASE, TrainingSettings

ENV = "experiments.gym:wwtp_bench/BSM1-v0"
"""The environment, by its Gymnasium id (the module before the colon registers it)."""
POLICY = "policy.pt"
"""The training's policy: the validation's best where it validates, else the last."""
BEST, LAST = "best.pt", "last.pt"
CURVE = "curve.npz"


class TrainingEnv(gymnasium.Wrapper):
    """``BSM1Env`` with the observation over its scales and the reward over its scale, its episodes drawn
    from the training seeds (``episodes.TRAINING_SEEDS``) by its own generator, and a ``snapshot``/
    ``restore`` of the whole environment mid-episode (for the checkpoints). ``info`` keeps the interval's
    cost in EUR. ``episode_seeds``: the seeds to run in turn instead (the validation's)."""

    def __init__(self, env, obs_scales, reward_scale_EUR: float, reward_offset_EUR: float = 0.0):
        super().__init__(env)
        self.scales = np.asarray(obs_scales, float)
        self.reward_scale, self.reward_offset = float(reward_scale_EUR), float(reward_offset_EUR)
        self.observation_space = gymnasium.spaces.Box(-np.inf, np.inf, env.observation_space.shape, np.float32)
        self.rng = np.random.default_rng(EPISODE_SEED_BASE)
        self.seeds_run: list = []

    def reset(self, *, seed: int | None = None, options=None):
        """A training episode: ``seed`` (the first, from the vectorised environment's seed) restarts this
        environment's generator of training seeds, and every episode's seed is drawn from it."""
        if seed is not None:
            self.rng = np.random.default_rng(int(seed))
        episode = training_seed(self.rng)
        self.seeds_run.append(episode)
        obs, info = self.env.reset(seed=episode, options=options)
        return (obs / self.scales).astype(np.float32), info

    def episode(self, seed: int):
        """Start the episode of ``seed`` itself (a validation episode), outside the training seeds."""
        obs, info = self.env.reset(seed=int(seed))
        return (obs / self.scales).astype(np.float32), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        reward = (reward + self.reward_offset) / self.reward_scale  # reward = -cost [EUR]: -(cost - offset) / scale
        return (obs / self.scales).astype(np.float32), reward, terminated, truncated, info

    def snapshot(self) -> bytes:
        return pickle.dumps((self.env, self.rng, self.seeds_run))

    def restore(self, blob: bytes) -> None:
        """``blob``: a ``snapshot`` from a checkpoint this machine wrote and signed, verified before it is
        read (``resumable_checkpoint``); never a file a user hands us."""
        self.env, self.rng, self.seeds_run = pickle.loads(blob)


def make_env(ts: TrainingSettings, days: float | None = None):
    """A factory of one training environment (picklable, for the environments' processes); ``days``: the
    episode length [d] (default ``ts.episode_days``)."""
    def build():  # through Gymnasium's registry, as any RL code would make it
        env = gymnasium.make(ENV, preset=ts.study(), days=days or ts.episode_days, disable_env_checker=True,
                             **ts.env_options)
        return TrainingEnv(env, ts.observation_scales, ts.reward_scale_EUR, ts.reward_offset_EUR)
    return build


def vec_env(ts: TrainingSettings, *, processes: bool = True):
    """``n_envs`` environments, each in its own process (``processes``) or all in this one."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv
    factories = [make_env(ts) for _ in range(ts.n_envs)]
    if processes and ts.n_envs > 1:
        return SubprocVecEnv(factories, start_method="fork")
    return DummyVecEnv(factories)


def one_thread():
    """Torch on one thread, in a fresh training and a resumed one alike: the environments' processes take
    the other cores, and a second OpenMP thread waiting at every small layer's barrier on a busy machine
    slows a step many times over (and a thread count is part of a run's arithmetic)."""
    _, torch = sb3_modules()
    torch.set_num_threads(1)


def build(ts: TrainingSettings, env):
    sb3, torch = sb3_modules()
    common = dict(learning_rate=ts.learning_rate, gamma=ts.gamma, seed=ts.seed, device="cpu", verbose=0,
                  policy_kwargs={"net_arch": list(ts.net_arch)})
    off = dict(buffer_size=ts.buffer_size, batch_size=ts.batch_size, learning_starts=ts.learning_starts,
               train_freq=ts.train_every, gradient_steps=ts.gradient_steps)
    if ts.algo == "dqn":
        model = sb3.DQN("MlpPolicy", env, exploration_fraction=1e-9, exploration_initial_eps=ts.epsilon,
                        exploration_final_eps=ts.epsilon, target_update_interval=ts.target_update, **off, **common)
    elif ts.algo == "sac":
        target = "auto" if ts.target_entropy is None else ts.target_entropy
        model = sb3.SAC("MlpPolicy", env, ent_coef=ts.entropy(), target_entropy=target, **off, **common)
    elif ts.algo == "td3":
        from stable_baselines3.common.noise import NormalActionNoise
        half = (CONTINUOUS_BOUNDS_G_M3[1] - CONTINUOUS_BOUNDS_G_M3[0]) / 2  # the noise in the scaled [-1, 1] space,
        n = env.action_space.shape[0]  # the same share of its range on every handle
        noise = NormalActionNoise(np.zeros(n), np.full(n, ts.action_noise_g_m3 / half))
        model = sb3.TD3("MlpPolicy", env, action_noise=noise, **off, **common)
    else:
        model = sb3.PPO("MlpPolicy", env, n_steps=ts.n_steps, batch_size=ts.batch_size, n_epochs=ts.n_epochs,
                        ent_coef=ts.ppo_ent_coef, **common)
    model.set_logger(quiet_logger())
    env.seed(EPISODE_SEED_BASE + 100 * ts.seed)  # the first episodes' seeds; the next ones from each env
    return model


def folder_of(ts: TrainingSettings, store_root) -> Path:
    return Path(store_root) / f"{ts.label()}-{settings_key(ts)}"


def is_done(ts: TrainingSettings, store_root) -> bool:
    f = folder_of(ts, store_root)
    return (f / POLICY).exists() and (f / CURVE).exists() and _settings_match(ts, f)


def _settings_match(ts, folder: Path) -> bool:
    try:
        return json.loads((folder / "settings.json").read_text()) == json.loads(canonical_json(ts))
    except (OSError, ValueError):
        return False


class _Curve:
    """The cost [EUR] of every decision of every environment, collected by a callback."""

    def __init__(self, n_envs: int, costs=None, validation=None):
        self.costs = [list(c) for c in costs] if costs is not None else [[] for _ in range(n_envs)]
        self.validation = [tuple(v) for v in validation or ()]  # (transitions, validation cost [EUR/d])

    def callback(self, on_step):
        from stable_baselines3.common.callbacks import BaseCallback
        curve = self

        class Record(BaseCallback):
            def _on_step(self) -> bool:
                for k, info in enumerate(self.locals["infos"]):
                    curve.costs[k].append(float(info["cost_EUR"]))
                on_step(len(self.locals["infos"]))
                return True

        return Record()


CHECKPOINT, PREVIOUS, PARTIAL = "checkpoint", "checkpoint.previous", "checkpoint.partial"
"""The checkpoint, the one before it while the new one is moved into place, and one being written."""
CHECKPOINT_FILES = ("model.zip", "state.pkl")
"""What every checkpoint holds: pickles of Stable-Baselines3 and of the environments, read back only where
they verify (``experiments.core.signing``)."""
REPLAY_BUFFER = "replay_buffer.pkl"
"""What an off-policy agent's checkpoint holds besides (its replay buffer): required where it has one."""


def checkpoint_files(algo: str) -> tuple:
    """The files a checkpoint of ``algo`` must hold and its manifest list."""
    return CHECKPOINT_FILES + ((REPLAY_BUFFER,) if algo in OFF_POLICY else ())


def _save_checkpoint(folder: Path, model, env, curve: _Curve) -> None:
    """Write the checkpoint whole, sign it, then move it into place: the previous one is removed only once
    the new one is there, so an interruption at any moment leaves one complete checkpoint."""
    _, torch = sb3_modules()
    tmp = folder / PARTIAL
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    model.save(tmp / "model.zip")
    names = list(CHECKPOINT_FILES)
    if hasattr(model, "replay_buffer"):
        model.save_replay_buffer(tmp / REPLAY_BUFFER)
        names.append(REPLAY_BUFFER)
    state = {"envs": env.env_method("snapshot"), "torch": torch.get_rng_state(), "numpy": np.random.get_state(),
             "action_space": model.action_space.np_random.bit_generator.state,
             "costs": curve.costs, "validation": curve.validation, "num_timesteps": model.num_timesteps}
    with open(tmp / "state.pkl", "wb") as f:
        pickle.dump(state, f)
    signing.sign(tmp, names)
    ck, prev = folder / CHECKPOINT, folder / PREVIOUS
    if ck.exists():
        shutil.rmtree(prev, ignore_errors=True)
        ck.rename(prev)
    tmp.rename(ck)
    shutil.rmtree(prev, ignore_errors=True)


def resumable_checkpoint(folder: Path, algo: str) -> Path | None:
    """The checkpoint a training resumes from: ``checkpoint``, or where it is missing or does not verify,
    ``checkpoint.previous``; each one passed over, and a partial write left behind, named in a warning
    with what it held back. A checkpoint verifies where its signed manifest lists exactly its files, each
    as written here, and every file ``algo``'s checkpoint needs (``checkpoint_files``). None: restart from
    zero (said so where something was there)."""
    folder = Path(folder)
    found = []
    if (folder / PARTIAL).exists():
        found.append(f"{folder / PARTIAL} (an interrupted write) is discarded")
        shutil.rmtree(folder / PARTIAL, ignore_errors=True)
    for name in (CHECKPOINT, PREVIOUS):
        ck = folder / name
        if not ck.exists():
            continue
        bad = signing.problems(ck, required=checkpoint_files(algo))
        if not bad:
            if found:
                warnings.warn(f"rl_training: {'; '.join(found)}; resuming from {ck}", RuntimeWarning, stacklevel=2)
            return ck
        found.append(f"{ck} is not loaded ({'; '.join(bad[:3])})")
    if found:
        warnings.warn(f"rl_training: {'; '.join(found)}; nothing was unpickled, the training restarts from zero",
                      RuntimeWarning, stacklevel=2)
    return None


def _load_checkpoint(ck: Path, ts: TrainingSettings, env):
    """The model, environments and random states of the verified checkpoint ``ck`` (``resumable_checkpoint``),
    read from the files its manifest lists and from no other."""
    files = signing.listed(ck)
    missing = [n for n in checkpoint_files(ts.algo) if n not in files]
    if missing:
        raise ValueError(f"{ck}: its manifest does not list {missing}; it is not a checkpoint to resume from")
    sb3, torch = sb3_modules()
    classes = {"dqn": sb3.DQN, "sac": sb3.SAC, "td3": sb3.TD3, "ppo": sb3.PPO}
    model = classes[ts.algo].load(ck / "model.zip", env=env, device="cpu", force_reset=False)
    model.set_logger(quiet_logger())
    if REPLAY_BUFFER in files:
        model.load_replay_buffer(ck / REPLAY_BUFFER)
    with open(ck / "state.pkl", "rb") as f:
        state = pickle.load(f)  # verified above: written and signed by this machine (resumable_checkpoint)
    for k, blob in enumerate(state["envs"]):
        env.env_method("restore", blob, indices=[k])
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    model.action_space.np_random.bit_generator.state = state["action_space"]  # DQN's exploration draws from it
    return model, _Curve(ts.n_envs, state["costs"], state.get("validation"))


class Validation:
    """The model selection's episodes: the policy, deterministic, on the validation episodes
    (``episodes.validation_episodes``: seeds chosen so that their windows hold storm, rain and dry
    weather) over ``validation_days`` each, in this process; scored by the reward's objective without its
    baseline (the cost, or the energy and the weighted excess)."""

    def __init__(self, ts: TrainingSettings):
        self.env = make_env(ts, days=ts.validation_days)()
        self.seeds = list(validation_episodes(ts.preset, ts.episode_skip_d, ts.validation_days, ts.validation_seeds))
        self.days = ts.validation_days

    def cost_EUR_d(self, model) -> float:
        """The mean objective of the validation episodes [EUR/d]."""
        total = 0.0
        for seed in self.seeds:
            obs, _ = self.env.episode(seed)
            done = False
            while not done:
                action, _ = model.predict(obs, deterministic=True)
                obs, _, terminated, truncated, info = self.env.step(action)
                total += float(info["objective_EUR"])
                done = terminated or truncated
        return total / (len(self.seeds) * self.days)

    def close(self):
        self.env.close()


def _validate(folder: Path, ts, model, validation: Validation, history: list) -> float:
    """Evaluate the policy now, append (transitions, cost [EUR/d]) to ``history`` and keep it as
    ``best.pt`` where it is the cheapest so far; returns the cost."""
    cost = validation.cost_EUR_d(model)
    if not history or cost < min(c for _, c in history):
        _save_policy(folder, ts, model, BEST, validation_cost_EUR_d=cost, selected_at_transitions=model.num_timesteps)
    history.append((int(model.num_timesteps), cost))
    return cost


def train(ts: TrainingSettings, store_root, *, on_step=None, stop_after_chunks: int | None = None,
          processes: bool = True, on_validation=None) -> Path:
    """Train (or resume, or find stored) the agent of ``ts``; returns its folder in the store.
    ``on_step(n)``: called with the number of transitions after each environment step (progress).
    ``stop_after_chunks``: stop after this many chunks, as an interruption would (for tests).
    ``on_validation(k, cost_EUR_d)``: called after the k-th validation (k = 1, 2, ...); returning False
    stops the training there with no policy written (a pruned tuning trial)."""
    folder = folder_of(ts, store_root)
    if is_done(ts, store_root):
        return folder
    if ts.validation_seeds:  # before any work: the validation's seeds apart from training and evaluation
        check_disjoint(TRAINING_SEEDS, validation_episodes(ts.preset, ts.episode_skip_d, ts.validation_days,
                                                           ts.validation_seeds), EVALUATION_SEEDS)
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_text(folder / "settings.json", canonical_json(ts))
    one_thread()
    env = vec_env(ts, processes=processes)
    validation = Validation(ts) if ts.validation_seeds else None
    try:
        ck = resumable_checkpoint(folder, ts.algo)
        if ck is not None:
            model, curve = _load_checkpoint(ck, ts, env)
        else:
            model, curve = build(ts, env), _Curve(ts.n_envs)
        history = curve.validation
        chunk = ts.checkpoint_decisions * ts.n_envs
        total = ts.decisions * ts.n_envs
        done = model.num_timesteps
        if done and on_step is not None:
            on_step(done)
        callback = curve.callback(on_step or (lambda n: None))
        chunks = 0
        while done < total:
            n = min(chunk, total - done)
            model.learn(n, reset_num_timesteps=False, callback=callback)
            done = model.num_timesteps
            chunks += 1
            if validation is not None:
                cost = _validate(folder, ts, model, validation, history)
                if on_validation is not None and on_validation(len(history), cost) is False:
                    return folder
            if done < total:
                _save_checkpoint(folder, model, env, curve)
                if stop_after_chunks is not None and chunks >= stop_after_chunks:
                    return folder
        _save_policy(folder, ts, model, LAST)
        if validation is None:
            shutil.copyfile(folder / LAST, folder / POLICY)
            shutil.copyfile(folder / f"{LAST}.json", folder / f"{POLICY}.json")
        else:  # the policy is the one the validation selected
            shutil.copyfile(folder / BEST, folder / POLICY)
            shutil.copyfile(folder / f"{BEST}.json", folder / f"{POLICY}.json")
        costs = np.array(curve.costs, float)[:, :ts.decisions]
        val = np.array(history, float).reshape(-1, 2)
        seeds = np.array([s for run in env.get_attr("seeds_run") for s in run], np.int64)
        vseeds = np.array(validation.seeds if validation is not None else [], np.int64)
        check_disjoint(seeds.tolist(), vseeds.tolist(), EVALUATION_SEEDS)
        atomic_write(folder / CURVE, lambda p: np.savez_compressed(
            p, cost_EUR=costs, validation_transitions=val[:, 0], validation_cost_EUR_d=val[:, 1],
            training_episode_seeds=seeds, validation_episode_seeds=vseeds))
        for name in (CHECKPOINT, PREVIOUS):
            shutil.rmtree(folder / name, ignore_errors=True)
    finally:
        env.close()
        if validation is not None:
            validation.close()
    return folder


def _save_policy(folder: Path, ts: TrainingSettings, model, name: str = POLICY, **extra) -> None:
    interface = Interface(**ts.interface_options)
    save_policy(model, folder / name, ts.algo, interface, ts.observation_scales, net_arch=ts.net_arch,
                trained=json.loads(canonical_json(ts)), **extra)


__all__ = ["train", "folder_of", "is_done", "TrainingEnv", "make_env", "vec_env", "POLICY", "CURVE"]
