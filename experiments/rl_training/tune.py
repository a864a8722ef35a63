"""The hyperparameter search: per algorithm, Optuna's TPE sampler with a median pruner over short
trainings, as RL Baselines3 Zoo tunes, and the tuned settings stored as a data file per algorithm.

A trial is one training (``train.train``) of ``TuningSettings.days`` simulated days in
``n_envs`` environments with the trial's sampled settings, validated after every checkpoint interval
on the validation episodes (``experiments.rl_training.episodes``); its value is its best validation cost
[EUR/d] (the policy model selection would keep). After each validation the trial reports the cost to
Optuna, which prunes it where it is worse than the median of the earlier trials at the same step.

Choices made here:
- seeds: trial k trains from seed ``TUNING_SEED_BASE`` + k, its episodes drawn from the training seeds
  (``episodes.TRAINING_SEEDS``), validated on the validation episodes: the search never sees the study's
  evaluation seeds;
- the protocol of the final trainings (``protocol``): the reward baseline (``REWARD_BASELINE_G_M3``),
  56-day episodes past the warm-up, three validation episodes of 28 days (storm, rain and dry weather);
  a trial is ``days`` per environment of that (112 d on 2 environments: about 2e4 transitions at 15 min);
- what a trial must beat: the constant set-points 0.5-1.5 g/m3 held on the same validation episodes,
  run once per search (``constants_on_validation``, in its journal) and reported beside the trials;
- the space (``space``): the Zoo's ranges where they fit this problem, and what this problem adds: the
  decision interval (15 min or 1 h) with gamma 0.98-0.999 (at 1 h and 0.995 a horizon of about 8 days,
  near the sludge age), the reward scale per 15 min (0.02-1 EUR: the difference between neighbouring
  set-points is near 0.1 of it at the low end), the learning rate log-uniform 1e-5 to 3e-3, batch
  size, hidden layers; for the off-policy agents about one gradient step per transition (each call
  after ``train_every`` decisions of the ``n_envs`` environments makes that many steps), the buffer and
  learning start; SAC's entropy coefficient and target; TD3's exploration noise (0.05-0.5 g/m3); DQN's
  epsilon and target-network interval; PPO's rollout, epochs and entropy bonus;
- storage: Optuna's journal file (JSON lines, nothing is unpickled) in the store, named by the key of the
  tuning settings, so the same command after an interruption goes on with the trials it has, and other
  settings start another search; the trainings of the trials are stored too (a trial finished is not
  run again);
- the sampler is seeded (``seed``), so the same settings sample the same trials; a study with trials
  run in parallel would not be (one trial at a time here: each uses both cores).
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from plant.infrastructure.files import atomic_write_text
from plant.inputs.influent import STEPS_PER_DAY
from plant.simulation.solver import SolverSettings

from ..core.store import canonical_json, settings_key
from .settings import (
    DECISION_INTERVALS_MIN,
    EPISODE_DAYS,
    REWARD_BASELINE_G_M3,
    STEP_MIN,
    TRAINING_ALGORITHMS,
    TrainingSettings,
)
from .train import Validation, train

TUNING_SEED_BASE = 200
"""Trial k trains from seed 200 + k (the final trainings use 0, 1, ...)."""
HYPERPARAMS = Path(__file__).with_name("hyperparams")
"""The tuned settings, one JSON file per algorithm (``<algo>.json``), used by default."""
TUNED_FIELDS = ("gamma", "learning_rate", "batch_size", "net_arch", "reward_offset_EUR", "train_every",
                "gradient_steps", "buffer_size", "learning_starts", "ent_coef", "action_noise_g_m3", "epsilon",
                "target_update", "n_steps", "n_epochs", "ppo_ent_coef", "decision_interval_min", "reward_scale_EUR",
                "target_entropy")
"""The training settings a hyperparameter file may set."""
NETS = {"tiny": (32, 32), "small": (64, 64), "medium": (256, 256)}


@dataclass(frozen=True)
class TuningSettings:
    """One hyperparameter search.

    Attributes:
        algo: The algorithm searched ('sac', 'td3', 'ppo', 'dqn').
        trials: Trials to run (finished and pruned ones count) [-].
        days: Simulated days of each trial's training per environment [d].
        n_envs: Environments per training [-].
        validate_every_d: Days per environment between validations (the pruning steps) [d].
        validation_seeds: Validation episodes per validation [-].
        validation_days: Length of each [d].
        preset: The study preset of the environment.
        seed: The sampler's seed [-].
        skip_warmup: Episodes start after the preset's warm-up (each one random weather) [-].
        solver: How the plant is integrated (None: the preset's).
    """

    algo: str = "sac"
    trials: int = 20
    days: int = 112
    n_envs: int = 2
    validate_every_d: int = 28
    validation_seeds: int = 3
    validation_days: int = 28
    preset: str = "paper"
    seed: int = 0
    skip_warmup: bool = True
    solver: SolverSettings | None = field(default=None, metadata={"store_key": "unless_none"})

    def __post_init__(self):
        bad = []
        if self.algo not in TRAINING_ALGORITHMS:
            bad.append(f"algo must be one of {list(TRAINING_ALGORITHMS)}, got {self.algo!r}")
        for name in ("trials", "days", "n_envs", "validate_every_d", "validation_seeds", "validation_days"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                bad.append(f"{name} must be an integer >= 1, got {v!r}")
        if not bad and self.days % self.validate_every_d:
            bad.append(f"days ({self.days}) must be a whole number of validate_every_d ({self.validate_every_d})")
        if bad:
            raise ValueError("rl_training tuning: " + "; ".join(bad))

    def search_key(self) -> str:
        """The key of the search (all but the number of trials: more trials extend the same search)."""
        return settings_key(dataclasses.replace(self, trials=1))

    def base(self, offset_EUR: float = 0.0) -> TrainingSettings:
        """The trials' settings before sampling: the preset's signals, the search's budget."""
        from ..setups.presets import preset
        agent = preset(self.preset).agent_settings()
        signals = agent.signals if agent is not None else TrainingSettings().signals
        return TrainingSettings(algo=self.algo, preset=self.preset, days=self.days, n_envs=self.n_envs,
                                episode_days=min(self.days, EPISODE_DAYS), checkpoint_every_d=self.validate_every_d,
                                signals=signals, reward_baseline_g_m3=REWARD_BASELINE_G_M3,
                                validation_seeds=self.validation_seeds, validation_days=self.validation_days,
                                seed=TUNING_SEED_BASE, n_steps=STEPS_PER_DAY,
                                episode_skip_d=warmup_days(self.preset) if self.skip_warmup else 0,
                                solver=self.solver)


PPO_ROLLOUTS = (96, 192, 384, 448, 768)
"""PPO's rollout lengths sampled [decisions], those that divide the validation interval."""


def warmup_days(preset_name: str) -> int:
    """The preset's warm-up [d] (its scenario's constant and dry days before the random weather; 0 if none)."""
    from ..setups.presets import preset
    return int(getattr(preset(preset_name).scenario(0), "warmup_d", 0))


def space(trial, algo: str, n_envs: int, validate_every_d: int) -> dict:
    """The settings trial ``trial`` samples for ``algo`` (see the module docstring) for ``n_envs``
    environments validated every ``validate_every_d`` days (PPO's rollout divides the decisions between)."""
    interval = trial.suggest_categorical("decision_interval_min", list(DECISION_INTERVALS_MIN))
    steps = int(round(interval / STEP_MIN))
    p = {"decision_interval_min": interval,
         "gamma": trial.suggest_categorical("gamma", [0.98, 0.99, 0.995, 0.999]),
         "learning_rate": trial.suggest_float("learning_rate", 1e-5, 3e-3, log=True),
         "net_arch": NETS[trial.suggest_categorical("net_arch", list(NETS))],
         "reward_scale_EUR": steps * trial.suggest_categorical("reward_scale_per_15min_EUR", [0.02, 0.05, 0.2, 1.0])}
    if algo == "ppo":
        decisions = validate_every_d * STEPS_PER_DAY // steps
        p["n_steps"] = trial.suggest_categorical(f"n_steps_{interval:g}min",
                                                 [n for n in PPO_ROLLOUTS if decisions % n == 0])
        p["batch_size"] = trial.suggest_categorical("batch_size", [32, 64, 96])
        p["n_epochs"] = trial.suggest_categorical("n_epochs", [5, 10, 20])
        p["ppo_ent_coef"] = trial.suggest_categorical("ppo_ent_coef", [0.0, 1e-4, 1e-3, 1e-2])
        return p
    p["batch_size"] = trial.suggest_categorical("batch_size", [128, 256, 512])
    p["buffer_size"] = trial.suggest_categorical("buffer_size", [100_000, 1_000_000])
    p["learning_starts"] = trial.suggest_categorical("learning_starts", [960, 2880])
    p["train_every"] = trial.suggest_categorical("train_every", [1, 4, 16])
    if algo == "dqn":
        p["gradient_steps"] = trial.suggest_categorical("gradient_steps", [1, 2, 4])
        p["epsilon"] = trial.suggest_float("epsilon", 0.02, 0.3, log=True)
        p["target_update"] = trial.suggest_categorical("target_update", [960, 4000, 10_000])
        return p
    p["gradient_steps"] = p["train_every"] * n_envs  # about one gradient step per transition
    if algo == "sac":
        p["ent_coef"] = trial.suggest_categorical("ent_coef", ["auto", "auto_0.1", "0.001", "0.0001"])
        p["target_entropy"] = trial.suggest_categorical("target_entropy", [-1.0, -3.0, -6.0])
    else:
        p["action_noise_g_m3"] = trial.suggest_float("action_noise_g_m3", 0.05, 0.5, log=True)
    return p


VALIDATION_CONSTANTS_G_M3 = tuple(round(0.5 + 0.1 * k, 2) for k in range(11))
"""The constant DO set-points run on a search's validation episodes [g O2/m3]: what a trial must beat."""


def constants_on_validation(ts: TrainingSettings) -> dict:
    """{set-point [g O2/m3] as text: the validation cost [EUR/d]} of each of ``VALIDATION_CONSTANTS_G_M3``
    held on the validation episodes of ``ts`` (the objective a trial's value is)."""
    v = Validation(dataclasses.replace(ts, algo="sac"))  # a box action: the set-point itself

    class Hold:
        def __init__(self, sp):
            self.sp = sp

        def predict(self, obs, deterministic=True):
            return np.array([self.sp]), None
    try:
        return {f"{sp:.2f}": float(v.cost_EUR_d(Hold(sp))) for sp in VALIDATION_CONSTANTS_G_M3}
    finally:
        v.close()


def _optuna():
    try:
        import optuna
    except ImportError:
        raise ImportError("the hyperparameter search needs optuna (the optional extra 'rl'): "
                          "python -m pip install -e '.[rl]'") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def search_folder(tune: TuningSettings, store_root) -> Path:
    return Path(store_root) / "tuning" / f"{tune.algo}-{tune.search_key()}"


def tune(tune: TuningSettings, store_root, *, on_trial=None) -> dict:
    """Run the search ``tune`` (or go on with it) until it has ``trials`` finished or pruned trials;
    returns its summary (``summary``). ``on_trial(done, total)``: called after each trial."""
    optuna = _optuna()
    folder = search_folder(tune, store_root)
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_text(folder / "settings.json", canonical_json(tune))
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(folder / "journal.log")))
    study = optuna.create_study(study_name=tune.algo, storage=storage, direction="minimize", load_if_exists=True,
                                sampler=optuna.samplers.TPESampler(seed=tune.seed, n_startup_trials=5),
                                pruner=optuna.pruners.MedianPruner(n_startup_trials=3, n_warmup_steps=1))
    for t in study.trials:  # a trial an interruption left running: failed, its number not reused
        if t.state == optuna.trial.TrialState.RUNNING:
            study.tell(t.number, state=optuna.trial.TrialState.FAIL)
    base = tune.base()
    if "constants_EUR_d" not in study.user_attrs:
        study.set_user_attr("constants_EUR_d", constants_on_validation(base))
    store_trials = folder / "trials"

    def objective(trial):
        sampled = space(trial, tune.algo, tune.n_envs, tune.validate_every_d)
        ts = dataclasses.replace(base, seed=TUNING_SEED_BASE + trial.number, **sampled)
        trial.set_user_attr("settings", {k: list(v) if isinstance(v, tuple) else v for k, v in sampled.items()})
        costs = []

        def report(step, cost):
            costs.append(cost)
            trial.report(cost, step)
            return not trial.should_prune()

        train(ts, store_trials, on_validation=report)
        if len(costs) < tune.days // tune.validate_every_d:
            raise optuna.TrialPruned()
        return min(costs)

    ended = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)

    def finished():
        return [t for t in study.trials if t.state in ended]

    while len(finished()) < tune.trials:
        study.optimize(objective, n_trials=1, catch=())
        if on_trial is not None:
            on_trial(len(finished()), tune.trials)
    return summary(tune, study)


def load_search(tune: TuningSettings, store_root) -> dict | None:
    """The summary of the stored search ``tune`` (None where none is stored), read from its journal."""
    folder = search_folder(tune, store_root)
    if not (folder / "journal.log").exists():
        return None
    optuna = _optuna()
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(folder / "journal.log")))
    return summary(tune, optuna.load_study(study_name=tune.algo, storage=storage))


def summary(tune: TuningSettings, study) -> dict:
    """The search as plain data: its settings, budget, every trial (state, value [EUR/d], parameters)
    and the best trial's training settings."""
    import optuna
    trials = [{"number": t.number, "state": t.state.name, "value_EUR_d": t.value, "params": t.params,
               "validations": len(t.intermediate_values),
               "last_EUR_d": t.intermediate_values[max(t.intermediate_values)] if t.intermediate_values else None}
              for t in study.trials]
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    best = min(done, key=lambda t: t.value) if done else None
    return {"tuning": json.loads(canonical_json(tune)), "constants_EUR_d": study.user_attrs.get("constants_EUR_d"),
            "trials": trials, "complete": len(done),
            "pruned": sum(t["state"] == "PRUNED" for t in trials),
            "best": None if best is None else {"number": best.number, "value_EUR_d": best.value,
                                               "params": best.params,
                                               "settings": best.user_attrs["settings"]}}


def write_hyperparams(result: dict, folder: Path = HYPERPARAMS) -> Path:
    """Write the best trial's settings of a search (``tune``'s result) as ``<folder>/<algo>.json``, with
    the search's budget and its five best trials."""
    algo = result["tuning"]["algo"]
    if result["best"] is None:
        raise ValueError(f"rl_training tuning: the {algo} search has no finished trial; nothing to write")
    ranked = sorted((t for t in result["trials"] if t["state"] == "COMPLETE"), key=lambda t: t["value_EUR_d"])
    doc = {"algo": algo, "settings": result["best"]["settings"], "search": result["tuning"],
           "trials": len(result["trials"]), "complete": result["complete"], "pruned": result["pruned"],
           "best_validation_cost_EUR_d": result["best"]["value_EUR_d"], "top_trials": ranked[:5]}
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{algo}.json"
    atomic_write_text(path, json.dumps(doc, indent=1) + "\n")
    return path


def load_hyperparams(algo: str, folder: Path = HYPERPARAMS) -> dict:
    """The tuned settings of ``algo`` ({} where no file is there), checked: a ValueError naming the file
    and the field where it is not JSON, names another algorithm, or sets a field that is not tuned or
    a value the training settings refuse."""
    path = Path(folder) / f"{algo}.json"
    if not path.exists():
        return {}
    try:
        doc = json.loads(path.read_text())
        settings = doc["settings"]
        named = doc["algo"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path}: not a hyperparameter file (expected JSON with 'algo' and 'settings'): "
                         f"{exc}") from None
    if named != algo:
        raise ValueError(f"{path}: names algo {named!r}, expected {algo!r}")
    if not isinstance(settings, dict):
        raise ValueError(f"{path}: 'settings' must be an object of training settings")
    bad = sorted(set(settings) - set(TUNED_FIELDS))
    if bad:
        raise ValueError(f"{path}: field(s) {bad} are not tuned settings; expected some of {', '.join(TUNED_FIELDS)}")
    out = {k: (tuple(v) if isinstance(v, list) else v) for k, v in settings.items()}
    for k, v in out.items():
        if isinstance(v, float) and not math.isfinite(v):
            raise ValueError(f"{path}: settings.{k} must be finite, got {v!r}")
    try:
        TrainingSettings(algo=algo, **out)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: {exc}") from None
    return out


__all__ = ["TuningSettings", "tune", "summary", "write_hyperparams", "load_hyperparams", "space", "HYPERPARAMS",
           "TUNED_FIELDS", "TUNING_SEED_BASE", "warmup_days", "search_folder", "load_search"]
