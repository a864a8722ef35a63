"""The trainings' figures, from the store only: learning curves with bands over the training seeds and
the validation cost that selected each policy."""
from __future__ import annotations

import numpy as np

from plant.inputs.influent import STEPS_PER_DAY

from .analysis import EQUIVALENCE_MARGIN_PERCENT, PROFILE_TAUS_PERCENT, group_label, group_of, performance_profile
from .train import CURVE, folder_of

SMOOTH_DAYS = 7


def _daily(cost: np.ndarray, per_day: int = STEPS_PER_DAY) -> np.ndarray:
    """Daily sums of a series of ``per_day`` values a day."""
    n = cost.shape[-1] // per_day
    return cost[..., :n * per_day].reshape(*cost.shape[:-1], n, per_day).sum(axis=-1)


def learning_curves(trainings, store_root, preset: str, constant_cost_EUR_d: float | None = None):
    """Per row (algorithm, observation, handles): the training cost [EUR/d] (mean over the environments,
    a 7-day moving mean), the median over the training seeds with the band of their range; beside it
    the validation cost [EUR/d] after each checkpoint interval (median and range). A dashed line at the
    best constant's cost where given."""
    import matplotlib.pyplot as plt
    fig, (ax, av) = plt.subplots(1, 2, figsize=(11, 4.8))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, group in enumerate(dict.fromkeys(group_of(ts) for ts in trainings)):
        color = colors[i % len(colors)]
        curves, vals, at = [], [], None
        for ts in (t for t in trainings if group_of(t) == group):
            with np.load(folder_of(ts, store_root) / CURVE) as z:
                daily = _daily(z["cost_EUR"], ts.decisions // ts.days).mean(axis=0)
                if "validation_cost_EUR_d" in z and z["validation_cost_EUR_d"].size:
                    vals.append(z["validation_cost_EUR_d"])
                    at = z["validation_transitions"] / (ts.n_envs * (ts.decisions // ts.days))
            k = min(SMOOTH_DAYS, daily.size)
            curves.append(np.convolve(daily, np.ones(k) / k, mode="valid"))
        n = min(c.size for c in curves)
        c = np.array([c[:n] for c in curves])
        days = np.arange(n) + min(SMOOTH_DAYS, n)
        ax.plot(days, np.median(c, axis=0), color=color, lw=1.2, label=f"{group_label(group)} ({len(curves)} seeds)")
        if len(curves) > 1:
            ax.fill_between(days, c.min(axis=0), c.max(axis=0), color=color, alpha=0.2, lw=0)
        if vals:
            m = min(v.size for v in vals)
            v = np.array([v[:m] for v in vals])
            av.plot(at[:m], np.median(v, axis=0), color=color, marker=".", lw=1.2, label=group_label(group))
            if len(vals) > 1:
                av.fill_between(at[:m], v.min(axis=0), v.max(axis=0), color=color, alpha=0.2, lw=0)
    if constant_cost_EUR_d is not None:
        av.axhline(constant_cost_EUR_d, color="black", ls="--", lw=0.8, label="best constant (evaluation seeds)")
    ax.set_xlabel("training day (per environment) [d]")
    ax.set_ylabel(f"training cost, {SMOOTH_DAYS}-day moving mean [EUR/d]")
    ax.set_title(f"Learning curves ({preset} preset): median and range over seeds", fontsize=9.5)
    av.set_xlabel("training day (per environment) [d]")
    av.set_ylabel("validation cost, deterministic policy [EUR/d]")
    av.set_title("Validation episodes (held-out weather seeds)", fontsize=9.5)
    ax.legend(fontsize=7)
    if av.lines:
        av.legend(fontsize=7)
    fig.tight_layout()
    return fig


def performance_profiles(records: list):
    """Per row, the share of its runs (training seed x evaluation seed) that save at least tau [%] against
    the best constant, tau from -1 to 1 % (Agarwal et al. 2021's performance profile); the equivalence
    margin shaded."""
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    taus = np.array(PROFILE_TAUS_PERCENT)
    for r in records:
        ax.plot(taus, performance_profile(r["savings_vs_best_constant_percent"], taus), lw=1.3,
                label=f"{r['row']} ({r['training_seeds']} x {r['eval_seeds']} runs)")
    m = EQUIVALENCE_MARGIN_PERCENT
    ax.axvspan(-m, m, color="0.85", zorder=0, label=f"equivalence margin +-{m:g} %")
    ax.axvline(0.0, color="black", lw=0.7)
    ax.set_xlabel("saving against the best constant, tau [%]")
    ax.set_ylabel("share of runs saving at least tau [-]")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title("Performance profiles (frozen policies on the evaluation seeds)", fontsize=9.5)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def tuning_figure(results: list[dict]):
    """Each search's trials: the trial's best validation cost [EUR/d] against its number, pruned trials
    marked at their last reported value, the cheapest constant on the same episodes dashed; one panel
    per algorithm."""
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(results), figsize=(3.2 * len(results) + 1, 3.8), squeeze=False)
    for ax, res in zip(axes[0], results, strict=True):
        done = [t for t in res["trials"] if t["state"] == "COMPLETE"]
        ax.plot([t["number"] for t in done], [t["value_EUR_d"] for t in done], "o", ms=4, label="complete")
        pruned = [t for t in res["trials"] if t["state"] == "PRUNED" and t.get("last_EUR_d") is not None]
        if pruned:
            ax.plot([t["number"] for t in pruned], [t["last_EUR_d"] for t in pruned], "x", ms=4, color="grey",
                    label="pruned (last validation)")
        consts = res.get("constants_EUR_d") or {}
        if consts:
            best = min(consts, key=consts.get)
            ax.axhline(consts[best], color="black", lw=0.8, ls="--", label=f"best constant ({best} g/m3)")
        ax.set_title(f"{res['tuning']['algo'].upper()}: {len(res['trials'])} trials", fontsize=9.5)
        ax.set_xlabel("trial")
        ax.legend(fontsize=7)
    axes[0][0].set_ylabel("best validation cost [EUR/d]")
    fig.tight_layout()
    return fig


__all__ = ["learning_curves", "tuning_figure"]
