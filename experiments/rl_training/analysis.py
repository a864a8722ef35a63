"""The trained policies' numbers from the store: the statistics RL papers now report, the best constant
set-point they must match and the verdict of each training.

Choices made here:
- a training seed's score is its policy's cost [EUR] over the evaluation run, averaged over the
  evaluation seeds (the weather seeds 0, 1, ... of the preset's study, which neither the training
  nor the validation saw); the savings against the operator, ITPI and the best constant are per
  evaluation seed, then averaged the same way;
- across training seeds: the interquartile mean (IQM, the mean of the middle half, SciPy's
  ``trim_mean`` at 25 %) with a 95 % percentile bootstrap confidence interval over the training seeds
  (Agarwal et al. 2021, the method of rliable, one task); the bootstrap is seeded;
- the best constant: the cheapest of the constant DO set-points evaluated on the same seeds, refined
  by the parabola through it and its two neighbours where it is inside the grid (``best_constant``);
- the verdict (``verdict``): a training whose CI of the saving against the best constant lies wholly
  below zero is a failed training (it lost to a constant it could have learned), not a finding about
  the algorithm; within the CI it is as good as the best constant; wholly above, better.
"""
from __future__ import annotations

import json

import numpy as np

from .settings import OBSERVATIONS

CI_LEVEL = 0.95
BOOTSTRAP_RESAMPLES = 5000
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


def verdict(low: float, high: float) -> str:
    """The verdict of a training from the CI [low, high] of its saving against the best constant [%]."""
    if not np.isfinite(high):
        return "one seed: no verdict"
    if high < 0:
        return "failed training"
    if low > 0:
        return "better than the best constant"
    return "as good as the best constant"


def group_of(ts) -> tuple:
    """The row a training belongs to: (algorithm, observation variant, handles)."""
    return ts.algo, ts.observation, ts.handles


def group_label(group) -> str:
    algo, obs, handles = group
    out = algo.upper() + ("" if obs == "paper" else f", {obs.replace('_', ' ')}")
    return out + ("" if handles == ("DO5",) else f", on {'+'.join(handles)}")


def frozen_records(study: dict, trainings, policy_arm, constants=CONSTANTS_G_M3, walls=None) -> tuple[list, dict]:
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
                "grid": {a: float(total[a].mean() / 1e3) for _, a in fixed}}
    records = []
    for group in dict.fromkeys(group_of(ts) for ts in trainings):
        mine = [ts for ts in trainings if group_of(ts) == group]
        cost = np.array([total[policy_arm(ts)] for ts in mine])  # (training seed, eval seed) [EUR]

        def saving(ref, cost=cost):
            return (100 * (total[ref][None, :] - cost) / total[ref][None, :]).mean(axis=1)

        rec = {"row": group_label(group), "algo": group[0], "observation": group[1], "handles": list(group[2]),
               "training_seeds": len(mine), "eval_seeds": int(cost.shape[1])}
        for name, x in (("cost_kEUR", cost.mean(axis=1) / 1e3), ("vs_operator_percent", saving("operator")),
                        ("vs_itpi_percent", saving("itpi_0d") if "itpi_0d" in total else None),
                        ("vs_best_constant_percent", saving(arm_best))):
            if x is None:
                continue
            rec[name], rec[f"{name}_low"], rec[f"{name}_high"] = iqm_ci(x)
        summaries = [e for ts in mine for e in study[policy_arm(ts)]["summary"]]
        rec["mean_DO_setpoint_g_m3"] = float(np.mean([study[policy_arm(ts)]["DO_setpoint"].mean() for ts in mine]))
        rec["EQI_kgPU_d"] = float(np.mean([e["EQI_kgPU_d"] for e in summaries]))
        rec["S_NH_violation_percent"] = float(np.mean([e["violations_percent"]["S_NH"] for e in summaries]))
        rec["verdict"] = verdict(rec["vs_best_constant_percent_low"], rec["vs_best_constant_percent_high"])
        w = [walls.get(ts.label(), np.nan) for ts in mine] if walls else [np.nan]
        rec["training_wall_min"] = float(np.nanmean(w) / 60) if np.isfinite(w).any() else float("nan")
        rec["training_days"], rec["n_envs"] = mine[0].days, mine[0].n_envs
        records.append(rec)
    return records, constant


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
               f"vs best constant ({constant['grid_best_arm'].split('_')[1]} g/m3) [%]", "mean DO [g/m3]",
               "EQI [kg PU/d]",
               "S_NH>4 [% time]", "verdict", "train wall [min]"]
    rows = [[r["row"] + f" ({r['training_seeds']} seeds)", _ci(r, "cost_kEUR", "{:.2f}"), _ci(r, "vs_operator_percent"),
             _ci(r, "vs_itpi_percent"), _ci(r, "vs_best_constant_percent"), f"{r['mean_DO_setpoint_g_m3']:.2f}",
             f"{r['EQI_kgPU_d']:.0f}", f"{r['S_NH_violation_percent']:.1f}", r["verdict"],
             f"{r['training_wall_min']:.1f}"] for r in records]
    for label, cost, vs_op, eqi, nh4 in reference.values():
        rows.append([label, f"{cost:.2f}", f"{vs_op:+.2f}", "", "", "", f"{eqi:.0f}", f"{nh4:.1f}", "", ""])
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
    """The blind rows: the constant each blind policy learned (``policy_setpoint(ts)`` [g O2/m3]) against
    the best constant; passed where every seed's is within ``SANITY_TOLERANCE_G_M3``."""
    out = []
    for rec in records:
        if rec["observation"] != "blind":
            continue
        mine = [ts for ts in trainings if ts.algo == rec["algo"] and ts.observation == "blind"
                and list(ts.handles) == rec["handles"]]
        learned = [float(policy_setpoint(ts)) for ts in mine]
        err = [abs(x - constant["setpoint_g_m3"]) for x in learned]
        out.append({"row": rec["row"], "learned_setpoints_g_m3": learned,
                    "best_constant_g_m3": constant["setpoint_g_m3"], "max_error_g_m3": max(err),
                    "passed": bool(max(err) <= SANITY_TOLERANCE_G_M3)})
    return out


SANITY_TOLERANCE_G_M3 = 0.05
"""A blind policy must find the best constant set-point within this [g O2/m3]."""
VARIANTS = tuple(OBSERVATIONS)


def as_json(records, constant, sanity) -> str:
    return json.dumps({"rows": records, "best_constant": constant, "sanity_floor": sanity}, indent=1)


__all__ = ["iqm", "iqm_ci", "best_constant", "verdict", "frozen_records", "frozen_table", "reference_rows",
           "sanity_floor", "group_of", "group_label", "CONSTANTS_G_M3", "SANITY_TOLERANCE_G_M3", "CI_LEVEL",
           "as_json"]
