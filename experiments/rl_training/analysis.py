"""The trained policies' numbers from the store: the statistics RL papers now report, the best constant
set-point they must match and the verdict of each training.

Choices made here:
- a training seed's score is its policy's cost [EUR] over the evaluation run, averaged over the
  evaluation seeds (the weather seeds 0, 1, ... of the preset's study, which neither the training
  nor the validation saw); the savings against the operator, ITPI and the best constant are per
  evaluation seed, then averaged the same way;
- across training seeds: the interquartile mean (IQM, the mean of the middle half, SciPy's
  ``trim_mean`` at 25 %) of the training seeds' scores with a 95 % percentile confidence interval of a
  bootstrap that resamples both the training seeds and the evaluation seeds (``crossed_bootstrap``; at
  five training seeds a bootstrap of those alone covers about 89 %, not 95 %; Agarwal et al. 2021); the
  probability of improvement (``probability_of_improvement``: that a run of one is cheaper than a run
  of the other on the same evaluation seed) between algorithms and against the best constant, and
  performance profiles (``performance_profile``: the share of runs saving at least tau against the best
  constant); every bootstrap is seeded;
- the best constant: the cheapest of the constant DO set-points evaluated on the same seeds, refined
  by the parabola through it and its two neighbours where it is inside the grid (``best_constant``);
- the verdict (``verdict``): a training whose CI of the saving against the best constant lies within
  the equivalence margin (``EQUIVALENCE_MARGIN_PERCENT``, 0.1 %) is as good as the best constant; wholly
  below zero it is a failed training (it lost to a constant it could have learned), not a finding about
  the algorithm; wholly above zero, better; otherwise neither shown (a non-significant difference is no
  equivalence);
- the sanity floor as a gate (``sanity_floor``): each blind policy (it observes a constant, so the best
  it can learn is a constant set-point) must cost at most ``SANITY_TOLERANCE_PERCENT`` (0.05 %, about
  0.3 EUR/d) more than the best constant of the grid on the same evaluation seeds; while one does not,
  the protocol has not shown it can find a constant, and the report says so with the measured
  signal-to-noise ratio of the reward (``reward_signal_to_noise``).
"""
from __future__ import annotations

import json

import numpy as np

from plant.inputs.influent import STEPS_PER_DAY

from .settings import OBSERVATIONS

CI_LEVEL = 0.95
BOOTSTRAP_RESAMPLES = 5000
EQUIVALENCE_MARGIN_PERCENT = 0.1
"""Within this of the best constant's cost [%] (both ways) a policy is as good as it."""
PROFILE_TAUS_PERCENT = tuple(np.round(np.linspace(-1.0, 1.0, 41), 3))
"""The savings against the best constant at which the performance profiles are read [%]."""
CONSTANTS_G_M3 = (0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6)
"""The constant DO set-points evaluated beside the policies [g O2/m3]: the best one is what a trained
policy must match. The grid reaches down to 0.4: with the paper preset's cost (the authors' fines
divided by 10) the two-year cost still falls at 0.8, the lower end of a grid around the 1.2 of the
ITPI study."""


def iqm(x) -> float:
    """The interquartile mean of ``x`` (SciPy's ``trim_mean`` at 25 %)."""
    from scipy.stats import trim_mean
    return float(trim_mean(np.asarray(x, float), 0.25))


def iqm_ci(x, *, seed: int = 0, level: float = CI_LEVEL) -> tuple[float, float, float]:
    """(IQM, low, high): the IQM of ``x`` with its percentile bootstrap confidence interval over the
    values (NaN bounds with fewer than two values; the point itself where they are all equal)."""
    from scipy.stats import bootstrap, trim_mean
    x = np.asarray(x, float)
    point = iqm(x)
    if x.size < 2:
        return point, float("nan"), float("nan")
    if np.all(x == x[0]):
        return point, point, point
    res = bootstrap((x,), lambda a, axis: trim_mean(a, 0.25, axis=axis), confidence_level=level,
                    n_resamples=BOOTSTRAP_RESAMPLES, method="percentile", rng=np.random.default_rng(seed))
    return point, float(res.confidence_interval.low), float(res.confidence_interval.high)


def best_constant(setpoints_g_m3, costs) -> tuple[float, float]:
    """(set-point [g O2/m3], cost) of the cheapest constant: the grid's cheapest, moved to the vertex of
    the parabola through it and its neighbours where it is inside the grid (its cost stays the grid's)."""
    sp, c = np.asarray(setpoints_g_m3, float), np.asarray(costs, float)
    order = np.argsort(sp)
    sp, c = sp[order], c[order]
    k = int(np.argmin(c))
    if 0 < k < sp.size - 1:
        a, b, _ = np.polyfit(sp[k - 1:k + 2], c[k - 1:k + 2], 2)
        if a > 0:
            return float(np.clip(-b / (2 * a), sp[k - 1], sp[k + 1])), float(c[k])
    return float(sp[k]), float(c[k])


def crossed_bootstrap(scores, *, seed: int = 0, level: float = CI_LEVEL,
                      resamples: int = BOOTSTRAP_RESAMPLES) -> tuple[float, float, float]:
    """(IQM, low, high) of ``scores`` (training seed x evaluation seed): the IQM over the training seeds of
    each one's mean over the evaluation seeds, with the percentile interval of a bootstrap that resamples
    the training seeds and, independently, the evaluation seeds (the two sources of spread); NaN bounds
    with fewer than two training seeds."""
    s = np.atleast_2d(np.asarray(scores, float))
    point = iqm(s.mean(axis=1))
    if s.shape[0] < 2:
        return point, float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    n, m = s.shape
    stats = np.empty(resamples)
    for b in range(resamples):
        rows, cols = rng.integers(0, n, n), rng.integers(0, m, m)
        stats[b] = iqm(s[np.ix_(rows, cols)].mean(axis=1))
    tail = (1 - level) / 2 * 100
    return point, float(np.percentile(stats, tail)), float(np.percentile(stats, 100 - tail))


def probability_of_improvement(x_cost, y_cost, *, seed: int = 0, level: float = CI_LEVEL,
                               resamples: int = 2000) -> tuple[float, float, float]:
    """(P, low, high): the probability that a run of X (training seed x evaluation seed costs) is cheaper
    than a run of Y on the same evaluation seed (ties count half; ``y_cost`` may be one row, a constant),
    averaged over the evaluation seeds (rliable's, the evaluation seeds as its tasks), with the interval
    of the crossed bootstrap."""
    x = np.atleast_2d(np.asarray(x_cost, float))
    y = np.atleast_2d(np.asarray(y_cost, float))

    def p(xs, ys):
        less = (xs[:, None, :] < ys[None, :, :]).mean(axis=(0, 1))
        ties = (xs[:, None, :] == ys[None, :, :]).mean(axis=(0, 1))
        return float((less + 0.5 * ties).mean())

    point = p(x, y)
    if x.shape[0] < 2:
        return point, float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    m = x.shape[1]
    stats = np.empty(resamples)
    for b in range(resamples):
        cols = rng.integers(0, m, m)
        xs = x[rng.integers(0, x.shape[0], x.shape[0])][:, cols]
        ys = y[rng.integers(0, y.shape[0], y.shape[0])][:, cols]
        stats[b] = p(xs, ys)
    tail = (1 - level) / 2 * 100
    return point, float(np.percentile(stats, tail)), float(np.percentile(stats, 100 - tail))


def performance_profile(savings, taus=PROFILE_TAUS_PERCENT) -> np.ndarray:
    """The share of runs (training seed x evaluation seed) whose saving [%] is at least each tau [%]."""
    s = np.asarray(savings, float).ravel()
    return np.array([(s >= t).mean() for t in taus])


def verdict(low: float, high: float, margin: float = EQUIVALENCE_MARGIN_PERCENT, *,
            out_of_distribution: bool = False) -> str:
    """The verdict of a training from the CI [low, high] of its saving against the best constant [%].
    Out of distribution the best constant is that influent's, which no policy trained on: losing to it
    says the policy does not transfer, not that its training failed."""
    best = "this influent's best constant" if out_of_distribution else "the best constant"
    if not np.isfinite(high):
        return "one seed: no verdict"
    if -margin <= low and high <= margin:
        return f"as good as {best} (within +-{margin:g} %)"
    if high < 0:
        return f"worse than {best}: does not transfer" if out_of_distribution else "failed training"
    if low > 0:
        return f"better than {best}"
    return f"neither better nor within +-{margin:g} % of {best}"


def group_of(ts) -> tuple:
    """The row a training belongs to: (algorithm, observation variant, handles)."""
    return ts.algo, ts.observation, ts.handles


def group_label(group) -> str:
    algo, obs, handles = group
    out = algo.upper() + ("" if obs == "paper" else f", {obs.replace('_', ' ')}")
    return out + ("" if handles == ("DO5",) else f", on {'+'.join(handles)}")


def frozen_records(study: dict, trainings, policy_arm, constants=CONSTANTS_G_M3, walls=None,
                   out_of_distribution: bool = False) -> tuple[list, dict]:
    """(records, constant) of the frozen policies evaluated in ``study`` (``load_study``'s dict):
    one record per row (``group_of``) with the IQM and CI over its training seeds of the cost [kEUR],
    the savings [%] against the operator, ITPI without instruction and the best constant, the mean DO
    set-point [g/m3], EQI [kg PU/d], S_NH violation time [%], the verdict and the training's wall time
    [min] (``walls``: {label: s}); ``policy_arm(ts)``: the study's arm of a training's policy."""
    total = {arm: d["cost_EUR"].sum(axis=-1) for arm, d in study.items()}  # per eval seed [EUR]
    fixed = [(sp, f"fixed_{sp:.2f}") for sp in constants if f"fixed_{sp:.2f}" in total]
    sp_best, _ = best_constant([sp for sp, _ in fixed], [total[a].mean() for _, a in fixed])
    arm_best = min((a for _, a in fixed), key=lambda a: total[a].mean())
    grid = sorted(sp for sp, _ in fixed)
    constant = {"setpoint_g_m3": sp_best, "grid_best_arm": arm_best,
                "at_grid_edge": bool(arm_best in (f"fixed_{grid[0]:.2f}", f"fixed_{grid[-1]:.2f}")),
                "grid_best_cost_kEUR": float(total[arm_best].mean() / 1e3),
                "days": float(study[arm_best]["cost_EUR"].shape[-1] / STEPS_PER_DAY),
                "grid": {a: float(total[a].mean() / 1e3) for _, a in fixed}}
    records = []
    for group in dict.fromkeys(group_of(ts) for ts in trainings):
        mine = [ts for ts in trainings if group_of(ts) == group]
        cost = np.array([total[policy_arm(ts)] for ts in mine])  # (training seed, eval seed) [EUR]

        def saving(ref, cost=cost):  # (training seed, eval seed) [%]
            return 100 * (total[ref][None, :] - cost) / total[ref][None, :]

        rec = {"row": group_label(group), "algo": group[0], "observation": group[1], "handles": list(group[2]),
               "training_seeds": len(mine), "eval_seeds": int(cost.shape[1])}
        for name, x in (("cost_kEUR", cost / 1e3), ("vs_operator_percent", saving("operator")),
                        ("vs_itpi_percent", saving("itpi_0d") if "itpi_0d" in total else None),
                        ("vs_best_constant_percent", saving(arm_best))):
            if x is None:
                continue
            rec[name], rec[f"{name}_low"], rec[f"{name}_high"] = crossed_bootstrap(x)
        rec["p_improvement_vs_best_constant"], rec["p_improvement_low"], rec["p_improvement_high"] = \
            probability_of_improvement(cost, total[arm_best])
        rec["savings_vs_best_constant_percent"] = saving(arm_best).tolist()  # every run, for the profiles
        rec["cost_EUR_runs"] = cost.tolist()
        summaries = [e for ts in mine for e in study[policy_arm(ts)]["summary"]]
        rec["mean_DO_setpoint_g_m3"] = float(np.mean([study[policy_arm(ts)]["DO_setpoint"].mean() for ts in mine]))
        rec["EQI_kgPU_d"] = float(np.mean([e["EQI_kgPU_d"] for e in summaries]))
        rec["S_NH_violation_percent"] = float(np.mean([e["violations_percent"]["S_NH"] for e in summaries]))
        rec["verdict"] = verdict(rec["vs_best_constant_percent_low"], rec["vs_best_constant_percent_high"],
                                 out_of_distribution=out_of_distribution)
        w = [walls.get(ts.label(), np.nan) for ts in mine] if walls else [np.nan]
        rec["training_wall_min"] = float(np.nanmean(w) / 60) if np.isfinite(w).any() else float("nan")
        rec["training_days"], rec["n_envs"] = mine[0].days, mine[0].n_envs
        records.append(rec)
    return records, constant


def improvement_table(records) -> tuple[list, list]:
    """(columns, rows) of the probability of improvement of each row (a training's algorithm and variant)
    over each other and over the best constant: P [low, high] (``probability_of_improvement``)."""
    names = [r["row"] for r in records]
    columns = ["P(row better than column)", *names, "best constant"]
    rows = []
    for i, r in enumerate(records):
        cells = [r["row"]]
        for j, q in enumerate(records):
            if i == j:
                cells.append("")
                continue
            p, lo, hi = probability_of_improvement(r["cost_EUR_runs"], q["cost_EUR_runs"], seed=7 * i + j)
            cells.append(f"{p:.2f}" if not np.isfinite(lo) else f"{p:.2f} [{lo:.2f}, {hi:.2f}]")
        lo, hi = r["p_improvement_low"], r["p_improvement_high"]
        p = r["p_improvement_vs_best_constant"]
        cells.append(f"{p:.2f}" if not np.isfinite(lo) else f"{p:.2f} [{lo:.2f}, {hi:.2f}]")
        rows.append(cells)
    return columns, rows


def _p(rec) -> str:
    p, lo, hi = rec["p_improvement_vs_best_constant"], rec["p_improvement_low"], rec["p_improvement_high"]
    return f"{p:.2f}" if not np.isfinite(lo) else f"{p:.2f} [{lo:.2f}, {hi:.2f}]"


def _ci(rec, name, fmt="{:+.2f}") -> str:
    lo, hi = rec.get(f"{name}_low"), rec.get(f"{name}_high")
    if name not in rec:
        return ""
    point = fmt.format(rec[name])
    return point if lo is None or not np.isfinite(lo) else f"{point} [{fmt.format(lo)}, {fmt.format(hi)}]"


def frozen_table(records, constant, reference: dict) -> tuple[list, list]:
    """(columns, rows) of ``frozen_records``, then the references' rows ({arm: (label, cost [kEUR],
    vs operator [%], EQI, S_NH violation [%])})."""
    columns = ["policy (frozen)", "cost [kEUR]", "vs operator [%]", "vs ITPI [%]",
               f"vs best constant ({constant['grid_best_arm'].split('_')[1]} g/m3) [%]",
               "P(better than the best constant)", "mean DO [g/m3]", "EQI [kg PU/d]",
               "S_NH>4 [% time]", "verdict", "train wall [min]"]
    rows = [[r["row"] + f" ({r['training_seeds']} seeds)", _ci(r, "cost_kEUR", "{:.2f}"), _ci(r, "vs_operator_percent"),
             _ci(r, "vs_itpi_percent"), _ci(r, "vs_best_constant_percent"),
             _p(r), f"{r['mean_DO_setpoint_g_m3']:.2f}",
             f"{r['EQI_kgPU_d']:.0f}", f"{r['S_NH_violation_percent']:.1f}", r["verdict"],
             f"{r['training_wall_min']:.1f}"] for r in records]
    for label, cost, vs_op, eqi, nh4 in reference.values():
        rows.append([label, f"{cost:.2f}", f"{vs_op:+.2f}", "", "", "", "", f"{eqi:.0f}", f"{nh4:.1f}", "", ""])
    return columns, rows


def reference_rows(study: dict, arms) -> dict:
    """{arm: (label, cost [kEUR], saving vs the operator [%], EQI [kg PU/d], S_NH violation [%])}, means
    over the evaluation seeds."""
    total = {arm: study[arm]["cost_EUR"].sum(axis=-1) for arm in arms}
    op = total["operator"]
    out = {}
    for arm in arms:
        s = study[arm]["summary"]
        label = {"operator": "operator", "itpi_0d": "ITPI, no instruction"}.get(arm, arm.replace("_", " "))
        out[arm] = (label, float(total[arm].mean() / 1e3), float((100 * (op - total[arm]) / op).mean()),
                    float(np.mean([e["EQI_kgPU_d"] for e in s])),
                    float(np.mean([e["violations_percent"]["S_NH"] for e in s])))
    return out


def sanity_floor(records, constant, trainings, policy_setpoint) -> list[dict]:
    """The blind rows: each blind policy's cost on the evaluation seeds against the grid's best constant's,
    and the constant set-point it learned (``policy_setpoint(ts)`` [g O2/m3]); passed where every seed
    costs at most ``SANITY_TOLERANCE_PERCENT`` more than the best constant."""
    out = []
    best = constant["grid_best_cost_kEUR"] * 1e3
    days = constant.get("days")
    for rec in records:
        if rec["observation"] != "blind":
            continue
        mine = [ts for ts in trainings if ts.algo == rec["algo"] and ts.observation == "blind"
                and list(ts.handles) == rec["handles"]]
        costs = np.array(rec["cost_EUR_runs"]).mean(axis=1)
        gap = 100 * (costs / best - 1)
        out.append({"row": rec["row"], "learned_setpoints_g_m3": [float(policy_setpoint(ts)) for ts in mine],
                    "best_constant_g_m3": constant["setpoint_g_m3"], "gap_percent": gap.tolist(),
                    "gap_EUR_d": ((costs - best) / days).tolist() if days else None,
                    "max_gap_percent": float(gap.max()), "passed": bool(gap.max() <= SANITY_TOLERANCE_PERCENT)})
    return out


SANITY_TOLERANCE_PERCENT = 0.05
"""A blind policy must cost at most this much more than the best constant on the same seeds [%]."""


def reward_signal_to_noise(step_costs: dict, best_arm: str, neighbour_arm: str, baseline_arm: str | None,
                           scale_EUR: float) -> dict:
    """What a training's reward carries of the choice between the best constant and its neighbour on the
    grid, from the stored evaluation runs of the constants ({arm: (eval seed, step) costs [EUR]}): the mean
    difference of their rewards per decision (the signal), the standard deviation of the best constant's
    reward per decision (the noise) with the baseline (the ``baseline_arm``'s cost) subtracted where
    given, and their ratio."""
    best, near = np.asarray(step_costs[best_arm], float), np.asarray(step_costs[neighbour_arm], float)
    base = np.asarray(step_costs[baseline_arm], float) if baseline_arm else 0.0
    reward = -(best - base) / scale_EUR
    signal = float(np.mean(near - best) / scale_EUR)
    noise = float(np.std(reward))
    return {"signal_per_decision": signal, "noise_per_decision": noise,
            "ratio": signal / noise if noise > 0 else float("inf"),
            "best_arm": best_arm, "neighbour_arm": neighbour_arm, "baseline_arm": baseline_arm}
VARIANTS = tuple(OBSERVATIONS)


def as_json(records, constant, sanity) -> str:
    return json.dumps({"rows": records, "best_constant": constant, "sanity_floor": sanity}, indent=1)


__all__ = ["iqm", "iqm_ci", "best_constant", "verdict", "frozen_records", "frozen_table", "reference_rows",
           "sanity_floor", "group_of", "group_label", "CONSTANTS_G_M3", "SANITY_TOLERANCE_PERCENT", "CI_LEVEL",
           "as_json", "crossed_bootstrap", "probability_of_improvement", "performance_profile",
           "reward_signal_to_noise", "EQUIVALENCE_MARGIN_PERCENT", "PROFILE_TAUS_PERCENT", "improvement_table"]
