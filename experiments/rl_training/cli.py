"""``python -m experiments.rl_training``: tune, train, evaluate frozen on the study's seeds, report.

    python -m experiments.rl_training --tune --algo sac,td3      # the searches, into hyperparams/<algo>.json
    python -m experiments.rl_training --algo sac,td3 --seeds 5   # the tuned agents, 5 training seeds

Every option is checked before any work. The searches (``tune``) and the trainings run one after
another, each on ``--n-envs`` environment processes (both cores by default), with one progress bar and
an ETA; both resume after an interruption from what they stored. The evaluation runs the frozen
policies as arms of the preset's ITPI study (``--eval-days`` of its seeds 0..E-1, beside the operator,
ITPI and the constant set-points of ``analysis.CONSTANTS_G_M3``) through the study runner and its store.
The report (``report``) is written from the stores only.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from controllers.registry import parse_settings, spec

from ..core.cli import add_plant_options, add_store_options, command_line, prepare, solver_from, split_names
from ..core.errors import RunsFailed
from ..core.parallel import run_all
from ..core.paths import DATA, ITPI_STORE, REPORTS, shown
from ..core.progress import Progress
from ..core.store import Store
from ..setups.itpi import arm_specs
from ..setups.presets import PRESETS, STUDY_SOLVER, preset
from .analysis import CONSTANTS_G_M3
from .episodes import EVALUATION_SEEDS
from .report import export_trained, report
from .settings import (
    EPISODE_DAYS,
    MULTI_HANDLES,
    MULTI_OBSERVATION,
    OBSERVATIONS,
    REWARD_BASELINE_G_M3,
    STEP_MIN,
    TRAINING_ALGORITHMS,
    TrainingSettings,
)
from .startup import check_arms, startup_study
from .train import POLICY, folder_of, is_done, train
from .tune import HYPERPARAMS, TuningSettings, load_hyperparams, search_folder, tune, warmup_days, write_hyperparams

DEFAULT_STORE = DATA / "rl_training" / "store"
MULTI_REWARD_SCALE_EUR = 1.0
"""The reward scale of the multi-handle trainings per 15 min [EUR]: their energy moves by about 1 EUR per
15 min between the handles' ends (a tank-5 set-point moves the cost by a few hundredths: the tuned scale
is for that)."""
TRANSITIONS = 100_000
"""The default budget of a training [transitions, over all its environments]."""
REFERENCE_ARMS = ("operator", "itpi_0d") + tuple(f"fixed_{sp:.2f}" for sp in CONSTANTS_G_M3)
"""The ITPI study's arms the policies are evaluated beside."""


def solver_of(args):
    """The ``--solver`` settings, None where they are the preset's own (so the keys stay the preset's)."""
    solver = solver_from(args, preset(args.preset).plant.solver)
    return None if solver == preset(args.preset).plant.solver else solver


def build_trainings(args) -> list[TrainingSettings]:
    if args.algo == "none":
        return []
    algos = split_names(args.algo)
    unknown = [a for a in algos if a not in TRAINING_ALGORITHMS]
    if unknown or not algos:
        raise ValueError(f"--algo: unknown algorithm(s) {unknown or [args.algo]}; expected names from "
                         f"{', '.join(TRAINING_ALGORITHMS)}, comma-separated")
    counts = seeds_per_algorithm(args.seeds, algos)
    observations = split_names(args.observations)
    bad = [o for o in observations if o not in OBSERVATIONS]
    if bad or not observations:
        raise ValueError(f"--observations: unknown variant(s) {bad or [args.observations]}; expected names from "
                         f"{', '.join(OBSERVATIONS)}, comma-separated")
    study = preset(args.preset)
    agent = study.agent_settings()
    skip = warmup_days(args.preset) if args.skip_warmup == "yes" else 0
    if args.transitions < 1:
        raise ValueError(f"--transitions must be an integer >= 1, got {args.transitions}")
    base = TrainingSettings(preset=args.preset, days=args.days or args.validate_every, n_envs=args.n_envs,
                            solver=solver_of(args), episode_days=args.episode_days,
                            signals=agent.signals if agent is not None else TrainingSettings().signals,
                            validation_seeds=args.validation_seeds, validation_days=args.validation_days,
                            checkpoint_every_d=args.validate_every, reward_baseline_g_m3=REWARD_BASELINE_G_M3,
                            episode_skip_d=skip)
    changes = parse_settings(args.set)
    fields = {f.name for f in dataclasses.fields(TrainingSettings)} - {"algo", "seed", "preset", "days", "n_envs"}
    bad = sorted(set(changes) - fields)
    if bad:
        raise ValueError(f"--set: unknown setting(s) {bad}; valid: {', '.join(sorted(fields))}")
    if base.episode_days + base.episode_skip_d > study.days:
        raise ValueError(f"--episode-days {base.episode_days} is longer than the preset's run ({study.days} d"
                         + (f" less its {base.episode_skip_d} d of warm-up; --skip-warmup no starts at day 0)"
                            if base.episode_skip_d else ")"))
    sanity = ([a for a in algos if a in ("sac", "td3")] if args.sanity is None
              else [] if args.sanity == "none" else split_names(args.sanity))
    unknown = [a for a in sanity if a not in algos]
    if unknown:
        raise ValueError(f"--sanity: {unknown} are not among --algo {algos}; the blind rows are of algorithms trained "
                         "here ('none' for no blind rows)")
    multi = [] if args.multi == "none" else split_names(args.multi)
    unknown = [a for a in multi if a not in algos or a == "dqn"]
    if unknown:
        raise ValueError(f"--multi: {unknown} are not continuous algorithms of --algo {algos}; the multi-handle rows "
                         "are of sac, td3 or ppo trained here ('none' for none)")
    weights = multi_weights(args) if multi else []
    out = []
    for algo in algos:
        tuned = load_hyperparams(algo, hyperparams_dir(args)) if args.hyperparams == "tuned" else {}
        variants = [(obs, ("DO5",), {}, counts[algo]) for obs in observations]
        variants += [("blind", ("DO5",), {}, counts[algo])] if algo in sanity and "blind" not in observations else []
        variants += [(MULTI_OBSERVATION, MULTI_HANDLES, multi_settings(args, w, tuned), args.multi_seeds)
                     for w in weights] if algo in multi else []
        for obs, handles, more, seeds in variants:
            for seed in range(seeds):
                try:
                    ts = dataclasses.replace(base, algo=algo, seed=seed, observation=obs, handles=handles,
                                             **{**tuned, **changes, **more})
                    # every training validates as often: the interval in days scales with the decision interval
                    ts = dataclasses.replace(ts, checkpoint_every_d=args.validate_every * ts.steps_per_decision)
                    out.append(ts if args.days else dataclasses.replace(ts, days=days_for(ts, args.transitions)))
                except (TypeError, ValueError) as exc:
                    raise ValueError(f"--set: {exc}") from None
    return out


def seeds_per_algorithm(text: str, algos: list[str]) -> dict[str, int]:
    """``--seeds``: one count for every algorithm (``5``) or one per algorithm (``sac=3,td3=5``)."""
    expected = "an integer >= 1 or ALGO=N pairs, e.g. 5 or sac=3,td3=5"
    text = str(text).strip()
    if "=" not in text:
        counts = dict.fromkeys(algos, _seed_count(text, expected))
    else:
        counts = {}
        for part in split_names(text):
            name, _, n = part.partition("=")
            if name not in algos:
                raise ValueError(f"--seeds: {name!r} is not among --algo {algos}; expected {expected}")
            counts[name] = _seed_count(n, expected)
        missing = [a for a in algos if a not in counts]
        if missing:
            raise ValueError(f"--seeds: no count for {missing}; expected one per --algo, {expected}")
    return counts


def _seed_count(text: str, expected: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"--seeds: {text!r} is not a count; expected {expected}")
    return n


def multi_weights(args) -> list[float]:
    """``--multi-weights``, checked: numbers >= 0 [EUR per g/m3 d]."""
    try:
        weights = [float(w) for w in split_names(args.multi_weights)]
    except ValueError:
        weights = []
    if not weights or any(not (w >= 0 and w < float("inf")) for w in weights):
        raise ValueError(f"--multi-weights: expected comma-separated numbers >= 0 [EUR per g/m3 d], got "
                         f"{args.multi_weights!r}")
    return weights


def multi_settings(args, weight: float, tuned: dict) -> dict:
    """The settings of a multi-handle training with violation weight ``weight``: the constrained problem on
    ``--multi-preset``'s plant (energy and the weighted excess over the limits), the reward scale
    ``MULTI_REWARD_SCALE_EUR`` per 15 min at the training's decision interval."""
    interval = tuned.get("decision_interval_min", TrainingSettings().decision_interval_min)
    steps = int(round(interval / STEP_MIN))
    return {"preset": args.multi_preset, "reward": "energy_violations", "violation_weight_EUR_per_g_m3_d": weight,
            "reward_scale_EUR": MULTI_REWARD_SCALE_EUR * steps,
            "episode_skip_d": warmup_days(args.multi_preset) if args.skip_warmup == "yes" else 0}


def days_for(ts: TrainingSettings, transitions: int) -> int:
    """The training days per environment [d] that give at least ``transitions`` transitions over the
    ``n_envs`` environments at the training's decision interval, in whole validation intervals."""
    per_interval = ts.checkpoint_decisions * ts.n_envs
    return -(-transitions // per_interval) * ts.checkpoint_every_d


def hyperparams_dir(args) -> Path:
    """Where the tuned settings are read and written: the package's ``hyperparams/`` for the default
    store, beside the store otherwise (a search elsewhere never replaces the shipped settings)."""
    return HYPERPARAMS if Path(args.store) == DEFAULT_STORE else Path(args.store).parent / "hyperparams"


def hyperparam_sources(args) -> dict:
    """{algo: where its settings came from} for the report."""
    if args.algo == "none":
        return {}
    out = {}
    for algo in split_names(args.algo):
        path = hyperparams_dir(args) / f"{algo}.json"
        out[algo] = (f"tuned ({shown(path)})" if args.hyperparams == "tuned" and path.exists()
                     else "the defaults of TrainingSettings (no tuned file)" if args.hyperparams == "tuned"
                     else "the defaults of TrainingSettings (--hyperparams defaults)")
        if args.set:
            out[algo] += f", then --set {' '.join(args.set)}"
    return out


def in_itpi_frame(ts: TrainingSettings) -> bool:
    """Whether a training's policy is evaluated in the ITPI study's frame: those on the tank-5 DO alone
    (the multi-handle policies act on handles the preset's plant leaves to its loops: the BSM1 scoreboard
    scores them)."""
    return ts.handles == ("DO5",)


def eval_study(args, trainings, store_root: Path, *, blind: bool = True):
    """The ITPI-family study that evaluates the frozen policies: the preset over ``--eval-days``, seeds
    0..E-1, the reference arms and one arm per trained tank-5 policy (``user_<label>``; the blind ones,
    the sanity floor, where ``blind``)."""
    base = preset(args.preset, solver_of(args))
    user = tuple((ts.label(), spec("sb3", path=str(folder_of(ts, store_root) / POLICY)))
                 for ts in trainings if is_done(ts, store_root) and in_itpi_frame(ts)
                 and (blind or ts.observation != "blind"))
    return dataclasses.replace(base, days=args.eval_days or base.days, seeds=args.eval_seeds,
                               arms=arm_specs(REFERENCE_ARMS, base.agent_settings(), user=user))


def ood_study(args, trainings, store_root: Path):
    """The evaluation out of distribution: the same arms on an influent no policy trained on, the built-in
    generator's days of random dry, rain and storm weather (the ``daily`` preset's weather) with the
    preset's cost and sensors, from the plant's steady state, over ``--eval-days`` less the preset's
    warm-up, the blind policies left out (their question, the sanity floor, is asked in distribution);
    None where ``--ood no``."""
    if getattr(args, "ood", "yes") == "no":
        return None
    study = eval_study(args, trainings, store_root, blind=False)  # the sanity floor is in distribution
    daily = preset("daily")
    days = study.days - (study.warmup_constant_d + study.warmup_dry_d)
    return dataclasses.replace(study, weather=daily.weather, official_influent=False, warmup_constant_d=0,
                               warmup_dry_d=0, days=max(days, 1), preset=f"{study.preset}, out of distribution")


def startup_arms(args) -> tuple:
    """The deep-RL start-up arms: ``--startup``, by default ``<algo>_0d`` and ``<algo>_90d`` of each
    off-policy ``--algo`` (PPO learns on-policy: it has no online agent with the operator's transitions)."""
    if args.startup == "none":
        return ()
    if args.startup is None:
        algos = () if args.algo == "none" else split_names(args.algo)
        return tuple(f"{a}_{d}d" for a in algos if a != "ppo" for d in (0, 90))
    return check_arms(split_names(args.startup))


def startup_settings(args):
    arms = startup_arms(args)
    return startup_study(args.preset, arms, args.startup_seeds, args.startup_days, solver_of(args)) if arms else None


def run_trainings(trainings, store_root: Path, progress: bool) -> dict:
    """Train every setting not stored yet, one after another; returns {label: wall time [s]} of those run."""
    todo = [ts for ts in trainings if not is_done(ts, store_root)]
    if not todo:
        return {}
    total = sum(ts.decisions * ts.n_envs for ts in todo)
    bar = Progress(total, f"rl_training: {len(todo)} trainings", progress)
    walls, offset = {}, 0
    for i, ts in enumerate(todo):
        started = time.perf_counter()
        seen = {"n": 0}

        def on_step(n, ts=ts, seen=seen, i=i, offset=offset):
            seen["n"] += n
            bar.report(None, offset + seen["n"])

        train(ts, store_root, on_step=on_step)
        walls[ts.label()] = time.perf_counter() - started
        offset += ts.decisions * ts.n_envs
        meta = folder_of(ts, store_root) / "wall.json"
        meta.write_text(json.dumps({"wall_s": walls[ts.label()], "n_envs": ts.n_envs}))
    bar.close()
    return walls


@dataclass
class Context:
    """What the report needs of a command: its trainings, stores, studies and searches."""

    args: argparse.Namespace
    trainings: list
    store_root: Path
    command: str
    startup: object = None
    tuning_results: list = field(default_factory=list)

    @property
    def eval_store(self) -> Path:
        return self.args.eval_store

    @property
    def preset(self) -> str:
        return self.args.preset

    reference_arms = REFERENCE_ARMS

    def eval_study(self):
        return eval_study(self.args, self.trainings, self.store_root)

    def ood_study(self):
        return ood_study(self.args, self.trainings, self.store_root)

    in_itpi_frame = staticmethod(in_itpi_frame)

    @staticmethod
    def policy_arm(ts) -> str:
        return f"user_{ts.label()}"

    @property
    def hyperparam_sources(self) -> dict:
        return hyperparam_sources(self.args)


def searches(args) -> list[TuningSettings]:
    """The searches of ``--tune`` (one per ``--algo``), checked."""
    if args.algo == "none":
        return []
    return [TuningSettings(algo=a, trials=args.tune_trials, days=args.tune_days, n_envs=args.n_envs,
                           validate_every_d=args.tune_validate_every, validation_days=args.tune_validation_days,
                           preset=args.preset, skip_warmup=args.skip_warmup == "yes", solver=solver_of(args))
            for a in split_names(args.algo)]


def run_searches(todo: list[TuningSettings], store_root: Path, progress: bool, folder: Path) -> list[Path]:
    """Run (or go on with) each search and write its best settings to ``<folder>/<algo>.json``."""
    bar = Progress(sum(t.trials for t in todo), f"rl_training: {len(todo)} hyperparameter searches", progress)
    written, offset = [], 0
    for t in todo:
        result = tune(t, store_root, on_trial=lambda done, total, offset=offset: bar.report(None, offset + done))
        offset += t.trials
        written.append(write_hyperparams(result, folder))
    bar.close()
    return written


def stored_searches(args, store_root: Path) -> list[dict]:
    """The summaries of the stored searches of ``--algo`` with the ``--tune-*`` settings."""
    out = []
    for t in searches(args):
        if (search_folder(t, store_root) / "journal.log").exists():
            from .tune import load_search
            out.append(load_search(t, store_root))
    return out


def throughput(args) -> None:
    """``--throughput``: the table of ``throughput.table`` for ``--algo``, printed and stored."""
    from plant.infrastructure.files import atomic_write_text

    from .throughput import table
    try:
        algos = [a for a in split_names(args.algo) if a in TRAINING_ALGORITHMS] if args.algo != "none" else []
        if not algos:
            raise ValueError(f"--throughput needs --algo from {', '.join(TRAINING_ALGORITHMS)}")
    except ValueError as exc:
        raise SystemExit(f"python -m experiments.rl_training: error: {exc}") from None
    envs = tuple(dict.fromkeys((1, args.n_envs)))
    res = table(algos, envs)
    for algo, by in res.items():
        rates = "; ".join(f"{n} env(s): {r['steps_per_s']:.0f} env-steps/s" for n, r in by.items())
        print(f"{algo.upper():4s} {rates}")
    path = DATA / "rl_training" / "throughput.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps({"days": 14, "results": res}, indent=1))
    print(f"throughput: {shown(path)}")


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m experiments.rl_training",
                                 description="Tune and train Stable-Baselines3 agents in a preset's environment, "
                                             "evaluate them frozen on the study's seeds, and report.")
    ap.add_argument("--algo", default="sac", help=f"comma-separated, from {', '.join(TRAINING_ALGORITHMS)} "
                    "('none': no training, only the --startup arms)")
    ap.add_argument("--seeds", default="5", help="training seeds 0..N-1 per algorithm and variant (default 5), or "
                    "one count per algorithm, e.g. sac=3,td3=5")
    ap.add_argument("--transitions", type=int, default=TRANSITIONS,
                    help=f"transitions per training over all its environments (default {TRANSITIONS}): the days "
                         "they take at each training's decision interval, in whole --validate-every intervals")
    ap.add_argument("--days", type=int, default=None, help="simulated days of training per environment [d] "
                    "(instead of --transitions)")
    ap.add_argument("--n-envs", type=int, default=2, help="environments, each in its own process (default 2)")
    ap.add_argument("--episode-days", type=int, default=EPISODE_DAYS,
                    help=f"training episode length [d] (default {EPISODE_DAYS}; at most the preset's run)")
    ap.add_argument("--skip-warmup", default="yes", choices=("yes", "no"),
                    help="yes: every training and validation episode starts after the preset's warm-up, so each is "
                         "random weather (default); no: from day 0, as the preset's run")
    ap.add_argument("--preset", default="paper", choices=list(PRESETS))
    ap.add_argument("--observations", default="paper", metavar="VARIANTS",
                    help=f"observation variants, comma-separated, from {', '.join(OBSERVATIONS)} (default paper; "
                         "blind: the sanity floor)")
    ap.add_argument("--sanity", default=None, metavar="ALGOS",
                    help="algorithms also trained on the blind observation, the sanity floor: each must find the best "
                         "constant set-point (default sac,td3, those of --algo; 'none')")
    ap.add_argument("--multi", default="none", metavar="ALGOS",
                    help="algorithms also trained on every handle of the literature's set-up (the DO of tanks 3-5 and "
                         "Q_a, observing the time of day) as a constrained problem: energy plus a weight times the "
                         "effluent's S_NH and N_tot excess over the BSM1 limits, one training per --multi-weights, on "
                         "--multi-preset's plant; scored on the BSM1 scoreboard (default none; e.g. td3)")
    ap.add_argument("--multi-weights", default="30,100,300", metavar="EUR",
                    help="the violation weights of the multi-handle trainings [EUR per g/m3 d] (default 30,100,300: "
                         "a Pareto curve of energy against violation time)")
    ap.add_argument("--multi-preset", default="scoreboard", choices=list(PRESETS),
                    help="the preset the multi-handle agents train in (default scoreboard: the BSM1 sensors, noise)")
    ap.add_argument("--multi-seeds", type=int, default=1, help="training seeds per multi-handle weight (default 1)")
    ap.add_argument("--hyperparams", default="tuned", choices=("tuned", "defaults"),
                    help="tuned: each algorithm's experiments/rl_training/hyperparams/<algo>.json where it exists "
                         "(default); defaults: TrainingSettings' own")
    ap.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                    help="training settings over the tuned ones, e.g. learning_rate=0.001 net_arch=[32,32]")
    _validation_options(ap)
    _tuning_options(ap)
    _evaluation_options(ap)
    add_plant_options(ap, solver_default=f"the preset's, {STUDY_SOLVER.describe()}")
    add_store_options(ap, DEFAULT_STORE)
    return ap


def _validation_options(ap) -> None:
    ap.add_argument("--validation-seeds", type=int, default=3,
                    help="validation episodes (storm, rain, dry weather in turn) after every --validate-every days, "
                         "the best policy kept (default 3; 0: keep the last)")
    ap.add_argument("--validation-days", type=int, default=28, help="length of each validation episode [d] "
                    "(default 28)")
    ap.add_argument("--validate-every", type=int, default=56, help="days per environment between validations "
                    "(and checkpoints) at 15-min decisions [d] (default 56), times 4 at 1-h decisions: every "
                    "training validates after as many transitions")


def _tuning_options(ap) -> None:
    ap.add_argument("--tune", action="store_true", help="first run the hyperparameter search of each --algo "
                    "(Optuna) and write its best settings to hyperparams/<algo>.json")
    ap.add_argument("--tune-only", action="store_true", help="with --tune: stop after the searches")
    ap.add_argument("--train-only", action="store_true", help="stop after the trainings (e.g. to train in several "
                    "processes at once; the same command without it evaluates and reports)")
    ap.add_argument("--tune-trials", type=int, default=TuningSettings().trials, help="trials per search")
    ap.add_argument("--tune-days", type=int, default=TuningSettings().days,
                    help="training days per environment of each trial [d]")
    ap.add_argument("--tune-validate-every", type=int, default=TuningSettings().validate_every_d,
                    help="days per environment between a trial's validations (its pruning steps) [d]")
    ap.add_argument("--tune-validation-days", type=int, default=TuningSettings().validation_days,
                    help="length of each of a trial's validation episodes [d]")


def _evaluation_options(ap) -> None:
    ap.add_argument("--eval-days", type=int, default=None, help="evaluation length [d] (default the preset's run)")
    ap.add_argument("--eval-seeds", type=int, default=3, help="evaluation on the study's seeds 0..E-1 (default 3)")
    ap.add_argument("--ood", default="yes", choices=("yes", "no"),
                    help="yes: also evaluate every policy out of distribution, on the built-in influent generator's "
                         "weather (default); no: not")
    ap.add_argument("--startup", default=None, metavar="ARMS",
                    help="deep-RL arms that learn online from day 0 in the ITPI study's runs, e.g. sac_0d,dqn_90d "
                         "(default <algo>_0d,<algo>_90d of each off-policy --algo; 'none' for no start-up runs)")
    ap.add_argument("--startup-seeds", type=int, default=3, help="seeds of the start-up runs (default 3)")
    ap.add_argument("--startup-days", type=int, default=None, help="length of the start-up runs [d] "
                    "(default the preset's run)")
    ap.add_argument("--eval-store", type=Path, default=ITPI_STORE,
                    help=f"store of the evaluation runs (default {shown(ITPI_STORE)}, shared with the ITPI study)")
    ap.add_argument("--throughput", action="store_true",
                    help="only measure each --algo's training speed (its tuned settings, 14 d on 1 and on --n-envs "
                         "environments) and store it as reports/data/rl_training/throughput.json")


@dataclass
class Plan:
    """What a command runs, checked before any work: its searches, trainings and start-up study."""

    tunings: list
    trainings: list
    startup: object
    eval_store: Store


def build_plan(args) -> Plan:
    """Every option checked (ValueError naming it), the searches, trainings and start-up study built."""
    if args.tune_only and not args.tune:
        raise ValueError("--tune-only needs --tune")
    if args.train_only and args.tune_only:
        raise ValueError("--train-only and --tune-only: give one")
    tunings = searches(args) if args.tune else []
    trainings = build_trainings(args)
    if not 1 <= args.eval_seeds <= len(EVALUATION_SEEDS):
        raise ValueError(f"--eval-seeds must be 1..{len(EVALUATION_SEEDS)} (the evaluation seeds, apart from the "
                         f"validation and training episodes' seeds), got {args.eval_seeds}")
    if args.startup_seeds < 1:
        raise ValueError(f"--startup-seeds must be >= 1, got {args.startup_seeds}")
    startup = None if args.tune_only or args.train_only else startup_settings(args)
    if not trainings and startup is None and not tunings:
        raise ValueError("--algo none needs --startup ARMS: there is nothing to run")
    eval_study(args, trainings, Path(args.store))  # the evaluation's settings are checked now too
    ood_study(args, trainings, Path(args.store))
    from controllers.sb3 import sb3_modules
    sb3_modules()
    return Plan(tunings, trainings, startup, Store(args.eval_store))


def default_report_out(plan: Plan, store_dir: Path) -> Path:
    return REPORTS if Path(store_dir) == DEFAULT_STORE else Path(store_dir).parent / "report"


def execute(args, ap, plan: Plan, store: Store) -> list | None:
    """Run the searches, the trainings and the evaluation the stores lack; returns the trainings (None
    after ``--tune-only``)."""
    try:
        written = run_searches(plan.tunings, store.root, not args.no_progress, hyperparams_dir(args)) \
            if plan.tunings else []
        for path in written:
            print(f"tuned settings: {shown(path)}")
        if args.tune_only:
            return None
        trainings = build_trainings(args)  # with the settings the searches wrote
        walls = run_trainings(trainings, store.root, not args.no_progress)
        for label, s in walls.items():
            print(f"trained {label} in {s / 60:.1f} min")
        if args.train_only:
            return None
        ood = ood_study(args, trainings, store.root) if trainings else None
        runs = ((eval_study(args, trainings, store.root).all_runs() if trainings else [])
                + (ood.all_runs() if ood is not None else []) + (plan.startup.all_runs() if plan.startup else []))
        run_all(plan.eval_store, runs, workers=args.workers, progress=not args.no_progress,
                label=f"rl_training evaluation and start-up ({len(set(runs))} runs)")
    except KeyboardInterrupt:
        raise SystemExit(f"\ninterrupted: the searches and trainings resume from what they stored in "
                         f"{shown(store.root)}; run the same command again") from None
    except RunsFailed as exc:
        raise SystemExit(f"{ap.prog}: {exc}") from None
    return trainings


def main(argv=None) -> None:
    ap = parser()
    args = ap.parse_args(argv)
    if args.throughput:
        return throughput(args)
    plan, store, out, _ = prepare(ap, args, build_plan, default_report_out)
    command = command_line(ap, argv)
    trainings = plan.trainings
    if not args.plot_only:
        trainings = execute(args, ap, plan, store)
        if trainings is None:
            return None
    ctx = Context(args, trainings, store.root, command, plan.startup, stored_searches(args, store.root))
    try:
        outputs = report(ctx, Path(out))
    except FileNotFoundError as exc:
        ap.exit(2, f"{ap.prog}: error: {exc}\n")
    for name, path in outputs.items():
        for p in (path if isinstance(path, list) else [path]):
            print(f"{name}: {shown(p)}")
    return None


__all__ = ["main", "build_trainings", "eval_study", "run_trainings", "report", "export_trained", "Context",
           "REFERENCE_ARMS"]
