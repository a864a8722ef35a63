"""Pure functions of the loaded runs: the comparison table's rows and the findings."""
from __future__ import annotations

import numpy as np

from controllers.nmpc import ESTIMATED_SIGNALS
from plant.economics.cost import mean_price_paid_EUR_kWh
from plant.inputs.influent import STEPS_PER_DAY
from plant.inputs.scenarios import WeatherWeek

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


def mean_price_paid(res, cost) -> float:
    """Mean energy price paid [EUR/kWh] of a run (its energy bill over its energy used); a run stored
    without its energy series (made before they were recorded, always under a flat price) paid that price."""
    if "energy_kWh" not in res.steps and cost.flat_price_EUR_kWh is not None:
        return float(cost.flat_price_EUR_kWh)
    return mean_price_paid_EUR_kWh(res.steps)


def summary_rows(settings: ComparisonSettings, results: dict) -> list[dict]:
    """One row per (scenario, controller): costs per day over the window, the mean energy price paid,
    the BSM1 criteria over it, mean KLa5 and S_O,5, decision times and fallbacks."""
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
                         "mean_price_paid_EUR_kWh": mean_price_paid(r, settings.cost),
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


def oracle_twin(settings: ComparisonSettings, key: str) -> str | None:
    """The controller of ``settings`` that differs from the estimating NMPC ``key`` only in planning
    from the true state (the oracle), or None (``key`` is not an estimating NMPC, or has no twin)."""
    s = settings.controller(key)
    if s.name != "nmpc" or s.kwargs.get("state_source") != "ekf":
        return None
    want = dict(s.kwargs, state_source="oracle")
    return next((c for c in settings.controller_keys
                 if settings.controller(c).name == "nmpc" and settings.controller(c).kwargs == want), None)


def estimation_errors(res, names=ESTIMATED_SIGNALS) -> dict:
    """{name: (bias, RMS error)} [g/m3] of an estimating NMPC's estimates (``estimate.<name>`` per
    decision) against the true values at the same times (the kept traces)."""
    out = {}
    for name in names:
        est = res.infos.get(f"estimate.{name}")
        if est is None:
            continue
        true = per_step(res, name)
        ok = np.isfinite(est)
        err = est[ok] - true[ok]
        out[name] = (float(err.mean()), float(np.sqrt(np.mean(err ** 2))))
    return out


def estimator_rows(settings: ComparisonSettings, results: dict, rows: list[dict]) -> list[dict]:
    """Per scenario and estimating NMPC with an oracle twin: what planning from the estimate instead of
    the true state changes (cost, EQI, violation time, decision time) and the estimation errors."""
    out = []
    for c in settings.controller_keys:
        twin = oracle_twin(settings, c)
        if twin is None:
            continue
        for s in settings.scenario_keys:
            e, o = _row(rows, s, c), _row(rows, s, twin)
            res = results[(s, c)]
            out.append({
                "scenario": s, "scenario_title": e["scenario_title"], "controller": c, "oracle": twin,
                "label": e["label"], "oracle_label": o["label"],
                "cost_EUR_d": e["cost_EUR_d"], "oracle_cost_EUR_d": o["cost_EUR_d"],
                "cost_change_percent": 100 * (e["cost_EUR_d"] / o["cost_EUR_d"] - 1),
                "EQI_kgPU_d": e["EQI_kgPU_d"], "oracle_EQI_kgPU_d": o["EQI_kgPU_d"],
                "S_NH_violation_percent": e["S_NH_violation_percent"],
                "oracle_S_NH_violation_percent": o["S_NH_violation_percent"],
                "N_tot_violation_percent": e["N_tot_violation_percent"],
                "oracle_N_tot_violation_percent": o["N_tot_violation_percent"],
                "median_solve_ms": e["median_decision_ms"],
                "median_decision_with_estimator_ms": float(np.nanmedian(res.infos["decision_time_s"]) * 1e3),
                "p95_decision_with_estimator_ms": float(np.nanpercentile(res.infos["decision_time_s"], 95) * 1e3),
                "estimator_rejected": _last_count(res, "estimator_rejected"),
                "estimator_reinitialised": _last_count(res, "estimator_reinitialised"),
                "estimation_errors_g_m3": estimation_errors(res)})
    return out


def _last_count(res, name: str) -> int:
    """The final value of a running count the controller reports per decision (0 if it does not)."""
    x = res.infos.get(name)
    return 0 if x is None or not np.isfinite(x).any() else int(np.nanmax(x))


def _row(rows, s, c) -> dict:
    return next(r for r in rows if r["scenario"] == s and r["controller"] == c)


def findings(settings: ComparisonSettings, rows: list[dict], pred: dict | None,
             est: list[dict] | None = None) -> list[str]:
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
    for r in (est or []):
        errs = r["estimation_errors_g_m3"]
        worst = max(errs, key=lambda n: errs[n][1]) if errs else None
        out.append(f"{r['scenario_title']}: {r['label']} against {r['oracle_label']}: cost "
                   f"{r['cost_change_percent']:+.2f} %, EQI {r['EQI_kgPU_d'] - r['oracle_EQI_kgPU_d']:+.0f} kg PU/d, "
                   f"S_NH > limit {r['S_NH_violation_percent'] - r['oracle_S_NH_violation_percent']:+.1f} points of "
                   "time" + (f"; largest RMS estimation error {worst} {errs[worst][1]:.3g} g/m3 (bias "
                             f"{errs[worst][0]:+.3g})" if worst else "")
                   + f"; decision with the estimator median {r['median_decision_with_estimator_ms']:.0f} ms.")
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


__all__ = ["mean_price_paid", "summary_rows", "findings", "estimator_rows", "estimation_errors", "oracle_twin",
           "scenario_title", "per_step", "decision_times_s", "COST_TERMS"]
