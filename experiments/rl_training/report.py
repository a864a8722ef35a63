"""The deep-RL report from the store only: the searches, the frozen policies with their statistics and
verdicts, the sanity floor, the learning curves and the start-up in the ITPI paper's frame
(``rl_training.pdf``, its figures, ``table.md``, ``table.json`` and ``table.csv``)."""
from __future__ import annotations

import csv
import json
import shutil
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controllers.deep_rl import CONTINUOUS_BOUNDS_G_M3

from ..core.pages import add_figure_pages, docs_table, save_figure, table_page, text_page
from ..core.paths import shown
from ..core.store import Store
from ..setups.itpi import deep_arm_of, load_study
from ..setups.literature import CROLL_2023, CROLL_2023_TD3_AE_PE_PERCENT
from .analysis import (
    CI_LEVEL,
    EQUIVALENCE_MARGIN_PERCENT,
    SANITY_TOLERANCE_PERCENT,
    as_json,
    frozen_records,
    frozen_table,
    group_label,
    group_of,
    improvement_table,
    reference_rows,
    reward_signal_to_noise,
    sanity_floor,
)
from .episodes import validation_episodes, window_weather
from .figures import learning_curves, performance_profiles, tuning_figure
from .settings import DQN_SETPOINTS_G_M3
from .startup import export_policies, figure_cumulative, startup_table
from .train import POLICY, folder_of, is_done

LITERATURE_TD3_AE_PE = (f"TD3 on the DO of the aerated tanks and the recycles: {CROLL_2023_TD3_AE_PE_PERCENT:+.1f} "
                        f"% of aeration plus pumping energy against the BSM1 default control ({CROLL_2023}); the "
                        "scoreboard's targets page puts our rows' change beside it.")


def write_csv(path: Path, records: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(records[0]))
        w.writeheader()
        w.writerows(records)


def export_trained(trainings, store_root: Path, folder: Path) -> list:
    """Copy each finished training's policy and sidecar to ``<folder>/<label>.pt`` (the same bytes, so
    ``make("sb3", path=...)`` gives the same key wherever it is read from); returns the paths written."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for ts in trainings:
        src = folder_of(ts, store_root) / POLICY
        dst = folder / f"{ts.label().replace('_seed', '_trained_seed')}.pt"
        for a, b in ((src, dst), (Path(f"{src}.json"), Path(f"{dst}.json"))):
            shutil.copyfile(a, b)
        paths.append(dst)
    return paths


HEADER_WRAP = 16  # characters per line of a column header
ROWS_PER_PAGE = 11
"""Table rows per PDF page: more run into the notes under the table."""


def _col_widths(columns, rows) -> list[float]:
    """Column widths (fractions of the page) in proportion to each column's longest text (a header
    counted by its longest line once wrapped at ``HEADER_WRAP``)."""
    need = []
    for j, head in enumerate(columns):
        header = max((len(line) for line in textwrap.fill(str(head), HEADER_WRAP).splitlines()), default=1)
        cells = [len(str(r[j])) for r in rows if j < len(r)]
        need.append(max([header, *cells]) + 2)
    total = float(sum(need))
    return [n / total for n in need]


def _walls(trainings, store_root) -> dict:
    out = {}
    for ts in trainings:
        w = folder_of(ts, store_root) / "wall.json"
        if w.exists():
            out[ts.label()] = json.loads(w.read_text())["wall_s"]
    return out


def _tuning_part(results: list[dict]):
    columns = ["algorithm", "trials (complete / pruned)", "budget per trial", "best validation [EUR/d]",
               "best constant on the validation [g/m3: EUR/d]", "best trial's settings"]
    rows = []
    for r in results:
        t, best = r["tuning"], r["best"]
        budget = (f"{t['days']:.0f} d x {t['n_envs']:.0f} envs, validated every {t['validate_every_d']:.0f} d on "
                  f"{t['validation_seeds']:.0f} x {t['validation_days']:.0f} d")
        params = "" if best is None else ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}"
                                                    for k, v in best["params"].items())
        consts = r.get("constants_EUR_d") or {}
        cheapest = min(consts, key=consts.get) if consts else None
        rows.append([t["algo"].upper(), f"{len(r['trials'])} ({r['complete']} / {r['pruned']})", budget,
                     "" if best is None else f"{best['value_EUR_d']:.1f}",
                     f"{cheapest}: {consts[cheapest]:.1f}" if cheapest else "not run", params])
    return columns, rows


@dataclass
class _Parts:
    """What the report's sections add up to: the docs tables, the PDF pages, the outputs, the set-up page."""

    data_dir: Path
    fig_dir: Path
    sections: list = field(default_factory=list)
    pages: list = field(default_factory=list)
    outputs: dict = field(default_factory=dict)
    setup: list = field(default_factory=list)


def report(ctx, out: Path) -> dict:
    """Write the report of ``ctx`` (``cli.Context``: the trainings, the studies, the searches, the
    command) from the store; returns {name: path}."""
    import matplotlib.pyplot as plt

    trainings, store_root = ctx.trainings, ctx.store_root
    missing = [ts.label() for ts in trainings if not is_done(ts, store_root)]
    if missing:
        raise FileNotFoundError(f"no stored training for {missing}; run without --plot-only first")
    parts = _Parts(out / "data" / "rl_training", out / "figures", setup=[f"Command: {ctx.command}"])
    parts.data_dir.mkdir(parents=True, exist_ok=True)
    if ctx.tuning_results:
        _tuning_section(ctx, parts)
    if ctx.startup is not None:
        _startup_section(ctx, parts)
    multi = [ts for ts in trainings if not ctx.in_itpi_frame(ts)]
    if multi:
        _multi_section(multi, store_root, parts)
    frozen = [ts for ts in trainings if ctx.in_itpi_frame(ts)]
    if frozen:
        _frozen_section(ctx, frozen, parts)
    lo, hi = CONTINUOUS_BOUNDS_G_M3
    grid = DQN_SETPOINTS_G_M3
    parts.setup.append(f"Action space: DQN one of {len(grid)} set-points, {grid[0]:g} to {grid[-1]:g} g O2/m3 every "
                       f"{grid[1] - grid[0]:.1f}; SAC and TD3 a DO set-point in [{lo:g}, {hi:g}] g O2/m3 (their "
                       "policies squash into it), PPO a normalised action in [-1, 1] mapped onto it; or a box over "
                       "the handles a row names.")
    docs_table(out, "rl_training", parts.sections, command=ctx.command)
    pdf_path = out / "rl_training.pdf"
    _write_pdf(pdf_path, parts)
    plt.close("all")
    parts.outputs["report"] = pdf_path
    parts.outputs["table"] = parts.data_dir / ("table.csv" if frozen else "startup.csv")
    return parts.outputs


def _tuning_section(ctx, parts: _Parts) -> None:
    from plant.infrastructure.files import atomic_write_text
    cols, rows = _tuning_part(ctx.tuning_results)
    parts.sections.append(("Hyperparameter searches (Optuna, TPE sampler, median pruner)", cols, rows))
    fig = tuning_figure(ctx.tuning_results)
    parts.outputs["tuning"] = save_figure(fig, parts.fig_dir, "rl_training_tuning")
    atomic_write_text(parts.data_dir / "tuning.json", json.dumps(ctx.tuning_results, indent=1))
    settings_notes = [f"{r[0]}'s best trial: {r[-1]}." for r in rows if r[-1]]  # too long for a table cell
    parts.pages.append(("Hyperparameter searches", cols[:-1], [r[:-1] for r in rows],
                        [*settings_notes,
                         "Each trial trains from a tuning seed (200 + trial) that no final training uses, on training "
                         "episodes, and is validated on the validation episodes (storm, rain and dry weather, seeds "
                         "5000 and up); the study's evaluation seeds are never seen in tuning. Its value is its best "
                         "validation cost; trials worse than the median of the earlier ones at the same validation "
                         "are pruned. Beside it, the cheapest of the constant set-points 0.5-1.5 g/m3 held on the "
                         "same episodes: what a trial must beat.",
                         "The best trial's settings are stored in experiments/rl_training/hyperparams/<algo>.json "
                         "and used by default."], fig))


def _startup_section(ctx, parts: _Parts) -> None:
    startup, data_dir = ctx.startup, parts.data_dir
    sstudy = load_study(startup, Store(ctx.eval_store))
    scols, srows, srecs = startup_table(sstudy, startup)
    write_csv(data_dir / "startup.csv", srecs)
    parts.sections.append((f"Start-up: learning online from day 0 ({startup.days} d, {startup.seeds} seeds, "
                           f"{startup.preset} preset)", scols, srows))
    fig = figure_cumulative(sstudy, startup)
    parts.outputs["startup"] = save_figure(fig, parts.fig_dir, "rl_training_startup")
    parts.outputs["policies"] = export_policies(startup, Store(ctx.eval_store), data_dir / "policies")
    parts.pages.append((f"Start-up in the ITPI paper's frame: learning online from day 0 ({startup.days} d, "
                        f"{startup.seeds} seeds)", scols, srows,
                        ["Each deep arm learns online from its first decision, in the study's own runs (weather, "
                         "seeds, cost, sensors of the ITPI study); with d days of instruction the operator acts "
                         "first and its transitions fill the agent's replay buffer.",
                         f"The policy each run ended with is in {shown(data_dir / 'policies')} (<arm>_seed<k>.pt)."],
                        fig))
    parts.setup.append(f"Start-up arms: {', '.join(a for a in startup.arm_names if deep_arm_of(a))}; seeds "
                       f"0-{startup.seeds - 1}; {startup.days} d of the {startup.preset} preset from day 0.")


def _multi_section(multi: list, store_root: Path, parts: _Parts) -> None:
    folder = parts.data_dir / "multi_policies"
    paths = export_trained(multi, store_root, folder)
    parts.outputs["multi-handle policies"] = paths
    mcols = ["multi-handle policy", "violation weight [EUR per g/m3 d]", "plant (preset)", "training",
             "file (in the folder the note names)"]
    mrows = [[f"{group_label(group_of(ts))}, seed {ts.seed}", f"{ts.violation_weight_EUR_per_g_m3_d:g}",
              ts.preset, f"{ts.decisions * ts.n_envs:,} transitions ({ts.days} d x {ts.n_envs} envs)", p.name]
             for ts, p in zip(multi, paths, strict=True)]
    parts.sections.append(("Multi-handle policies (scored on the BSM1 scoreboard)", mcols, mrows))
    presets = sorted({ts.preset for ts in multi})
    parts.pages.append(("Multi-handle policies: the constrained problem", mcols, mrows,
                        ["Each acts on the DO set-points of tanks 3-5 and the internal recycle Q_a, observing the "
                         "paper's state and the time of day, in the " + ", ".join(presets) + " preset; its reward is "
                         "minus the interval's energy cost and the violation weight times the S_NH and N_tot "
                         "concentrations above their BSM1 limits integrated over the interval (less the same of a "
                         "shadow plant at a constant DO set-point). One weight per training: the weights trace "
                         "energy against violation time. The scoreboard scores them beside the default, ABAC + FF "
                         "on tanks 3-5 and the NMPC on every handle: python -m experiments.bsm1_scoreboard --rows "
                         f"default,abac_ff_3,nmpc_multi_ekf --policies {shown(folder)}.",
                         f"Published: {LITERATURE_TD3_AE_PE}"], None))


def _frozen_section(ctx, trainings: list, parts: _Parts) -> None:
    from plant.infrastructure.files import atomic_write_text
    store_root, data_dir = ctx.store_root, parts.data_dir
    parts.outputs["trained policies"] = export_trained(trainings, store_root, data_dir / "policies")
    out_json = {"command": ctx.command}
    for kind, study_settings in (("in distribution", ctx.eval_study()), ("out of distribution", ctx.ood_study())):
        if study_settings is None:
            continue
        study = load_study(study_settings, Store(ctx.eval_store))
        present = [ts for ts in trainings if ctx.policy_arm(ts) in study]  # out of distribution: no blind rows
        records, constant = frozen_records(study, present, ctx.policy_arm, walls=_walls(present, store_root),
                                           out_of_distribution=kind.startswith("out"))
        refs = reference_rows(study, [a for a in ctx.reference_arms if a in study])
        columns, rows = frozen_table(records, constant, refs)
        sanity = sanity_floor(records, constant, present,
                              lambda ts, study=study: float(study[ctx.policy_arm(ts)]["DO_setpoint"].mean()))
        snr = _signal_to_noise(study, constant, present)
        key = "ood" if kind.startswith("out") else "eval"
        out_json[key] = {**json.loads(as_json(records, constant, sanity)), "signal_to_noise": snr}
        if key == "eval":
            write_csv(data_dir / "table.csv", records)
        title = (f"Frozen policies, {kind} (seeds 0-{study_settings.seeds - 1}, {study_settings.days} d; IQM [95 % CI] "
                 "over training x evaluation seeds)")
        parts.sections.append((title, columns, rows))
        notes = _frozen_notes(ctx, present, study_settings, constant, kind)
        fig = learning_curves(present, store_root, ctx.preset) if key == "eval" else None
        if fig is not None:
            parts.outputs["learning_curves"] = save_figure(fig, parts.fig_dir, "rl_training_learning_curves")
        parts.pages.append((title, columns, rows, notes, fig))
        prof = performance_profiles(records)
        parts.outputs[f"profiles_{key}"] = save_figure(prof, parts.fig_dir, f"rl_training_profiles_{key}")
        pcols, prows = improvement_table(records)
        parts.sections.append((f"Probability of improvement, {kind} (row over column; P [95 % CI])", pcols, prows))
        parts.pages.append((f"Probability of improvement, {kind}", pcols, prows,
                            ["P(X > Y): the probability that a run of X (a training seed on an evaluation seed) "
                             "costs less than a run of Y on the same evaluation seed, ties counted half, with the "
                             "interval of the bootstrap over training and evaluation seeds (rliable's measure)."],
                            prof))
        if sanity:
            _sanity_part(sanity, snr, parts, kind)
    atomic_write_text(data_dir / "table.json", json.dumps(out_json, indent=1))
    hyper = ", ".join(f"{a.upper()}: {src}" for a, src in ctx.hyperparam_sources.items())
    ts = trainings[0]
    parts.setup += [f"Algorithms trained: {_seeds_per_algorithm(trainings)}; observation variants "
                    f"{', '.join(dict.fromkeys(t.observation for t in trainings))}.",
                    f"Hyperparameters: {hyper}.",
                    f"Observation: {', '.join(ts.signals)} over the scales {list(ts.obs_scales)} g/m3 and the "
                    f"variant's additions; reward: minus (the interval's {ts.reward.replace('_', ' and ')}"
                    + (f" less the same episode's under a constant {ts.reward_baseline_g_m3:g} g/m3 (a shadow "
                       "plant)" if ts.reward_baseline_g_m3 is not None else "")
                    + ") over the reward scale."]
    for a in _first_of_each_algorithm(trainings):
        parts.setup.append(f"{a.algo.upper()}: {_budget(a)} per training, reward scale {a.reward_scale_EUR:g} EUR, "
                           f"{a.gradient_steps if a.gradient_steps > 0 else a.n_envs} gradient step(s) every "
                           f"{a.train_every} decision(s) of the environments.")


def _first_of_each_algorithm(trainings) -> list:
    """The first training of each algorithm, in the order the algorithms come."""
    first = {}
    for t in trainings:
        first.setdefault(t.algo, t)
    return list(first.values())


def _budget(ts) -> str:
    """A training's transitions, days per environment and decision interval, from its settings."""
    return (f"{ts.decisions * ts.n_envs:,} transitions ({ts.days} simulated days in each of {ts.n_envs} "
            f"environments, a decision every {ts.decision_interval_min:g} min)")


def _seeds_per_algorithm(trainings) -> str:
    """'SAC seeds 0-1, TD3 seeds 0-4' of the tank-5 trainings (the multi-handle ones counted apart)."""
    out = []
    for algo in dict.fromkeys(t.algo for t in trainings):
        seeds = sorted({t.seed for t in trainings if t.algo == algo and t.handles == ("DO5",)})
        multi = sum(1 for t in trainings if t.algo == algo and t.handles != ("DO5",))
        out.append(f"{algo.upper()} " + (f"seeds {seeds[0]}-{seeds[-1]}" if seeds else "")
                   + (f"{', ' if seeds else ''}{multi} multi-handle training(s)" if multi else ""))
    return ", ".join(out)


def _signal_to_noise(study: dict, constant: dict, trainings: list) -> dict | None:
    """The reward's signal-to-noise ratio between the grid's best constant and its nearest neighbour
    (``reward_signal_to_noise``), per decision of the first training's settings."""
    ts = trainings[0]
    best = constant["grid_best_arm"]
    grid = sorted(constant["grid"], key=lambda a: float(a.split("_")[1]))
    k = grid.index(best)
    near = grid[k + 1] if k + 1 < len(grid) else grid[k - 1]
    base = None if ts.reward_baseline_g_m3 is None else f"fixed_{ts.reward_baseline_g_m3:.2f}"
    if base is not None and base not in study:
        return None
    per = ts.steps_per_decision

    def decisions(arm):
        c = np.asarray(study[arm]["cost_EUR"], float)
        n = c.shape[1] // per * per
        return c[:, :n].reshape(c.shape[0], -1, per).sum(axis=2)

    arms = {a: decisions(a) for a in {best, near} | ({base} if base else set())}
    return reward_signal_to_noise(arms, best, near, base, ts.reward_scale_EUR)


def _frozen_notes(ctx, trainings, study_settings, constant, kind: str) -> list:
    days = study_settings.days
    return [f"Each policy is evaluated frozen (deterministic) {kind}: {study_settings.scenario(0).describe()}, seeds "
            f"0-{study_settings.seeds - 1} over {days} d, which no training or validation episode uses. A row gives "
            f"the interquartile mean over the training seeds of each one's mean over the evaluation seeds, with "
            f"the {CI_LEVEL:.0%} percentile interval of a bootstrap over training and evaluation seeds.",
            f"Best constant: {constant['setpoint_g_m3']:.2f} g/m3 (the parabola's vertex at the cheapest of the "
            f"constants {', '.join(a.split('_')[1] for a in constant['grid'])} g/m3; the savings are against "
            f"{constant['grid_best_arm'].replace('_', ' ')}). Within +-{EQUIVALENCE_MARGIN_PERCENT:g} % a policy is as "
            "good as it; an interval wholly below zero is a failed training (it lost to a constant it could have "
            "learned), not a finding; a non-significant difference is no equivalence."
            + (" The cheapest constant is at the edge of the grid: the best constant may lie beyond it."
               if constant["at_grid_edge"] else ""),
            *[_training_note(a) for a in _first_of_each_algorithm(trainings)]]


def _training_note(ts) -> str:
    """What one training of the row ran: its budget, decisions, reward and validation, from its settings."""
    text = f"Training ({ts.algo.upper()}): {_budget(ts)}, episodes of {ts.episode_days} d"
    if ts.algo != "ppo":
        per = ts.gradient_steps / (ts.train_every * ts.n_envs)
        text += f", {per:.2g} gradient step(s) per transition"
    text += (f"; reward minus the cost over {ts.reward_scale_EUR:g} EUR" + (
        f", less the same episode's cost at a constant {ts.reward_baseline_g_m3:g} g/m3 (a shadow plant)"
        if ts.reward_baseline_g_m3 is not None else ""))
    if ts.validation_seeds:
        seeds = validation_episodes(ts.preset, ts.episode_skip_d, ts.validation_days, ts.validation_seeds)
        weathers = ["+".join(sorted(window_weather(ts.preset, s, ts.episode_skip_d, ts.validation_days)))
                    for s in seeds]
        text += (f"; the policy kept is the best of the validations every {ts.checkpoint_every_d} d on "
                 f"{len(seeds)} episode(s) of {ts.validation_days} d (seeds {', '.join(map(str, seeds))}: "
                 f"{'; '.join(weathers)} weather), no training or evaluation episode.")
    else:
        text += "; the last policy is kept (no validation)."
    return text


def _sanity_part(sanity: list, snr: dict | None, parts: _Parts, kind: str) -> None:
    scols = ["blind row", "constants learned [g/m3]", "best constant [g/m3]", "cost over the best constant [%]",
             "cost over the best constant [EUR/d]", "passed"]
    srows = [[s["row"], ", ".join(f"{x:.2f}" for x in s["learned_setpoints_g_m3"]), f"{s['best_constant_g_m3']:.2f}",
              ", ".join(f"{g:+.3f}" for g in s["gap_percent"]),
              ", ".join(f"{g:+.1f}" for g in s["gap_EUR_d"]) if s["gap_EUR_d"] else "",
              "yes" if s["passed"] else "no"] for s in sanity]
    passed = all(s["passed"] for s in sanity)
    gate = (f"The gate is passed: every blind policy is within {SANITY_TOLERANCE_PERCENT:g} % of the best constant."
            if passed else
            f"The gate is not passed: the protocol has not shown that it can find a constant (a blind policy costs "
            f"more than {SANITY_TOLERANCE_PERCENT:g} % above the best constant), so the verdicts of the other rows "
            "say what the trainings found, not what the algorithms can do.")
    if snr is not None:
        gate += (f" The reward's signal between the best constant ({snr['best_arm'].split('_')[1]} g/m3) and its "
                 f"neighbour ({snr['neighbour_arm'].split('_')[1]} g/m3) is {snr['signal_per_decision']:.3g} per "
                 f"decision against a noise (standard deviation) of {snr['noise_per_decision']:.3g}: a ratio of "
                 f"{snr['ratio']:.3g}.")
    parts.sections.append((f"Sanity floor, {kind}: a blind policy must find the best constant", scols, srows))
    parts.pages.append((f"Sanity floor, {kind}: the blind observation", scols, srows,
                        ["A blind policy observes a constant, so the best it can learn is a constant set-point; it "
                         f"passes where each training seed costs at most {SANITY_TOLERANCE_PERCENT:g} % more than "
                         "the grid's best constant on the same evaluation seeds.", gate], None))


def _write_pdf(pdf_path: Path, parts: _Parts) -> None:
    from matplotlib.backends.backend_pdf import PdfPages
    with PdfPages(pdf_path) as pdf:
        text_page(pdf, "Deep RL beside ITPI", [("Set-up", parts.setup)])
        for title, columns, rows, page_notes, fig in parts.pages:
            for k in range(0, max(len(rows), 1), ROWS_PER_PAGE):  # long tables over several pages
                chunk = rows[k:k + ROWS_PER_PAGE]
                table_page(pdf, title if k == 0 else f"{title} (continued)",
                           [textwrap.fill(c, HEADER_WRAP) for c in columns], chunk,
                           notes=page_notes if k + ROWS_PER_PAGE >= len(rows) else (),
                           fontsize=5.6 if len(columns) > 9 else 6.5 if len(columns) > 6 else 8.0,
                           col_widths=_col_widths(columns, rows))
            if fig is not None:
                add_figure_pages(pdf, [fig])


__all__ = ["report", "export_trained", "write_csv"]
