"""Pure functions of the loaded runs: the comparison table's rows and the findings."""
from __future__ import annotations

import numpy as np

from plant.influent import STEPS_PER_DAY
from plant.scenarios import WeatherWeek

from .settings import ComparisonSettings, ScenarioWindow

COST_TERMS = (("cost_EUR_d", "cost_EUR"), ("energy_EUR_d", "energy_EUR"), ("sludge_EUR_d", "sludge_EUR"),
              ("fines_EUR_d", "fines_EUR"))
"""(the table's mean per day, the run's per-step cost term it sums)."""


def scenario_title(sw: ScenarioWindow) -> str:
    """'rain week' or 'random 28 d'."""
    if isinstance(sw.source, WeatherWeek):
        return f"{sw.source.weather} week" + ("" if sw.days == 7 else f" ({sw.days:g} d)")
    return f"random {sw.days:g} d"


def per_step(res, name: str) -> np.ndarray:
    """A named trace with one value per step (a sample trace without its last sample)."""
    x = np.asarray(res.trace(name), float)
    return x[:res.n_steps]


def decision_times_s(res) -> np.ndarray:
    """Solve times of the decisions (an NMPC's IPOPT solve), else the whole decision's time [s]; one
    value per decision."""
    for name in ("solve_time_s", "decision_time_s"):
        x = res.infos.get(name)
        if x is not None and np.isfinite(x).any():
            return x[np.isfinite(x)]
    return np.array([np.nan])


def summary_rows(settings: ComparisonSettings, results: dict) -> list[dict]:
    """One row per (scenario, controller): costs per day over the window, the BSM1 criteria over it,
    mean KLa5 and S_O,5, decision times and fallbacks."""
    rows = []
    for s in settings.scenario_keys:
        for c in settings.controller_keys:
            r = results[(s, c)]
            days = r.n_steps / STEPS_PER_DAY
            ev = r.meta["evaluation"]
            dt = decision_times_s(r)
            n_decisions = int(np.isfinite(r.infos["decision_time_s"]).sum()) if "decision_time_s" in r.infos \
                else r.n_steps
            rows.append({"scenario": s, "scenario_title": scenario_title(settings.scenario(s)), "controller": c,
                         "label": settings.label(c), "days": days,
                         **{k: float(np.sum(r.steps[step]) / days) for k, step in COST_TERMS},
                         "OCI": ev["OCI"], "EQI_kgPU_d": ev["EQI_kgPU_d"],
                         "S_NH_violation_percent": ev["violations"]["S_NH"]["percent_of_time"],
                         "N_tot_violation_percent": ev["violations"]["N_tot"]["percent_of_time"],
                         "N_tot_limit_g_m3": ev["violations"]["N_tot"]["limit"],
                         "S_NH_limit_g_m3": ev["violations"]["S_NH"]["limit"],
                         "mean_KLa5_1_d": float(per_step(r, "KLa5").mean()),
                         "mean_S_O5_g_m3": float(per_step(r, "tank5.S_O").mean()),
                         "mean_DO_setpoint_g_m3": float(per_step(r, "DO5_setpoint_g_m3").mean()),
                         "median_decision_ms": float(np.nanmedian(dt) * 1e3),
                         "p95_decision_ms": float(np.nanpercentile(dt, 95) * 1e3),
                         "decisions": n_decisions, "fallbacks": int(r.meta.get("n_fallbacks", 0))})
    return rows


def _row(rows, s, c) -> dict:
    return next(r for r in rows if r["scenario"] == s and r["controller"] == c)


def findings(settings: ComparisonSettings, rows: list[dict], pred: dict | None) -> list[str]:
    """Where each controller wins and loses, from the numbers (no claim that they do not show)."""
    out = []
    base = settings.baseline
    base_label = settings.label(base)
    for s in settings.scenario_keys:
        rs = sorted((r for r in rows if r["scenario"] == s), key=lambda r: r["cost_EUR_d"])
        ref = _row(rows, s, base)
        out.append(f"{ref['scenario_title']}: cheapest first: " + ", ".join(
            f"{r['label']} {r['cost_EUR_d']:.0f} EUR/d"
            + ("" if r["controller"] == base else f" ({100 * (r['cost_EUR_d'] / ref['cost_EUR_d'] - 1):+.1f} %)")
            for r in rs) + f" (in % against the {base_label}).")
    nmpcs = [c for c in settings.controller_keys if settings.is_nmpc(c)]
    for c in nmpcs:
        rs = [r for r in rows if r["controller"] == c]
        out.append(f"{settings.label(c)}: solve time median {np.median([r['median_decision_ms'] for r in rs]):.0f} ms, "
                   f"worst 95th percentile {max(r['p95_decision_ms'] for r in rs):.0f} ms; fallbacks "
                   f"{sum(r['fallbacks'] for r in rs)} in {sum(r['decisions'] for r in rs)} decisions.")
    for s in settings.scenario_keys:
        rs = {r["controller"]: r for r in rows if r["scenario"] == s}
        best = min(rs.values(), key=lambda r: r["EQI_kgPU_d"])
        out.append(f"{best['scenario_title']}: best effluent quality (lowest EQI) {best['label']} "
                   f"{best['EQI_kgPU_d']:.0f} kg PU/d; " + ", ".join(
                       f"{r['label']} {r['EQI_kgPU_d']:.0f}" for c, r in rs.items() if c != best["controller"]) + ".")
    if nmpcs and base not in nmpcs:
        c = "nmpc_perfect" if "nmpc_perfect" in nmpcs else nmpcs[0]
        diffs = {s: (_row(rows, s, c), _row(rows, s, base)) for s in settings.scenario_keys}
        text = (f"BSM1 OCI (energy and sludge, no fines) of {settings.label(c)} against the {base_label}: " + ", ".join(
            f"{a['scenario_title']} {100 * (a['OCI'] / b['OCI'] - 1):+.1f} %" for a, b in diffs.values()))
        if all(a["OCI"] > b["OCI"] and a["fines_EUR_d"] < b["fines_EUR_d"] for a, b in diffs.values()):
            text += "; in every scenario its fines are lower and its OCI higher: it buys lower fines with energy"
        out.append(text + ".")
    if pred:
        r = pred["rows"]
        out.append(f"NMPC prediction model against the full plant ({len(r)} plans of "
                   f"{pred['horizon_d'] * 24:g} h, perfect forecast, {pred['scenario']}): RMS error of the effluent "
                   f"S_NH {np.mean([x['rmse_S_NH_g_m3'] for x in r]):.2f} g/m3 (mean level "
                   f"{np.mean([x['mean_S_NH_g_m3'] for x in r]):.2f}), N_tot "
                   f"{np.mean([x['rmse_N_tot_g_m3'] for x in r]):.2f} g/m3 (mean "
                   f"{np.mean([x['mean_N_tot_g_m3'] for x in r]):.1f}); cost over the horizon "
                   + ", ".join(f"{100 * x['cost_rel_err']:+.1f} %" for x in r) + " (predicted against realised).")
    return out


__all__ = ["summary_rows", "findings", "scenario_title", "per_step", "decision_times_s", "COST_TERMS"]
