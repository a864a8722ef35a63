"""``python -m experiments.rl_training``: train, evaluate frozen on the study's seeds, report.

    python -m experiments.rl_training --algo sac,dqn --days 730 --seeds 3

Every option is checked before any work. The trainings run one after another, each on ``--n-envs``
environment processes (both cores by default), with one progress bar and an ETA; each stores
checkpoints, so the same command after an interruption goes on from the last one. The evaluation runs
the frozen policies as arms of the preset's ITPI study (``--eval-days`` of its seeds 0..E-1, beside the
operator and the constant 1.20 g/m3) through the study runner and its store. The report
(``rl_training.pdf``, its figures and ``table.csv``/``table.md``) is written from the store only.
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from controllers.registry import parse_settings, spec
from plant.influent import STEPS_PER_DAY

from ..core.cli import add_store_options, check_writable, command_line, split_names
from ..core.errors import RunsFailed
from ..core.pages import add_figure_pages, docs_table, save_figure, table_page, text_page
from ..core.parallel import run_all
from ..core.paths import DATA, ITPI_STORE, REPORTS, shown
from ..core.progress import Progress
from ..core.store import Store, StoreError
from ..setups.itpi import arm_specs, deep_arm_of, load_study
from ..setups.presets import PRESETS, preset
from .settings import TRAINING_ALGORITHMS, TrainingSettings
from .startup import check_arms, export_policies, figure_cumulative, startup_study, startup_table
from .train import CURVE, POLICY, folder_of, is_done, train

DEFAULT_STORE = DATA / "rl_training" / "store"
REFERENCE_ARMS = ("operator", "fixed_1.20")


def build_trainings(args) -> list[TrainingSettings]:
    if args.algo == "none":
        return []
    algos = split_names(args.algo)
    unknown = [a for a in algos if a not in TRAINING_ALGORITHMS]
    if unknown or not algos:
        raise ValueError(f"--algo: unknown algorithm(s) {unknown or [args.algo]}; expected names from "
                         f"{', '.join(TRAINING_ALGORITHMS)}, comma-separated")
    if args.seeds < 1:
        raise ValueError(f"--seeds must be an integer >= 1, got {args.seeds}")
    study = preset(args.preset)
    agent = study.agent_settings()
    base = TrainingSettings(preset=args.preset, days=args.days, n_envs=args.n_envs,
                            episode_days=args.episode_days or min(args.days, study.days),
                            signals=agent.signals if agent is not None else TrainingSettings().signals)
    changes = parse_settings(args.set)
    fields = {f.name for f in dataclasses.fields(TrainingSettings)} - {"algo", "seed", "preset", "days", "n_envs"}
    bad = sorted(set(changes) - fields)
    if bad:
        raise ValueError(f"--set: unknown setting(s) {bad}; valid: {', '.join(sorted(fields))}")
    if base.episode_days > study.days:
        raise ValueError(f"--episode-days {base.episode_days} is longer than the preset's run ({study.days} d)")
    out = []
    for algo in algos:
        for seed in range(args.seeds):
            try:
                out.append(dataclasses.replace(base, algo=algo, seed=seed, **changes))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"--set: {exc}") from None
    return out


def eval_study(args, trainings, store_root: Path):
    """The ITPI-family study that evaluates the frozen policies: the preset over ``--eval-days``, seeds
    0..E-1, the reference arms and one arm per trained policy (``user_<algo>_seed<k>``)."""
    base = preset(args.preset)
    user = tuple((ts.label(), spec("sb3", path=str(folder_of(ts, store_root) / POLICY)))
                 for ts in trainings if is_done(ts, store_root))
    return dataclasses.replace(base, days=args.eval_days or base.days, seeds=args.eval_seeds,
                               arms=arm_specs(REFERENCE_ARMS, base.agent_settings(), user=user))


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
    return startup_study(args.preset, arms, args.startup_seeds, args.startup_days) if arms else None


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
            bar.report(0, offset + seen["n"])

        train(ts, store_root, on_step=on_step)
        walls[ts.label()] = time.perf_counter() - started
        offset += ts.decisions * ts.n_envs
        meta = folder_of(ts, store_root) / "wall.json"
        meta.write_text(json.dumps({"wall_s": walls[ts.label()], "n_envs": ts.n_envs}))
    bar.close()
    return walls


def _daily(cost: np.ndarray) -> np.ndarray:
    n = cost.shape[-1] // STEPS_PER_DAY
    return cost[..., :n * STEPS_PER_DAY].reshape(*cost.shape[:-1], n, STEPS_PER_DAY).sum(axis=-1)


def _frozen_part(args, trainings, store_root: Path):
    """(columns, rows, records, notes) of the frozen policies evaluated on the study's seeds."""
    study_settings = eval_study(args, trainings, store_root)
    study = load_study(study_settings, Store(args.eval_store))
    days = study_settings.days
    ref = {arm: study[arm]["cost_EUR"].sum(axis=-1) for arm in REFERENCE_ARMS}  # per eval seed [EUR]
    rows, records = [], []
    for algo in dict.fromkeys(ts.algo for ts in trainings):
        mine = [ts for ts in trainings if ts.algo == algo]
        totals = np.array([study[f"user_{ts.label()}"]["cost_EUR"].sum(axis=-1) for ts in mine])  # (train, eval)
        saving = 100 * (ref["operator"][None, :] - totals) / ref["operator"][None, :]
        vs_fixed = 100 * (ref["fixed_1.20"][None, :] - totals) / ref["fixed_1.20"][None, :]
        per_policy = saving.mean(axis=1)
        walls = []
        for ts in mine:
            w = folder_of(ts, store_root) / "wall.json"
            walls.append(json.loads(w.read_text())["wall_s"] if w.exists() else float("nan"))
        summaries = [e for ts in mine for e in study[f"user_{ts.label()}"]["summary"]]
        eqi = float(np.mean([e["EQI_kgPU_d"] for e in summaries]))
        nh4 = float(np.mean([e["violations_percent"]["S_NH"] for e in summaries]))
        rec = {"algo": algo, "policies": len(mine), "eval_seeds": int(totals.shape[1]),
               "total_cost_kEUR": float(totals.mean() / 1e3), "saving_vs_operator_percent": float(per_policy.mean()),
               "saving_sd_percent": float(per_policy.std(ddof=1)) if len(mine) > 1 else float("nan"),
               "saving_vs_fixed_1.20_percent": float(vs_fixed.mean()),
               "training_wall_min": float(np.nanmean(walls) / 60), "training_days": mine[0].days,
               "n_envs": mine[0].n_envs, "EQI_kgPU_d": eqi, "S_NH_violation_percent": nh4}
        records.append(rec)
        rows.append([algo.upper(), f"{rec['total_cost_kEUR']:.2f}",
                     f"{rec['saving_vs_operator_percent']:+.2f}"
                     + (f" ± {rec['saving_sd_percent']:.2f}" if len(mine) > 1 else " (1 seed)"),
                     f"{rec['saving_vs_fixed_1.20_percent']:+.2f}", f"{eqi:.0f}", f"{nh4:.1f}",
                     f"{rec['training_wall_min']:.1f}"])
    for arm in REFERENCE_ARMS:
        summ = study[arm]["summary"]
        rows.append([arm.replace("_", " "), f"{ref[arm].mean() / 1e3:.2f}",
                     f"{100 * (ref['operator'] - ref[arm]).mean() / ref['operator'].mean():+.2f}", "",
                     f"{np.mean([e['EQI_kgPU_d'] for e in summ]):.0f}",
                     f"{np.mean([e['violations_percent']['S_NH'] for e in summ]):.1f}", ""])
    columns = ["policy (frozen)", f"{days}-d cost [kEUR]", "saving vs operator [%]", "vs fixed 1.20 [%]",
               "EQI [kg PU/d]", "S_NH viol. [% time]", "training wall [min]"]
    notes = [f"Each trained policy is evaluated frozen (deterministic) on the {args.preset} preset's study seeds "
             f"0-{study_settings.seeds - 1} over {days} d, which no training episode uses; the saving is the mean "
             "over the evaluation seeds, ± its sd over the training seeds.",
             f"Training: {trainings[0].days} simulated days in each of {trainings[0].n_envs} environments, "
             f"episodes of {trainings[0].episode_days} d of the {args.preset} preset, reward minus the interval's "
             "cost in the preset's cost form."]
    return columns, rows, records, notes, days


def _learning_curves(args, trainings, store_root: Path):
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(9, 4.8))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, algo in enumerate(dict.fromkeys(ts.algo for ts in trainings)):
        for j, ts in enumerate(t for t in trainings if t.algo == algo):
            with np.load(folder_of(ts, store_root) / CURVE) as z:
                daily = _daily(z["cost_EUR"]).mean(axis=0)  # mean over the environments [EUR/d]
            k = min(7, daily.size)
            smooth = np.convolve(daily, np.ones(k) / k, mode="valid")
            ax.plot(np.arange(smooth.size) + k, smooth, marker="." if smooth.size < 20 else None,
                    color=colors[i % len(colors)], lw=1, label=algo.upper() if j == 0 else None)
    ax.set_xlabel("training day (per environment) [d]")
    ax.set_ylabel("operation cost, mean of the last 7 days [EUR/d]")
    ax.set_title(f"Learning curves in the {args.preset} preset's environment (one line per training seed)")
    ax.legend()
    fig.tight_layout()
    return fig


def _write_csv(path: Path, records: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(records[0]))
        w.writeheader()
        w.writerows(records)


def export_trained(trainings, store_root: Path, folder: Path) -> list:
    """Copy each finished training's policy and sidecar to ``<folder>/<algo>_trained_seed<k>.pt`` (the
    same bytes, so ``make("sb3", path=...)`` gives the same key wherever it is read from); returns the
    paths written."""
    import shutil

    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for ts in trainings:
        src = folder_of(ts, store_root) / POLICY
        dst = folder / f"{ts.algo}_trained_seed{ts.seed}.pt"
        for a, b in ((src, dst), (Path(f"{src}.json"), Path(f"{dst}.json"))):
            shutil.copyfile(a, b)
        paths.append(dst)
    return paths


def report(args, trainings, store_root: Path, out: Path, command: str) -> dict:
    """The PDF, its figures and tables from the store: the start-up part (where ``--startup`` names
    arms) and the trained policies' part (where ``--algo`` trains any)."""
    import matplotlib.pyplot as plt
    from matplotlib.backends.backend_pdf import PdfPages

    from plant.files import atomic_write_text
    missing = [ts.label() for ts in trainings if not is_done(ts, store_root)]
    if missing:
        raise FileNotFoundError(f"no stored training for {missing}; run without --plot-only first")
    data_dir, fig_dir = out / "data" / "rl_training", out / "figures"
    data_dir.mkdir(parents=True, exist_ok=True)
    sections, pages, figs, outputs, notes, setup = [], [], [], {}, [], [f"Command: {command}"]
    startup = startup_settings(args)
    if startup is not None:
        sstudy = load_study(startup, Store(args.eval_store))
        scols, srows, srecs = startup_table(sstudy, startup)
        _write_csv(data_dir / "startup.csv", srecs)
        sections.append((f"Start-up: learning online from day 0 ({startup.days} d, {startup.seeds} seeds, "
                         f"{startup.preset} preset)", scols, srows))
        fig = figure_cumulative(sstudy, startup)
        outputs["startup"] = save_figure(fig, fig_dir, "rl_training_startup")
        outputs["policies"] = export_policies(startup, Store(args.eval_store), data_dir / "policies")
        pages.append((f"Start-up in the ITPI paper's frame: learning online from day 0 ({startup.days} d, "
                      f"{startup.seeds} seeds)", scols, srows,
                      ["Each deep arm learns online from its first decision, in the study's own runs (weather, "
                       "seeds, cost, sensors of the ITPI study); with d days of instruction the operator acts first "
                       "and its transitions fill the agent's replay buffer.",
                       "Saving vs ITPI 0 d: against the ITPI agent without instruction on the same seeds (EUR over "
                       "the run, mean ± sd over the seeds).",
                       f"The policy each run ended with is in {shown(data_dir / 'policies')} (<arm>_seed<k>.pt): "
                       "make('sb3', path=...) scores it frozen in the comparison or the scoreboard."], fig))
        setup.append(f"Start-up arms: {', '.join(a for a in startup.arm_names if deep_arm_of(a))}; seeds "
                     f"0-{startup.seeds - 1}; {startup.days} d of the {startup.preset} preset from day 0.")
    if trainings:
        columns, rows, records, notes, days = _frozen_part(args, trainings, store_root)
        outputs["trained policies"] = export_trained(trainings, store_root, data_dir / "policies")
        _write_csv(data_dir / "table.csv", records)
        atomic_write_text(data_dir / "table.json", json.dumps({"command": command, "rows": records}, indent=1))
        sections.append(("Frozen policies, evaluated on the study's seeds", columns, rows))
        fig = _learning_curves(args, trainings, store_root)
        outputs["learning_curves"] = save_figure(fig, fig_dir, "rl_training_learning_curves")
        pages.append((f"Frozen policies on the study's seeds ({days} d)", columns, rows,
                      [*notes, f"Each trained policy is in {shown(data_dir / 'policies')} "
                               "(<algo>_trained_seed<k>.pt) for the comparison and the scoreboard."], fig))
        setup += [f"Algorithms trained: {', '.join(dict.fromkeys(ts.algo.upper() for ts in trainings))}, "
                  f"{args.seeds} training seed(s) each.",
                  f"Observation: {', '.join(trainings[0].signals)} over the scales {list(trainings[0].obs_scales)} "
                  f"g/m3; reward: minus the interval's cost over {trainings[0].reward_scale_EUR:g} EUR.", *notes]
    setup.append("Action space: DQN one of the ITPI set-points 1.20/1.50/1.85 g O2/m3; SAC, TD3, PPO a DO set-point "
                 "in [0.5, 3] g O2/m3 (controllers.deep_rl).")
    docs_table(out, "rl_training", sections, command=command)
    pdf_path = out / "rl_training.pdf"
    with PdfPages(pdf_path) as pdf:
        text_page(pdf, "Deep RL beside ITPI", [("Set-up", setup)])
        for title, columns, rows, page_notes, fig in pages:
            table_page(pdf, title, columns, rows, notes=page_notes, first_col_width=0.2)
            add_figure_pages(pdf, [fig])
            figs.append(fig)
    for f in figs:
        plt.close(f)
    outputs["report"] = pdf_path
    outputs["table"] = data_dir / ("table.csv" if trainings else "startup.csv")
    return outputs


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.rl_training",
                                 description="Train Stable-Baselines3 agents in a preset's environment, evaluate "
                                             "them frozen on the study's seeds, and report.")
    ap.add_argument("--algo", default="sac", help=f"comma-separated, from {', '.join(TRAINING_ALGORITHMS)} "
                    "('none': no training, only the --startup arms)")
    ap.add_argument("--seeds", type=int, default=1, help="training seeds 0..N-1 per algorithm")
    ap.add_argument("--days", type=int, default=730, help="simulated days of training per environment [d]")
    ap.add_argument("--n-envs", type=int, default=2, help="environments, each in its own process (default 2)")
    ap.add_argument("--episode-days", type=int, default=None, help="episode length [d] (default: the preset's run)")
    ap.add_argument("--preset", default="paper", choices=list(PRESETS))
    ap.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                    help="training settings, e.g. learning_rate=0.001 net_arch=[32,32]")
    ap.add_argument("--eval-days", type=int, default=None, help="evaluation length [d] (default the preset's run)")
    ap.add_argument("--eval-seeds", type=int, default=3, help="evaluation on the study's seeds 0..E-1")
    ap.add_argument("--startup", default=None, metavar="ARMS",
                    help="deep-RL arms that learn online from day 0 in the ITPI study's runs, e.g. sac_0d,dqn_90d "
                         "(default <algo>_0d,<algo>_90d of each off-policy --algo; 'none' for no start-up runs)")
    ap.add_argument("--startup-seeds", type=int, default=3, help="seeds of the start-up runs (default 3)")
    ap.add_argument("--startup-days", type=int, default=None, help="length of the start-up runs [d] "
                    "(default the preset's run)")
    ap.add_argument("--eval-store", type=Path, default=ITPI_STORE,
                    help=f"store of the evaluation runs (default {shown(ITPI_STORE)}, shared with the ITPI study)")
    add_store_options(ap, DEFAULT_STORE)
    args = ap.parse_args(argv)
    try:
        trainings = build_trainings(args)
        if args.eval_seeds < 1:
            raise ValueError(f"--eval-seeds must be >= 1, got {args.eval_seeds}")
        if args.startup_seeds < 1:
            raise ValueError(f"--startup-seeds must be >= 1, got {args.startup_seeds}")
        startup = startup_settings(args)
        if not trainings and startup is None:
            raise ValueError("--algo none needs --startup ARMS: there is nothing to run")
        eval_study(args, trainings, Path(args.store))  # the evaluation's settings are checked now too
        from controllers.deep_rl import sb3_modules
        sb3_modules()
        out = args.out or (REPORTS if args.store == DEFAULT_STORE else Path(args.store).parent / "report")
        check_writable(out)
        store = Store(args.store)
        eval_store = Store(args.eval_store)
    except (ValueError, TypeError, ImportError, StoreError) as exc:
        ap.error(str(exc))
    command = command_line(ap, argv)
    if not args.plot_only:
        try:
            walls = run_trainings(trainings, store.root, not args.no_progress)
            for label, s in walls.items():
                print(f"trained {label} in {s / 60:.1f} min")
            runs = ((eval_study(args, trainings, store.root).all_runs() if trainings else [])
                    + (startup.all_runs() if startup else []))
            run_all(eval_store, runs, workers=args.workers, progress=not args.no_progress,
                    label=f"rl_training evaluation and start-up ({len(set(runs))} runs)")
        except KeyboardInterrupt:
            raise SystemExit(f"\ninterrupted: the trainings resume from their checkpoints in {shown(store.root)}; "
                             "run the same command again") from None
        except RunsFailed as exc:
            raise SystemExit(f"{ap.prog}: {exc}") from None
    try:
        outputs = report(args, trainings, store.root, Path(out), command)
    except FileNotFoundError as exc:
        ap.exit(2, f"{ap.prog}: error: {exc}\n")
    for name, path in outputs.items():
        for p in (path if isinstance(path, list) else [path]):
            print(f"{name}: {shown(p)}")


__all__ = ["main", "build_trainings", "eval_study", "run_trainings", "report"]
