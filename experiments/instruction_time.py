"""The ITPI study: instruction times 0/30/90/180/270/365 days and the operator, two simulated years.

    python -m experiments.instruction_time [--days 730] [--seeds 5] [--workers N] [--cost consistent|authors]

``run()`` simulates every (setting, seed) not yet cached, in parallel on the available cores,
with one progress bar (ETA) over all of them. Each run is cached as
``reports/data/instruction_time/<cost form>/seed<S>_<setting>.npz`` when it finishes, so an
interrupted study resumes and loses at most the runs in progress (about one minute each); a
corrupted or mismatching cache file is recomputed, never trusted. ``plot()`` reads only the cache
and writes the four figures (PNG and PDF) under ``reports/figures/``, the table
``reports/data/instruction_time/<cost form>/table.csv`` and the report
``reports/instruction_time.pdf`` (``instruction_time_authors.pdf`` for the authors' cost form).

Settings: ``itpi_<d>d`` (the agent with d days of instruction), ``operator``, and beyond the paper
``fixed_<set-point>`` (a constant DO set-point in tank 5).
"""
from __future__ import annotations

import argparse
import json
import zipfile
from pathlib import Path

import numpy as np


ROOT = Path(__file__).resolve().parents[1]
CACHE_DIR = ROOT / "reports" / "data" / "instruction_time"
INSTRUCTION_DAYS = (0, 30, 90, 180, 270, 365)
PAPER_SETTINGS = tuple(f"itpi_{d}d" for d in INSTRUCTION_DAYS) + ("operator",)
# beyond the paper: constant set-points, to see what the agents' choices are worth
BASELINES = ("fixed_1.20", "fixed_1.85")
SETTINGS = PAPER_SETTINGS + BASELINES
COST_FORMS = ("consistent", "authors")
CACHE_VERSION = 1
STEPS_PER_DAY = 96


def validate(days: int, instruction_days=INSTRUCTION_DAYS, seeds=5) -> None:
    if not (isinstance(days, int) and days >= 1):
        raise ValueError(f"instruction_time: days must be an integer >= 1, got {days!r}")
    if not (isinstance(seeds, int) and seeds >= 1):
        raise ValueError(f"instruction_time: seeds must be an integer >= 1, got {seeds!r}")
    for d in instruction_days:
        if d < 0:
            raise ValueError(f"instruction_time: instruction time {d} d is negative")
        if d > days:
            raise ValueError(f"instruction_time: instruction time {d} d is longer than the run ({days} d)")


def make_controller(setting: str):
    """The controller of a setting: 'operator', 'itpi_<days>d' or 'fixed_<DO set-point>'."""
    from controllers.base import FixedOperation
    from controllers.itpi import ITPIAgent, ITPISettings
    from controllers.operator import Operator
    from plant.system import DEFAULT_CLOSED_LOOP
    try:
        if setting == "operator":
            return Operator()
        if setting.startswith("itpi_") and setting.endswith("d"):
            return ITPIAgent(ITPISettings(instruction_time_d=float(setting[5:-1])))
        if setting.startswith("fixed_"):
            sp = float(setting[6:])
            return FixedOperation(DEFAULT_CLOSED_LOOP.with_do_setpoint(sp), name=f"fixed DO {sp:.2f} g/m3")
    except ValueError:
        pass
    raise ValueError(f"instruction_time: unknown setting {setting!r}; expected one of {SETTINGS} "
                     "or itpi_<days>d / fixed_<set-point>")


def validate_cost_form(cost_form: str) -> None:
    if cost_form not in COST_FORMS:
        raise ValueError(f"instruction_time: cost form {cost_form!r} unknown; expected one of {COST_FORMS}")


def cache_path(cache_dir: Path, setting: str, seed: int, cost_form: str = "consistent") -> Path:
    return Path(cache_dir) / cost_form / f"seed{seed}_{setting}.npz"


def _run_meta(setting, seed, days, cost_form):
    return {"version": CACHE_VERSION, "setting": setting, "seed": seed, "days": days,
            "cost_form": cost_form}


def load_run(path: Path, setting: str, seed: int, days: int, cost_form: str = "consistent") -> dict | None:
    """The cached run, or None if missing, unreadable or made with other settings."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            if any(meta.get(k) != v for k, v in _run_meta(setting, seed, days, cost_form).items()):
                return None
            data = {k: z[k] for k in z.files if k != "meta"}
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile):
        return None
    n = days * STEPS_PER_DAY
    if data.get("cost_EUR") is None or data["cost_EUR"].shape != (n,) or not np.all(np.isfinite(data["cost_EUR"])):
        return None
    data["meta"] = meta
    return data


def run_one(setting: str, seed: int, days: int, cache_dir: Path = CACHE_DIR, cost_form: str = "consistent",
            progress_queue=None) -> Path:
    """Simulate one setting for one seed and cache it; returns the cache path.

    With ``progress_queue``, puts ((setting, seed), steps done) every 10 simulated days.
    """
    from plant.components import reactor_index
    from plant.cost import CostParameters, StepCost
    from plant.simulate import evaluate, simulate
    from plant.steady_state import steady_state
    from plant.system import DEFAULT_CLOSED_LOOP, Simulator
    from plant.weather import weather_influent

    sim = Simulator()
    influent = weather_influent(days, seed=seed)
    x0 = steady_state(sim, DEFAULT_CLOSED_LOOP.with_do_setpoint(1.2), influent.data[:96 * 7].mean(axis=0))
    step_cost = StepCost(CostParameters() if cost_form == "consistent" else CostParameters.authors(), record=True)

    def summary(*args):
        out = step_cost(*args)
        if progress_queue is not None and len(step_cost) % (10 * STEPS_PER_DAY) == 0:
            progress_queue.put(((setting, seed), len(step_cost)))
        return out

    res = simulate(sim, make_controller(setting), influent, x0, step_summary=summary, seed=seed)
    c = step_cost.recorded()
    ev = evaluate(sim, res, res.t_d[0], res.t_d[-1])
    path = cache_path(cache_dir, setting, seed, cost_form)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = dict(_run_meta(setting, seed, days, cost_form),
                summary={"EQI_kgPU_d": ev["EQI_kgPU_d"], "OCI": ev["OCI"],
                         "violations_percent": {k: v["percent_of_time"] for k, v in ev["violations"].items()}})
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(
        tmp, meta=np.array(json.dumps(meta)), cost_EUR=c[:, 3], energy_EUR=c[:, 0],
        sludge_EUR=c[:, 1], fines_EUR=c[:, 2], DO_setpoint=res.operations[:-1, 10],
        S_NH5=res.states[:-1, reactor_index(5, "S_NH")], S_O5=res.states[:-1, reactor_index(5, "S_O")],
        weather=np.array([{"dry": 0, "rain": 1, "storm": 2}[w] for w in res.weather[:-1]], dtype=np.int8))
    tmp.replace(path)
    return path


def run(days: int = 730, seeds: int = 5, settings=SETTINGS, cache_dir: Path = CACHE_DIR,
        workers: int | None = None, progress: bool = True, cost_form: str = "consistent") -> dict:
    """Run every (setting, seed) not yet cached; returns {(setting, seed): cache path}."""
    from .parallel import run_jobs
    validate(days, [int(s[5:-1]) for s in settings if s.startswith("itpi_")], seeds)
    validate_cost_form(cost_form)
    for s in settings:
        make_controller(s)  # rejects unknown settings before any work starts
    jobs = [(s, seed) for seed in range(seeds) for s in settings]
    done = {j: cache_path(cache_dir, *j, cost_form) for j in jobs
            if load_run(cache_path(cache_dir, *j, cost_form), j[0], j[1], days, cost_form)}
    todo = [j for j in jobs if j not in done]

    done.update(run_jobs(_RunOne(days, cache_dir, cost_form), todo, {j: days * STEPS_PER_DAY for j in todo},
                         workers=workers, label=f"instruction_time: {len(todo)} runs ({len(done)} cached)",
                         progress=progress))
    return done


class _RunOne:
    """run_one with the study's fixed arguments, picklable for the worker processes."""

    def __init__(self, days, cache_dir, cost_form):
        self.days, self.cache_dir, self.cost_form = days, cache_dir, cost_form

    def __call__(self, setting, seed, progress_queue=None):
        return run_one(setting, seed, self.days, self.cache_dir, self.cost_form, progress_queue)


# ----------------------------------------------------------------------------- analysis

FIG_DIR = ROOT / "reports" / "figures"
YEAR_D = 365


def windows_d(days: int) -> tuple:
    """The three windows of the moving-average figure: first half, around the middle, the end [d]."""
    h, w = days / 2, days / 24
    return ((0, round(h), "first year"), (round(h - w), round(h + w), "around one year"),
            (round(days - 2 * w), days, "near two years"))


def instruction_days_of(setting: str) -> float | None:
    return float(setting[5:-1]) if setting.startswith("itpi_") else None


def label_of(setting: str) -> str:
    if setting == "operator":
        return "operator"
    if setting.startswith("fixed_"):
        return f"fixed DO {setting[6:]}"
    d = instruction_days_of(setting)
    return "no instruction" if d == 0 else f"{d:g} d instruction"


def available_seeds(days: int, settings=SETTINGS, cache_dir: Path = CACHE_DIR,
                    cost_form: str = "consistent") -> list[int]:
    """Seeds 0, 1, ... for which every setting has a valid cached run (stops at the first gap)."""
    seeds = []
    while all(load_run(cache_path(cache_dir, s, len(seeds), cost_form), s, len(seeds), days, cost_form)
              is not None for s in settings):
        seeds.append(len(seeds))
    return seeds


def load_study(days: int, seeds, settings=SETTINGS, cache_dir: Path = CACHE_DIR,
               cost_form: str = "consistent") -> dict:
    """{setting: {field: array (n_seeds, ...), 'summary': [per-seed summary]}} from the cache."""
    study = {}
    for s in settings:
        runs = []
        for seed in seeds:
            r = load_run(cache_path(cache_dir, s, seed, cost_form), s, seed, days, cost_form)
            if r is None:
                raise FileNotFoundError(
                    f"instruction_time: no valid cached run for setting {s!r}, seed {seed}, {days} d, "
                    f"cost {cost_form!r} in {cache_dir}; make it with "
                    f"python -m experiments.instruction_time --days {days} --seeds {max(seeds) + 1}")
            runs.append(r)
        study[s] = {k: np.stack([r[k] for r in runs]) for k in runs[0] if k != "meta"}
        study[s]["summary"] = [r["meta"]["summary"] for r in runs]
    return study


def daily(x: np.ndarray) -> np.ndarray:
    """Per-step values (..., days*96) summed per day (..., days)."""
    return x.reshape(*x.shape[:-1], -1, STEPS_PER_DAY).sum(axis=-1)


def yearly_moving_average(daily_cost: np.ndarray) -> np.ndarray:
    """Mean daily cost over the last 365 days (fewer at the start), EUR/d, at the end of each day."""
    c = np.cumsum(daily_cost, axis=-1)
    n = daily_cost.shape[-1]
    k = np.arange(n)
    start = k - YEAR_D
    prev = np.where(start >= 0, np.take(c, np.maximum(start, 0), axis=-1), 0.0)
    return (c - prev) / np.minimum(k + 1, YEAR_D)


def saving_vs_operator(study: dict, setting: str) -> np.ndarray:
    """Cumulative cost saved against the operator [EUR] at the end of each day, per seed."""
    return np.cumsum(daily(study["operator"]["cost_EUR"]) - daily(study[setting]["cost_EUR"]), axis=-1)


def _mean_sd(x) -> tuple[float, float]:
    x = np.asarray(x, float)
    return float(x.mean()), float(x.std(ddof=1)) if x.size > 1 else 0.0


def summary_table(study: dict) -> list[dict]:
    """Per setting: two-year totals and quality, each as (mean, sd) over seeds."""
    op_total = study["operator"]["cost_EUR"].sum(axis=-1)
    rows = []
    for s, d in study.items():
        total = d["cost_EUR"].sum(axis=-1)
        half = d["cost_EUR"].shape[-1] // 2
        op_y2 = study["operator"]["cost_EUR"][:, half:].sum(axis=-1)
        rows.append({
            "setting": s, "label": label_of(s), "n_seeds": int(total.size),
            "total_cost_kEUR": _mean_sd(total / 1e3),
            "saving_kEUR": _mean_sd((op_total - total) / 1e3),
            "saving_percent": _mean_sd(100 * (op_total - total) / op_total),
            "saving_year2_kEUR": _mean_sd((op_y2 - d["cost_EUR"][:, half:].sum(axis=-1)) / 1e3),
            "energy_kEUR": _mean_sd(d["energy_EUR"].sum(axis=-1) / 1e3),
            "sludge_kEUR": _mean_sd(d["sludge_EUR"].sum(axis=-1) / 1e3),
            "fines_kEUR": _mean_sd(d["fines_EUR"].sum(axis=-1) / 1e3),
            "EQI_kgPU_d": _mean_sd([m["EQI_kgPU_d"] for m in d["summary"]]),
            "S_NH_violation_percent": _mean_sd([m["violations_percent"]["S_NH"] for m in d["summary"]]),
            "N_tot_violation_percent": _mean_sd([m["violations_percent"]["N_tot"] for m in d["summary"]]),
            "mean_DO_setpoint_g_m3": _mean_sd(d["DO_setpoint"].mean(axis=-1)),
        })
    return rows


TABLE_FIELDS = ("total_cost_kEUR", "saving_kEUR", "saving_percent", "saving_year2_kEUR", "energy_kEUR",
                "sludge_kEUR", "fines_kEUR", "EQI_kgPU_d", "S_NH_violation_percent",
                "N_tot_violation_percent", "mean_DO_setpoint_g_m3")


def write_table_csv(rows: list[dict], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    head = ["setting", "n_seeds"] + [f"{f}_{m}" for f in TABLE_FIELDS for m in ("mean", "sd")]
    lines = [",".join(head)]
    for r in rows:
        vals = [r["setting"], str(r["n_seeds"])] + [f"{v:.6g}" for f in TABLE_FIELDS for v in r[f]]
        lines.append(",".join(vals))
    path.write_text("\n".join(lines) + "\n")


def findings(study: dict, days: int) -> list[dict]:
    """The paper's findings (operation_cost.md section 3) checked on our runs."""
    agents = [s for s in study if instruction_days_of(s) is not None]
    instructed = [s for s in agents if instruction_days_of(s) > 0]
    total = {s: study[s]["cost_EUR"].sum(axis=-1) for s in study}
    n_seeds = len(total["operator"])
    out = []

    # 1. every instructed agent ends ahead of the non-instructed one
    if "itpi_0d" in study and instructed:
        ahead = {s: int(np.sum(total[s] < total["itpi_0d"])) for s in instructed}
        diff = {s: float(np.mean(total["itpi_0d"] - total[s])) for s in instructed}
        all_ahead = all(v == n_seeds for v in ahead.values())
        mean_ahead = all(v > 0 for v in diff.values())
        half = study["operator"]["cost_EUR"].shape[-1] // 2
        y2 = {s: float(np.mean(study["itpi_0d"]["cost_EUR"][:, half:].sum(axis=-1)
                               - study[s]["cost_EUR"][:, half:].sum(axis=-1))) for s in instructed}
        out.append(dict(
            paper="Every instructed agent ends the two years ahead of the non-instructed one.",
            status="reproduced" if all_ahead else "partly" if mean_ahead else "not reproduced",
            ours="Two-year cost below the non-instructed agent's by " + "; ".join(
                f"{label_of(s)}: {diff[s]:+.0f} EUR ({ahead[s]}/{n_seeds} seeds)" for s in instructed)
                 + ". Of that, the second year, when every agent acts itself, contributes " + ", ".join(
                f"{y2[s]:+.0f}" for s in instructed) + " EUR in the same order: the lead is mostly the "
                 "days spent copying the operator."))

    # 2. order at almost two years (yearly moving average at the end)
    paper_groups = [{"itpi_180d", "itpi_270d", "itpi_365d"}, {"itpi_90d", "itpi_30d"}, {"itpi_0d", "operator"}]
    ranked_settings = [s for s in PAPER_SETTINGS if s in study]
    end_avg = {s: float(yearly_moving_average(daily(study[s]["cost_EUR"]))[:, -1].mean()) for s in ranked_settings}
    order = sorted(ranked_settings, key=end_avg.get)
    groups = [set(order[:3]), set(order[3:5]), set(order[5:])]
    if len(order) == 7:
        status = ("reproduced" if groups == paper_groups else
                  "partly" if set(order[:5]) == paper_groups[0] | paper_groups[1] else "not reproduced")
        out.append(dict(
            paper="At almost two years the order is 180/270/365 d best, then 90 and 30 d, then no "
                  "instruction and the operator (yearly moving average of the cost).",
            status=status,
            ours="Order of the yearly moving average at day %d, lowest first (EUR/d, mean over seeds): " % days
                 + ", ".join(f"{label_of(s)} {end_avg[s]:.1f}" for s in order) + "."))

    # 3. the non-instructed agent loses part of its first-year savings in the second year
    if "itpi_0d" in study:
        sav = saving_vs_operator(study, "itpi_0d")
        y1, y2 = sav[:, days // 2 - 1], sav[:, -1]
        m1, m2 = float(y1.mean()), float(y2.mean())
        status = ("reproduced" if m1 > 0 and m2 < m1 and m2 > 0 else
                  "partly" if m1 > 0 and m2 < m1 else "not reproduced")
        why = "" if m1 > 0 else " It saved nothing in the first year, so there were no savings to lose."
        out.append(dict(
            paper="The non-instructed agent loses part of its first-year savings in the second year.",
            status=status,
            ours=f"Cumulative saving of the non-instructed agent against the operator: {m1:+.0f} EUR after "
                 f"one year, {m2:+.0f} EUR after two (mean over seeds; per seed "
                 f"{', '.join(f'{a:+.0f}/{b:+.0f}' for a, b in zip(y1, y2))})." + why))

    # 4. just after the instruction ends the more-instructed agents briefly do worse than the operator
    after = max(1, min(14 * STEPS_PER_DAY, days * STEPS_PER_DAY // 50))  # 14 d of a two-year run
    late = [s for s in instructed if instruction_days_of(s) >= days * 180 / 730  # the paper: 180 d of 730
            and instruction_days_of(s) * STEPS_PER_DAY + after <= days * STEPS_PER_DAY]
    if late:
        res = {}
        for s in late:
            k = int(round(instruction_days_of(s) * STEPS_PER_DAY))
            diff = study[s]["cost_EUR"][:, k:] - study["operator"]["cost_EUR"][:, k:]
            first = diff[:, :after].sum(axis=-1)
            n_later = (diff.shape[-1] - after) // after
            later = (diff[:, after:after + n_later * after].sum(axis=-1) / n_later) if n_later else np.full_like(first, np.nan)
            res[s] = (float(first.mean()), int(np.sum(first > 0)), float(np.mean(later)))
        worse = [s for s in late if res[s][0] > 0]
        brief = [s for s in worse if not res[s][2] >= res[s][0]]
        out.append(dict(
            paper="Just after the instruction ends, the more-instructed agents briefly do worse than the operator.",
            status="reproduced" if len(brief) == len(late) else "partly" if worse else "not reproduced",
            ours=f"Extra cost over the operator in the {after / STEPS_PER_DAY:g} days after the instruction "
                 "ends, and in an average later period of the same length: " + "; ".join(
                f"{label_of(s)}: {res[s][0]:+.0f} EUR (worse in {res[s][1]}/{n_seeds} seeds), later "
                f"{res[s][2]:+.0f} EUR" for s in late) + ". 'Briefly' holds where the first period is "
                 "worse than the later ones; otherwise the agent simply stays worse ('partly')."))

    # 5. headline: do the agents save against the operator at all?
    if agents:
        pct = {s: 100 * float(np.mean((total["operator"] - total[s]) / total["operator"])) for s in agents}
        saving = [s for s in agents if pct[s] > 0]
        out.append(dict(
            paper="The agents save operation cost against the operator over two years (the paper's Fig. 10).",
            status="reproduced" if len(saving) == len(agents) else "partly" if saving else "not reproduced",
            ours="Two-year saving against the operator: " + ", ".join(
                f"{label_of(s)} {pct[s]:+.2f} %" for s in agents) + "."))
    return out


def behaviour(study: dict, days: int) -> list[str]:
    """How often each controller used each set-point in the second year, dry versus wet weather."""
    from controllers.itpi import ACTIONS_G_M3
    half = (days // 2) * STEPS_PER_DAY
    lines = [f"Share of the second year's time at the set-points {'/'.join(f'{a:.2f}' for a in ACTIONS_G_M3)} "
             "g/m3, on dry days and on rain or storm days (all seeds pooled):"]
    for s in study:
        if instruction_days_of(s) is None and s != "operator":
            continue
        sp, w = study[s]["DO_setpoint"][:, half:], study[s]["weather"][:, half:]
        parts = []
        for name, mask in (("dry", w == 0), ("wet", w != 0)):
            if not mask.any():
                parts.append(f"{name}: no such days")
                continue
            share = [100 * np.mean(np.isclose(sp[mask], a)) for a in ACTIONS_G_M3]
            parts.append(f"{name} " + "/".join(f"{x:.0f}" for x in share) + " %")
        lines.append(f"{label_of(s)}: " + ", ".join(parts))
    if "fixed_1.20" in study and "fixed_1.85" in study:
        c12 = study["fixed_1.20"]["cost_EUR"].sum(axis=-1)
        c185 = study["fixed_1.85"]["cost_EUR"].sum(axis=-1)
        op = study["operator"]["cost_EUR"].sum(axis=-1)
        lines.append(f"Constant set-points: 1.85 g/m3 costs {np.mean(c185 - c12) / 1e3:+.1f} kEUR against 1.20 "
                     f"over the run ({100 * np.mean((c185 - c12) / c12):+.2f} %); the operator "
                     f"{np.mean(op - c12) / 1e3:+.1f} kEUR against 1.20. The whole range the agents' choice of "
                     "set-point can move is of this order.")
    return lines


# ----------------------------------------------------------------------------- figures

def _style(setting: str) -> dict:
    import matplotlib.pyplot as plt
    d = instruction_days_of(setting)
    if setting == "operator":
        return dict(color="black", lw=1.6, ls="--", label=label_of(setting), zorder=5)
    if d is None:  # constant set-point baselines: grey dotted (low) to brown dash-dot (high)
        high = setting.startswith("fixed_") and float(setting[6:]) >= 1.5
        return dict(color="#8c564b" if high else "0.5", lw=1.1, ls="-." if high else ":",
                    label=label_of(setting), zorder=1)
    return dict(color=plt.cm.viridis(0.9 * d / 365), lw=0.8 + 2.6 * d / 365, ls="-",
                label=label_of(setting), zorder=2)


def figure_weather(study: dict, days: int):
    import matplotlib.pyplot as plt
    w = study["operator"]["weather"][0][::STEPS_PER_DAY]
    years = max(1, -(-days // YEAR_D))
    fig, axes = plt.subplots(years, 1, figsize=(11, 2.2 * years + 0.8), squeeze=False)
    colors = np.array(["#e8c468", "#4a90d9", "#7b3fa0"])
    for y, ax in enumerate(axes[:, 0]):
        k = np.arange(y * YEAR_D, min(days, (y + 1) * YEAR_D))
        ax.step(k + 1, w[k], where="post", color="0.6", lw=0.6)
        ax.scatter(k + 0.5, w[k], c=colors[w[k]], s=7, marker="s", lw=0)
        ax.set_yticks([0, 1, 2], ["dry", "rain", "storm"])
        ax.set_ylim(-0.5, 2.5)
        ax.set_xlim(y * YEAR_D, (y + 1) * YEAR_D)
        share = [100 * np.mean(w[k] == i) for i in range(3)]
        ax.set_title(f"year {y + 1}: dry {share[0]:.0f} %, rain {share[1]:.0f} %, storm {share[2]:.0f} % of days",
                     fontsize=9, loc="left")
        ax.grid(axis="x", alpha=0.3)
    axes[-1, 0].set_xlabel("time [d]")
    fig.suptitle("Weather of the two simulated years (seed 0; one draw per day, 70/20/10 %)")
    fig.tight_layout()
    return fig


def figure_moving_average(study: dict, days: int):
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.8))
    t = np.arange(1, days + 1)
    avg = {s: yearly_moving_average(daily(d["cost_EUR"])).mean(axis=0) for s, d in study.items()}
    for ax, (a, b, title) in zip(axes, windows_d(days)):
        a = max(a, min(7, days // 10))  # the first days' average is mostly the initial transient
        m = (t > a) & (t <= b)
        for s in study:
            ax.plot(t[m], avg[s][m], **_style(s))
        ax.set_title(f"{title} (days {a}-{b})", fontsize=10)
        ax.set_xlabel("time [d]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("yearly moving average of the operation cost [EUR/d]")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8.5, frameon=False)
    n = len(study["operator"]["cost_EUR"])
    fig.suptitle(f"Operation cost, mean over the last 365 days (fewer before day 365), mean of {n} seed(s)")
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return fig


def weather_change_day(weather_daily: np.ndarray, after_d: int = 400) -> int:
    """First day at or after ``after_d`` whose weather differs from the day before (dry to wet if any)."""
    for k in range(max(after_d, 1), weather_daily.size):
        if weather_daily[k - 1] == 0 and weather_daily[k] != 0:
            return k
    for k in range(1, weather_daily.size):
        if weather_daily[k] != weather_daily[k - 1]:
            return k
    return weather_daily.size // 2


def figure_weather_change(study: dict, days: int, agents=("itpi_0d", "itpi_180d")):
    import matplotlib.pyplot as plt
    agents = [a for a in agents if a in study]
    w = study["operator"]["weather"][0]
    k = weather_change_day(w[::STEPS_PER_DAY], after_d=400 if days >= 410 else days // 2)
    a, b = max(0, (k - 2) * STEPS_PER_DAY), min(days, k + 3) * STEPS_PER_DAY
    t = np.arange(a, b) / STEPS_PER_DAY
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True)
    for ax in (ax1, ax2):
        wet = w[a:b] != 0
        ax.fill_between(t, 0, 1, where=wet, transform=ax.get_xaxis_transform(), color="#4a90d9",
                        alpha=0.12, step="post", lw=0)
        ax.grid(alpha=0.3)
    names = {1: "rain", 2: "storm"}
    ax1.text(k + 0.05, 0.97, f"{names.get(int(w[k * STEPS_PER_DAY]), 'wet')} from day {k}",
             transform=ax1.get_xaxis_transform(), va="top", fontsize=9, color="#2a5d9a")
    for s in ["operator"] + agents:
        st = _style(s)
        st["lw"] = min(st["lw"], 1.8)
        ax1.step(t, study[s]["DO_setpoint"][0, a:b], where="post", **st)
        ax2.plot(t, study[s]["S_NH5"][0, a:b], **dict(st, label=None))
    ax1.set_ylabel("DO set-point, tank 5 [g O2/m3]")
    ax1.set_ylim(1.0, 2.05)
    ax2.set_ylabel("NH4 (S_NH), tank 5 [g N/m3]")
    ax2.set_xlabel("time [d]")
    ax1.legend(loc="upper left", fontsize=8.5, ncol=3)
    fig.suptitle(f"Around a weather change in the second year (seed 0, days {a // STEPS_PER_DAY}-"
                 f"{b // STEPS_PER_DAY}; shaded: rain or storm)")
    fig.tight_layout()
    return fig


def figure_cumulative_saving(study: dict, days: int):
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(11, 6))
    t = np.arange(1, days + 1)
    for s in study:
        if s == "operator":
            continue
        sav = saving_vs_operator(study, s) / 1e3
        st = _style(s)
        ax.plot(t, sav.mean(axis=0), **st)
        if sav.shape[0] > 1:
            ax.fill_between(t, sav.min(axis=0), sav.max(axis=0), color=st["color"], alpha=0.15, lw=0)
        d = instruction_days_of(s)
        if d:
            ax.plot(d, sav.mean(axis=0)[int(d) - 1], "o", color=st["color"], ms=5)
    ax.axhline(0, color="black", lw=1.2, ls="--", label="operator (reference)")
    ax.set_xlabel("time [d]")
    ax.set_ylabel("cumulative cost saved against the operator [kEUR]")
    n = len(study["operator"]["cost_EUR"])
    band = f"; band: min-max over {n} seeds" if n > 1 else ""
    ax.set_title(f"Cumulative saving (mean of {n} seed(s){band}; dots: end of the instruction)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8.5, ncol=3, loc="lower left")
    fig.tight_layout()
    return fig


FIGURES = {"instruction_time_weather": figure_weather,
           "instruction_time_moving_average": figure_moving_average,
           "instruction_time_weather_change": figure_weather_change,
           "instruction_time_cumulative_saving": figure_cumulative_saving}


def plot(days: int = 730, seeds=None, settings=SETTINGS, cache_dir: Path = CACHE_DIR,
         fig_dir: Path = FIG_DIR, cost_form: str = "consistent", report_path: Path | None = None) -> dict:
    """Figures (PNG + PDF), the table (CSV) and the PDF report from the cached runs only."""
    from .report import PdfPages, save_figure
    if seeds is None:
        seeds = available_seeds(days, settings, cache_dir, cost_form)
        if not seeds:
            load_study(days, [0], settings, cache_dir, cost_form)  # raises, naming what is missing
    study = load_study(days, list(seeds), settings, cache_dir, cost_form)
    suffix = "" if cost_form == "consistent" else f"_{cost_form}"
    rows = summary_table(study)
    table_path = Path(cache_dir) / cost_form / "table.csv"
    write_table_csv(rows, table_path)
    outputs = {"table": table_path}
    figs = {}
    for name, make in FIGURES.items():
        figs[name] = make(study, days)
        outputs[name] = save_figure(figs[name], fig_dir, name + suffix)
    report_path = report_path or ROOT / "reports" / f"instruction_time{suffix}.pdf"
    with PdfPages(report_path) as pdf:
        write_report(pdf, study, rows, figs, days, list(seeds), cost_form)
    outputs["report"] = report_path
    return outputs


# ----------------------------------------------------------------------------- report

def _fmt(ms, digits=1, signed=False) -> str:
    m, sd = ms
    f = f"{{:{'+' if signed else ''}.{digits}f}}"
    return f.format(m) + (f" ± {sd:.{digits}f}" if sd else "")


def _setup_sections(days: int, seeds: list, cost_form: str) -> list:
    from controllers.itpi import ITPISettings
    from controllers.operator import PAPER_SETPOINTS_G_M3
    from plant.loops import bsm1_do_pi, bsm1_nitrate_pi
    from plant.cost import CostParameters
    from plant.weather import WeatherSettings
    from .report import git_commit
    cost = CostParameters() if cost_form == "consistent" else CostParameters.authors()
    agent = ITPISettings()
    ws = WeatherSettings()
    do, no = bsm1_do_pi(), bsm1_nitrate_pi()
    fines = [f"{n}: {f.da:g} EUR/kg below the limit, at the limit a jump of {f.b0:g} EUR per 1000 m3, "
             f"{f.db:g} EUR/kg above it; limit {f.limit:g} g N/m3" for n, f in
             (("S_NH", cost.fine_S_NH), ("N_tot", cost.fine_N_tot))]
    return [
        ("What this is", "A reproduction, on the wwtp-bench BSM1 plant, of the study of Hernandez-del-Olmo, "
         "Gaudioso, Dormido and Duro, 'Tackling the start-up of a reinforcement learning agent for the "
         "control of wastewater treatment plants': an ITPI Q-learning agent that first learns from a "
         "rule-based operator for an instruction time of 0, 30, 90, 180, 270 or 365 days and then acts "
         "itself, against the operator alone, over two simulated years. Beyond the paper: several seeds "
         "and two constant set-point baselines."),
        ("Plant", [
            "IWA BSM1: five ASM1 reactors (1000, 1000, 1333, 1333, 1333 m3; tanks 1-2 anoxic, KLa3 = KLa4 = "
            "240 1/d), 10-layer Takacs settler, CasADi model integrated with CVODES (rtol 1e-5); it reproduces "
            "the published BSM1 steady state and dynamic EQI/OCI to within 0.03 % (python -m "
            "experiments.bsm1_validation).",
            f"Local loops: DO of tank 5 by KLa5 (PI, K = {do.K:g} (1/d)/(g/m3), Ti = {do.Ti_d:g} d, 0-{do.u_max:g} "
            f"1/d, anti-windup), nitrate of tank 2 at 1 g N/m3 by Q_a (K = {no.K:g}, Ti = {no.Ti_d:g} d). "
            "The controllers set the DO set-point of tank 5 every 15 min.",
            "Initial state: the steady state with DO set-point 1.2 g/m3 on the mean influent of the first week, "
            "the same for every setting of a seed."]),
        ("Influent and weather", [
            f"Built-in BSM1-calibrated influent (no files needed), {days} days in 15-min steps. One weather draw "
            f"per {ws.block_days}-day block: dry {ws.p_dry:.0%}, rain {ws.p_rain:.0%}, storm {ws.p_storm:.0%}. "
            "A rain day adds a 20000 m3/d plateau of rain water; a storm day a 19.5-h event with a 40000 m3/d "
            "peak and a first flush of particulates.",
            f"Seeds {', '.join(map(str, seeds))}: the seed sets the weather and the agent's exploration; every "
            "setting of a seed sees the same weather and influent."]),
        ("Operation cost (the agent's reward), form: " + cost_form, [
            f"Energy (BSM1 aeration, pumping and mixing energy) at {cost.price_energy_EUR_kWh:g} EUR/kWh, sludge "
            f"at {cost.price_sludge_EUR_kg:g} EUR/kg SS (Stare et al. 2007), effluent fines:"] + fines + [
            "Consistent form: sludge from mass flows (TSS_w Q_w + TSS_e Q_e); the authors' form: N_tot limit "
            "12 g/m3, fines / 10, sludge from concentrations. Each 15-min step is charged the trapezoid of its "
            "start and end cost rates."]),
        ("Operator and agent", [
            "Operator: DO set-point " + ", ".join(f"{v:.2f} g/m3 in {w}" for w, v in PAPER_SETPOINTS_G_M3)
            + " weather; the only controller that sees the weather.",
            f"ITPI agent: state (NH4, O2) of tank {agent.tank}, actions {agent.actions_g_m3} g/m3, "
            f"Q(s, a) = sum_(i,j<=2) alpha_ij[a] (NH4/{agent.nh4_scale_g_m3:g})^i (O2/{agent.o2_scale_g_m3:g})^j "
            f"(9 weights per action, start at 0), off-policy Q-learning with gamma = {agent.gamma}, normalised "
            f"LMS step {agent.step:g}, epsilon-greedy exploration {agent.epsilon:g} after the instruction, "
            f"divergence guard at |weight| > {agent.max_weight:g} EUR.",
            "Fixed DO 1.20 / 1.85: the DO set-point held constant for two years (beyond the paper)."]),
        ("Provenance", [f"Built from commit {git_commit()}; python -m experiments.instruction_time "
                        f"--days {days} --seeds {len(seeds)}" + ("" if cost_form == "consistent" else
                                                               f" --cost {cost_form}") + ".",
                        "Every number in this report is computed from the cached runs under "
                        f"reports/data/instruction_time/{cost_form}/."]),
    ]


def _noise_line(rows: list[dict]) -> str:
    sds = [r["saving_kEUR"][1] * 1e3 for r in rows if instruction_days_of(r["setting"]) is not None]
    means = [abs(r["saving_kEUR"][0]) * 1e3 for r in rows if instruction_days_of(r["setting"]) is not None]
    if not sds or max(sds) == 0:
        return "One seed: no seed spread to judge the differences by."
    return (f"Seed spread: the agents' two-year saving against the operator varies by {min(sds):.0f}-{max(sds):.0f} "
            f"EUR (sd over seeds) for mean savings of {min(means):.0f}-{max(means):.0f} EUR in size; differences "
            "of that order are noise, whatever status the rule gives them.")


def write_report(pdf, study: dict, rows: list[dict], figs: dict, days: int, seeds: list, cost_form: str) -> None:
    from .report import add_figure_pages, table_page, text_page
    text_page(pdf, "ITPI study: instruction time of an RL aeration agent",
              _setup_sections(days, seeds, cost_form), fontsize=9.0, width_chars=100)
    add_figure_pages(pdf, figs)
    columns = ["setting", "2-year cost\n[kEUR]", "saving\n[kEUR]", "saving\n[%]",
               "saving in\nyear 2 [kEUR]", "energy\n[kEUR]", "sludge\n[kEUR]", "fines\n[kEUR]",
               "EQI\n[kg PU/d]", "S_NH > 4\n[% time]", "N_tot > 18\n[% time]", "mean DO s.p.\n[g/m3]"]
    body = [[r["label"], _fmt(r["total_cost_kEUR"]), _fmt(r["saving_kEUR"], 1, True),
             _fmt(r["saving_percent"], 2, True), _fmt(r["saving_year2_kEUR"], 1, True),
             _fmt(r["energy_kEUR"]), _fmt(r["sludge_kEUR"]), _fmt(r["fines_kEUR"]), _fmt(r["EQI_kgPU_d"], 0),
             _fmt(r["S_NH_violation_percent"], 1), _fmt(r["N_tot_violation_percent"], 1),
             _fmt(r["mean_DO_setpoint_g_m3"], 2)] for r in rows]
    n = len(seeds)
    table_page(pdf, f"Two-year totals per setting (mean ± sd over {n} seed(s))", columns, body, notes=[
        "Saving: operator's cost minus the setting's (positive = cheaper than the operator), per seed, then "
        "averaged. EQI and violation times are BSM1 criteria over the whole two years (15-min samples).",
        f"Cost form: {cost_form}. The same data as reports/data/instruction_time/{cost_form}/table.csv."])
    fnd = findings(study, days)
    text_page(pdf, "Our findings beside the paper's", [
        (f"{k + 1}. {f['status'].upper()}", [f"Paper: {f['paper']}", f"Ours: {f['ours']}"])
        for k, f in enumerate(fnd)] + [("What the agents learned (beyond the paper)", behaviour(study, days))] + [
        ("How to read these", [
            "Reproduced / partly / not reproduced is decided by the code from the numbers shown, with the rule "
            "in experiments/instruction_time.py (findings); 'partly' means the direction holds on the mean "
            "but not in every seed, or only part of the stated order holds.",
            _noise_line(rows)])], fontsize=9.0, width_chars=100)


def _shown(path) -> str:
    path = Path(path).resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--days", type=int, default=730, help="simulated days per run (default 730)")
    ap.add_argument("--seeds", type=int, default=5, help="number of seeds (default 5)")
    ap.add_argument("--workers", type=int, default=None, help="parallel processes (default: cores)")
    ap.add_argument("--cost", choices=COST_FORMS, default="consistent",
                    help="operation-cost form (default: consistent; 'authors' as the ITPI authors' model)")
    ap.add_argument("--cache-dir", type=Path, default=CACHE_DIR,
                    help="where the runs are cached (default reports/data/instruction_time)")
    args = ap.parse_args(argv)
    try:
        validate_cost_form(args.cost)
        run(args.days, args.seeds, workers=args.workers, cost_form=args.cost, cache_dir=args.cache_dir)
    except ValueError as exc:
        ap.error(str(exc))
    out = plot(args.days, list(range(args.seeds)), cost_form=args.cost, cache_dir=args.cache_dir)
    for name, path in out.items():
        for p in (path if isinstance(path, list) else [path]):
            print(f"{name}: {_shown(p)}")


if __name__ == "__main__":
    main()
