"""The study's analysis: pure functions of the loaded study (no files, no plotting).

``findings`` checks each of the paper's findings (Hernandez-del-Olmo et al., its figures and text) on
our runs by a stated rule; ``summary_table`` gives the two-year totals per arm.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from controllers.itpi import features_many
from plant.inputs.influent import STEPS_PER_DAY

from ..setups.itpi import PAPER_ARMS, instruction_days_of, label_of, shares_of

YEAR_D = 365


def periods(days: int) -> dict:
    """Names of the study's halves and whole: the paper's years for a two-year run, else halves."""
    if days == 2 * YEAR_D:
        return {"first": "the first year", "second": "the second year", "whole": "two-year",
                "whole_span": "two years", "mid": "one year"}
    return {"first": "the first half", "second": "the second half", "whole": f"{days}-day",
            "whole_span": f"{days} days", "mid": f"{days // 2} days"}


def windows_d(days: int) -> tuple:
    """The three windows of the moving-average figure: first half, around the middle, the end [d]."""
    h, w = days / 2, days / 24
    if days == 2 * YEAR_D:
        names = ("first year", "around one year", "near two years")
    else:
        names = ("first half", "around the middle", "near the end")
    return ((0, round(h), names[0]), (round(h - w), round(h + w), names[1]), (round(days - 2 * w), days, names[2]))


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
            **{f"{k}_share_percent": (100 * v, 0.0) for k, v in shares_of(d).items()},
        })
    return rows




TABLE_FIELDS = ("total_cost_kEUR", "saving_kEUR", "saving_percent", "saving_year2_kEUR", "energy_kEUR",
                "sludge_kEUR", "fines_kEUR", "EQI_kgPU_d", "S_NH_violation_percent",
                "N_tot_violation_percent", "mean_DO_setpoint_g_m3", "energy_share_percent",
                "sludge_share_percent", "fines_share_percent")


def write_table_csv(rows: list[dict], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    head = ["setting", "n_seeds"] + [f"{f}_{m}" for f in TABLE_FIELDS for m in ("mean", "sd")]
    lines = [",".join(head)]
    for r in rows:
        vals = [r["setting"], str(r["n_seeds"])] + [f"{v:.6g}" for f in TABLE_FIELDS for v in r[f]]
        lines.append(",".join(vals))
    path.write_text("\n".join(lines) + "\n")


def _instructed_ahead(study: dict, days: int, c: dict) -> dict | None:
    """Finding 1: every instructed agent ends ahead of the non-instructed one."""
    pn, instructed, total, n_seeds = c["pn"], c["instructed"], c["total"], c["n_seeds"]
    if "itpi_0d" in study and instructed:
        ahead = {s: int(np.sum(total[s] < total["itpi_0d"])) for s in instructed}
        diff = {s: float(np.mean(total["itpi_0d"] - total[s])) for s in instructed}
        all_ahead = all(v == n_seeds for v in ahead.values())
        mean_ahead = all(v > 0 for v in diff.values())
        half = study["operator"]["cost_EUR"].shape[-1] // 2
        y2 = {s: float(np.mean(study["itpi_0d"]["cost_EUR"][:, half:].sum(axis=-1)
                               - study[s]["cost_EUR"][:, half:].sum(axis=-1))) for s in instructed}
        return dict(
            paper="Every instructed agent ends the two years ahead of the non-instructed one.",
            status="reproduced" if all_ahead else "partly" if mean_ahead else "not reproduced",
            ours=f"{pn['whole'].capitalize()} cost below the non-instructed agent's by " + "; ".join(
                f"{label_of(s)}: {diff[s]:+.0f} EUR ({ahead[s]}/{n_seeds} seeds)" for s in instructed)
                 + f". Of that, {pn['second']}, when every agent acts itself, contributes " + ", ".join(
                f"{y2[s]:+.0f}" for s in instructed) + " EUR in the same order: the lead is mostly the "
                 "days spent copying the operator.")
    return None


def _order_at_two_years(study: dict, days: int, c: dict) -> dict | None:
    """Finding 2: order at almost two years (yearly moving average at the end)."""
    paper_groups = [{"itpi_180d", "itpi_270d", "itpi_365d"}, {"itpi_90d", "itpi_30d"}, {"itpi_0d", "operator"}]
    ranked_settings = [s for s in PAPER_ARMS if s in study]
    end_avg = {s: float(yearly_moving_average(daily(study[s]["cost_EUR"]))[:, -1].mean()) for s in ranked_settings}
    order = sorted(ranked_settings, key=end_avg.get)
    groups = [set(order[:3]), set(order[3:5]), set(order[5:])]
    if len(order) == 7:
        status = ("reproduced" if groups == paper_groups else
                  "partly" if set(order[:5]) == paper_groups[0] | paper_groups[1] else "not reproduced")
        return dict(
            paper="At almost two years the order is 180/270/365 d best, then 90 and 30 d, then no "
                  "instruction and the operator (yearly moving average of the cost).",
            status=status,
            ours=f"Order of the yearly moving average at day {days}, lowest first (EUR/d, mean over seeds): "
                 + ", ".join(f"{label_of(s)} {end_avg[s]:.2f}" for s in order) + ".")
    return None


def _first_year_savings_kept(study: dict, days: int, c: dict) -> dict | None:
    """Finding 3: the non-instructed agent loses part of its first-year savings in the second year."""
    pn = c["pn"]
    if "itpi_0d" in study:
        sav = saving_vs_operator(study, "itpi_0d")
        y1, y2 = sav[:, days // 2 - 1], sav[:, -1]
        m1, m2 = float(y1.mean()), float(y2.mean())
        status = ("reproduced" if m1 > 0 and m2 < m1 and m2 > 0 else
                  "partly" if m1 > 0 and m2 < m1 else "not reproduced")
        why = "" if m1 > 0 else f" It saved nothing in {pn['first']}, so there were no savings to lose."
        return dict(
            paper="The non-instructed agent loses part of its first-year savings in the second year.",
            status=status,
            ours=f"Cumulative saving of the non-instructed agent against the operator: {m1:+.0f} EUR after "
                 f"{pn['mid']}, {m2:+.0f} EUR after {pn['whole_span']} (mean over seeds; per seed "
                 f"{', '.join(f'{a:+.0f}/{b:+.0f}' for a, b in zip(y1, y2, strict=True))})." + why)
    return None


def _worse_after_instruction(study: dict, days: int, c: dict) -> dict | None:
    """Finding 4: just after the instruction ends the more-instructed agents briefly do worse than the
    operator."""
    instructed, n_seeds = c["instructed"], c["n_seeds"]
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
            later = (diff[:, after:after + n_later * after].sum(axis=-1) / n_later if n_later
                     else np.full_like(first, np.nan))
            res[s] = (float(first.mean()), int(np.sum(first > 0)), float(np.mean(later)))
        worse = [s for s in late if res[s][0] > 0]
        brief = [s for s in worse if not res[s][2] >= res[s][0]]
        return dict(
            paper="Just after the instruction ends, the more-instructed agents briefly do worse than the operator.",
            status="reproduced" if len(brief) == len(late) else "partly" if worse else "not reproduced",
            ours=f"Extra cost over the operator in the {after / STEPS_PER_DAY:.3g} days after the instruction "
                 "ends, and in an average later period of the same length: " + "; ".join(
                f"{label_of(s)}: {res[s][0]:+.0f} EUR (worse in {res[s][1]}/{n_seeds} seeds), later "
                f"{res[s][2]:+.0f} EUR" for s in late) + ". 'Briefly' holds where the first period is "
                 "worse than the later ones; otherwise the agent simply stays worse ('partly').")
    return None


def _headline_saving(study: dict, days: int, c: dict) -> dict | None:
    """Finding 5: headline: do the agents save against the operator at all?."""
    pn, agents, total = c["pn"], c["agents"], c["total"]
    if agents:
        pct = {s: 100 * float(np.mean((total["operator"] - total[s]) / total["operator"])) for s in agents}
        saving = [s for s in agents if pct[s] > 0]
        return dict(
            paper="The agents save operation cost against the operator over two years (the paper's Fig. 10).",
            status="reproduced" if len(saving) == len(agents) else "partly" if saving else "not reproduced",
            ours=f"{pn['whole'].capitalize()} saving against the operator: " + ", ".join(
                f"{label_of(s)} {pct[s]:+.2f} %" for s in agents) + ".")
    return None


FINDINGS = (_instructed_ahead, _order_at_two_years, _first_year_savings_kept, _worse_after_instruction,
            _headline_saving)
"""The checks, one per finding of the paper, in its order."""


def findings(study: dict, days: int) -> list[dict]:
    """The paper's findings checked on our runs, each by a stated rule (``FINDINGS``)."""
    agents = [s for s in study if instruction_days_of(s) is not None]
    c = {"pn": periods(days), "agents": agents, "instructed": [s for s in agents if instruction_days_of(s) > 0],
         "total": {s: study[s]["cost_EUR"].sum(axis=-1) for s in study}}
    c["n_seeds"] = len(c["total"]["operator"])
    return [f for f in (check(study, days, c) for check in FINDINGS) if f is not None]


def behaviour(study: dict, days: int, actions_g_m3: tuple) -> list[str]:
    """How often each controller used each of ``actions_g_m3`` (the agent's set-points) in the second
    year, dry versus wet weather."""
    ACTIONS_G_M3 = tuple(actions_g_m3)
    half = (days // 2) * STEPS_PER_DAY
    sps = "/".join(f"{a:.2f}" for a in ACTIONS_G_M3)
    lines = [f"Share of {periods(days)['second']}'s time at the set-points {sps} g/m3, on dry days and on rain or "
             "storm days (all seeds pooled):"]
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



def greedy_map(weights, settings, first_g_m3: np.ndarray, o2_g_m3: np.ndarray, t_d: float = 0.5) -> np.ndarray:
    """The greedy action index over a grid (first signal x O2, both [g/m3]) for Q weights (actions x
    features); for an agent whose state holds the hour of day, at the time of day ``t_d`` [d] (noon)."""
    w = np.asarray(weights, float)
    phi = features_many(first_g_m3.ravel(), o2_g_m3.ravel(), settings, t_d if settings.hour_of_day else None)
    return np.argmin(phi @ w.T, axis=1).reshape(first_g_m3.shape)


def policy_summary(study: dict, settings) -> list[dict]:
    """What each agent learned, at the end of each year (each snapshot): per arm and snapshot time,
    pooled over seeds --
    q_spread_EUR: median over the year's visited states of max_a Q - min_a Q (the snapshot's weights);
    td_sd_EUR: standard deviation of the TD error over the same year;
    nh4_sensitive_percent: share of visited states whose greedy action changes when the first signal
    (NH4) is replaced by its median over the year, O2 kept -- does the agent act on NH4?;
    actions_percent: share of visited states at which each action is greedy."""
    agent = settings.agent_settings()
    if agent is None:
        return []
    first, o2 = agent.signals
    out = []
    for arm, d in study.items():
        if instruction_days_of(arm) is None or "td_error_EUR" not in d:
            continue
        times = sorted({float(t) for snaps in d["snapshots"] for t in snaps})
        start = 0.0
        for t in times:
            a, b = int(round(start * STEPS_PER_DAY)), int(round(t * STEPS_PER_DAY))
            spreads, sens, greedy, tds = [], [], [], []
            for seed, snaps in enumerate(d["snapshots"]):
                if f"{t:g}" not in snaps:
                    continue
                w = np.asarray(snaps[f"{t:g}"]["weights_EUR"], float)
                x1, x2 = d["traces"][first][seed, a:b], d["traces"][o2][seed, a:b]
                at_d = np.arange(a, a + x1.size) / STEPS_PER_DAY if agent.hour_of_day else None
                phi = features_many(x1, x2, agent, at_d)
                q = phi @ w.T
                spreads.append(q.max(axis=1) - q.min(axis=1))
                g = np.argmin(q, axis=1)
                greedy.append(g)
                phi_med = features_many(np.full_like(x1, np.median(x1)), x2, agent, at_d)
                sens.append(g != np.argmin(phi_med @ w.T, axis=1))
                tds.append(d["td_error_EUR"][seed, a:b])
            if not spreads:
                continue
            td = np.concatenate(tds)
            g = np.concatenate(greedy)
            out.append({"setting": arm, "label": label_of(arm), "t_d": t, "from_d": start,
                        "q_spread_EUR": float(np.median(np.concatenate(spreads))),
                        "td_sd_EUR": float(np.nanstd(td)),
                        "nh4_sensitive_percent": float(100 * np.mean(np.concatenate(sens))),
                        "actions_percent": [float(100 * np.mean(g == k)) for k in range(len(agent.actions_g_m3))]})
            start = t
    return out
