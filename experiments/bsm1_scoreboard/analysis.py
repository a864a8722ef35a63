"""The scoreboard's numbers from the stored runs only: per row and weather the BSM1 evaluation over
the weather file's days 7-14, the cost per cost form, the change against the default row, the
Pareto front of EQI against OCI and the published numbers of the default row.

Every field's name carries its unit (``FIELDS``: name -> unit); with several noise seeds a field is
the mean over the seeds and ``<name>__sd`` its standard deviation."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from plant.inputs.influent import STEPS_PER_DAY

from ..core.store import Store, settings_key
from ..setups.literature import CROLL_2023, CROLL_2023_TD3_AE_PE_PERCENT
from .run import MissingRunError, failures_path
from .settings import DEFAULT_ROW, PROTOCOL_DAYS, PUBLISHED_CASE, WEATHERS, ScoreboardSettings, itpi_training_run

REFERENCE = Path(__file__).resolve().parents[1] / "data" / "bsm1_reference.json"
LIMITED = ("S_NH", "N_tot", "COD_tot", "TSS", "BOD5")
"""The effluent limits of BSM1 (``plant.bsm1.evaluation``: violations of each)."""
BASE_FIELDS = {
    "EQI_kgPU_d": "kg PU/d", "OCI": "- (BSM1 operational cost index)", "AE_kWh_d": "kWh/d", "PE_kWh_d": "kWh/d",
    "ME_kWh_d": "kWh/d", "SP_kgSS_d": "kg SS/d",
    **{f"violation_{k}_percent_of_time": "% of time" for k in LIMITED},
    **{f"violation_{k}_events": "number of events" for k in LIMITED},
    "p95_S_NH_gN_m3": "g N/m3", "p95_N_tot_gN_m3": "g N/m3", "p95_TSS_gSS_m3": "g SS/m3",
}
MAIN_FIELDS = ("EQI_kgPU_d", "OCI", "AE_kWh_d", "violation_S_NH_percent_of_time", "violation_N_tot_percent_of_time")


def cost_field(form: str) -> str:
    return f"cost_{form}_EUR_d"


def fields(settings: ScoreboardSettings) -> dict:
    """{field: unit} of every number of a scoreboard entry."""
    return {**BASE_FIELDS, **{cost_field(f): "EUR/d" for f in settings.cost_forms}}


def entry(result, settings: ScoreboardSettings) -> dict:
    """The numbers of one stored weather run (its evaluation covers the weather file's days 7-14)."""
    ev = result.meta["evaluation"]
    out = {"EQI_kgPU_d": ev["EQI_kgPU_d"], "OCI": ev["OCI"], "AE_kWh_d": ev["AE_kWh_d"], "PE_kWh_d": ev["PE_kWh_d"],
           "ME_kWh_d": ev["ME_kWh_d"], "SP_kgSS_d": ev["SP_sludge_for_disposal_kg_d"]}
    for k in LIMITED:
        out[f"violation_{k}_percent_of_time"] = ev["violations"][k]["percent_of_time"]
        out[f"violation_{k}_events"] = ev["violations"][k]["occurrences"]
    p = ev["percentile95"]
    out.update(p95_S_NH_gN_m3=p["S_NH"], p95_N_tot_gN_m3=p["N_tot"], p95_TSS_gSS_m3=p["TSS"])
    n = len(result.steps["cost_EUR"])
    k0 = n - int(round(settings.days / 2 * STEPS_PER_DAY))
    for i, form in enumerate(settings.cost_forms):
        per_step = np.asarray(result.steps[f"{i}.cost_EUR"])[k0:]
        out[cost_field(form)] = float(per_step.sum() / (settings.days / 2))
    return {k: float(v) for k, v in out.items()}


def published(weather: str, sensors: str, reference=REFERENCE) -> dict | None:
    """The published numbers of the BSM1 default (``bsm1_reference.json``) in the scoreboard's fields,
    for the sensor sets that have a published case (else None)."""
    case = PUBLISHED_CASE.get(sensors)
    if case is None:
        return None
    r = json.loads(reference.read_text())["closed_loop_performance"][weather][case]

    def v(node):
        return float(node["value"] if isinstance(node, dict) else node)
    out = {"EQI_kgPU_d": v(r["EQI_kgPU_d"]), "OCI": v(r["OCI"]), "AE_kWh_d": v(r["AE_kWh_d"]),
           "PE_kWh_d": v(r["PE_kWh_d"]), "ME_kWh_d": v(r["ME_kWh_d"]), "SP_kgSS_d": v(r["SP_sludge_for_disposal_kg_d"])}
    for k in LIMITED:
        out[f"violation_{k}_percent_of_time"] = v(r["violations"][k]["percent_of_time"])
        out[f"violation_{k}_events"] = v(r["violations"][k]["occurrences"])
    p = r["percentile95"]
    out.update(p95_S_NH_gN_m3=v(p["S_NH"]), p95_N_tot_gN_m3=v(p["N_tot"]), p95_TSS_gSS_m3=v(p["TSS"]))
    return out


def pareto(points: dict) -> set:
    """The names whose (EQI, OCI) no other point beats on both (lower is better; ties do not beat)."""
    front = set()
    for a, (ea, oa) in points.items():
        if not any(eb <= ea and ob <= oa and (eb < ea or ob < oa) for b, (eb, ob) in points.items() if b != a):
            front.add(a)
    return front


def collect(settings: ScoreboardSettings, store: Store) -> dict:
    """The scoreboard as data (what ``scoreboard.json`` holds): settings key, fields with units, and per
    weather and row the numbers, the change against the default row [%], the Pareto flag, or the
    failure (message and simulated time); the default row's published numbers."""
    fpath = failures_path(settings, store)
    failures = json.loads(fpath.read_text()) if fpath.is_file() else {}
    units = fields(settings)
    out = {"settings_key": settings_key(settings), "sensors": settings.sensors, "noise_seeds": settings.noise_seeds,
           "days": settings.days, "evaluated_days": [settings.days / 2, settings.days], "fields": units,
           "weathers": {}}
    for w in settings.weathers:
        rows = {}
        for r in settings.rows:
            per_seed, failed = [], []
            for s in settings.seeds:
                rs = settings.weather_run(r, w, s)
                res = store.load(rs)
                if res is not None:
                    per_seed.append(entry(res, settings))
                elif f"{r.name}/{w}/{s}" in failures:
                    failed.append(failures[f"{r.name}/{w}/{s}"])
                else:
                    raise MissingRunError(f"run {rs.label} is not stored in {store.root}; run the scoreboard "
                                          "without --plot-only first")
            node = {"label": r.label, "controller": r.controller.describe(),
                    "settings_key": settings_key(settings.weather_run(r, w, 0))}
            if failed:
                node.update(status="failed", message=failed[0]["message"], failed_at_t_d=failed[0]["t_d"])
            else:
                node["status"] = "ok"
                node["values"] = {k: float(np.mean([e[k] for e in per_seed])) for k in units}
                if len(per_seed) > 1:
                    node["values"].update({f"{k}__sd": float(np.std([e[k] for e in per_seed], ddof=1)) for k in units})
            rows[r.name] = node
        ok = {n: x for n, x in rows.items() if x["status"] == "ok"}
        front = pareto({n: (x["values"]["EQI_kgPU_d"], x["values"]["OCI"]) for n, x in ok.items()})
        base = ok.get(DEFAULT_ROW)
        for n, x in ok.items():
            x["pareto"] = n in front
            if base is not None:
                x["change_vs_default_percent"] = {
                    k: (100.0 * (x["values"][k] / base["values"][k] - 1.0) if base["values"][k] != 0 else None)
                    for k in units}
        pub = (published(w, settings.sensors) if DEFAULT_ROW in rows and settings.days == PROTOCOL_DAYS
               else None)  # the published protocol only
        out["weathers"][w] = {"rows": rows, "published_default": pub}
    return out


HANDLE_PAIRS = (("default", "default_3"), ("operator", "operator_3"), ("abac", "abac_3"), ("abac_ff", "abac_ff_3"),
                ("nmpc_oracle", "nmpc_multi_oracle"), ("nmpc_ekf", "nmpc_multi_ekf"))
"""(one handle, every handle) pairs of rows: a controller on the tank-5 DO set-point and on tanks 3-5 (the
NMPC also on Q_a)."""
WORTH_FIELDS = ("AE_kWh_d", "PE_kWh_d", "EQI_kgPU_d", "OCI", "violation_S_NH_percent_of_time")


def handles_worth(data: dict) -> list:
    """What the other handles are worth to each controller with both rows on this scoreboard: per pair
    and weather the every-handle row's AE, PE, EQI, OCI and S_NH violation time against its one-handle
    row's, as {pair, labels, weather, values: {field: (one, every, change [%] or points)}}."""
    out = []
    for one, every in HANDLE_PAIRS:
        for w, node in data["weathers"].items():
            a, b = node["rows"].get(one), node["rows"].get(every)
            if not (a and b and a["status"] == b["status"] == "ok"):
                continue
            values = {}
            for k in WORTH_FIELDS:
                x, y = a["values"][k], b["values"][k]
                values[k] = (x, y, (y - x) if k.startswith("violation") else 100.0 * (y / x - 1.0))
            out.append({"pair": [one, every], "labels": [a["label"], b["label"]], "weather": w, "values": values})
    return out


TARGET_PUBLISHED_REL = 1e-3
"""The default row against the published noisy case: EQI and OCI within this relative error."""
TARGET_CPU_MIN = 90.0
"""The whole scoreboard in at most 45 min on 2 cores: at most 90 min of CPU over its runs."""


def in_weathers(weathers) -> str:
    """Where a verdict holds, naming the weathers it saw: 'in every weather' where the scoreboard ran all
    of ``WEATHERS``, else e.g. 'in dry weather (rain, storm not measured)'."""
    missing = [w for w in WEATHERS if w not in weathers]
    if not missing:
        return "in every weather"
    return f"in {', '.join(weathers)} weather ({', '.join(missing)} not measured)"


def _rows_of(settings, data, pick) -> list:
    return [r for r in settings.rows if pick(r) and all(data["weathers"][w]["rows"][r.name]["status"] == "ok"
                                                         for w in settings.weathers)]


def literature_targets(settings: ScoreboardSettings, data: dict, base_ok: bool) -> list:
    """The deep-RL policies acting on several handles (``sb3`` rows whose policy sets more than the tank-5
    DO): their AE + PE change against the default per weather, beside the published TD3's
    (``CROLL_2023_TD3_AE_PE_PERCENT``); met where it is at least as large a saving in every weather at no
    more S_NH violation time than the default's (the published agent saved energy while treating the
    water: a policy that saves it by not nitrifying has not reproduced it). EQI is shown beside."""
    picked = [r for r in settings.rows if r.controller.name == "sb3" and r.do_tanks != (5,)] if base_ok else []
    out = []
    for r in _rows_of(settings, data, lambda q: q in picked):
        parts, met = [], True
        for w in settings.weathers:
            v, b = data["weathers"][w]["rows"][r.name]["values"], data["weathers"][w]["rows"][DEFAULT_ROW]["values"]
            ours, base = v["AE_kWh_d"] + v["PE_kWh_d"], b["AE_kWh_d"] + b["PE_kWh_d"]
            change = 100.0 * (ours / base - 1.0)
            nh, nh_b = v["violation_S_NH_percent_of_time"], b["violation_S_NH_percent_of_time"]
            met &= change <= CROLL_2023_TD3_AE_PE_PERCENT and nh <= nh_b
            parts.append(f"{w}: AE + PE {ours:.0f} against {base:.0f} kWh/d ({change:+.1f} %), S_NH violated "
                         f"{nh:.1f} against {nh_b:.1f} % of the time, EQI {v['EQI_kgPU_d']:.0f} against "
                         f"{b['EQI_kgPU_d']:.0f} kg PU/d")
        out.append({"target": f"{r.label}: AE + PE at least {-CROLL_2023_TD3_AE_PE_PERCENT:g} % below the default "
                              f"{in_weathers(settings.weathers)} at no more S_NH violation time, as the published "
                              "TD3's "
                              f"({CROLL_2023})",
                    "measured": "; ".join(parts), "met": bool(met)})
    return out


def targets(settings: ScoreboardSettings, data: dict, store: Store) -> list:
    """The issue's targets, measured on this scoreboard: [{target, measured, met}] (met None where the
    scoreboard lacks what the target needs, e.g. no ABAC row). ``data``: ``collect``'s."""
    out = []
    ws = settings.weathers
    rows = {w: data["weathers"][w]["rows"] for w in ws}
    base_ok = all(rows[w].get(DEFAULT_ROW, {}).get("status") == "ok" for w in ws)
    pub = {w: data["weathers"][w]["published_default"] for w in ws}
    if base_ok and all(pub.values()):
        err = {w: {k: abs(rows[w][DEFAULT_ROW]["values"][k] / pub[w][k] - 1) for k in ("EQI_kgPU_d", "OCI")}
               for w in ws}
        worst = max(max(e.values()) for e in err.values())
        out.append({"target": f"the BSM1 default row reproduces the published case within {TARGET_PUBLISHED_REL:g} "
                              "(relative) in EQI and OCI",
                    "measured": "; ".join(f"{w}: EQI {e['EQI_kgPU_d']:.1e}, OCI {e['OCI']:.1e}"
                                          for w, e in err.items()),
                    "met": bool(worst <= TARGET_PUBLISHED_REL)})
    else:
        out.append({"target": "the BSM1 default row reproduces the published case", "met": None,
                    "measured": "no published case for these settings or no default row"})
    shown = {"AE_kWh_d": ("AE", "kWh/d", 0), "violation_S_NH_percent_of_time": ("S_NH viol.", "% of time", 2),
             "EQI_kgPU_d": ("EQI", "kg PU/d", 0), "OCI": ("OCI", "", 0),
             cost_field("consistent"): ("its objective, the consistent cost,", "EUR/d", 0)}
    for what, pick, test, keys, wants in (
            ("ABAC", lambda r: r.cascade,
             lambda v, b: v["AE_kWh_d"] < b["AE_kWh_d"] and (v["violation_S_NH_percent_of_time"]
                                                            <= b["violation_S_NH_percent_of_time"]),
             ("AE_kWh_d", "violation_S_NH_percent_of_time"),
             "lowers AE against the default with S_NH violation time no worse"),
            ("the NMPC planning from the estimator", lambda r: r.estimates,
             lambda v, b: v["EQI_kgPU_d"] < b["EQI_kgPU_d"] and v["OCI"] < b["OCI"],
             ("EQI_kgPU_d", "OCI", "AE_kWh_d", cost_field("consistent")),
             "beats the default on both EQI and OCI")):
        picked = _rows_of(settings, data, pick) if base_ok else []
        if not picked:
            out.append({"target": f"{what} {wants} {in_weathers(ws)}", "met": None,
                        "measured": "no such row (with a default row) in this scoreboard"})
            continue
        for r in picked:
            parts, met = [], True
            for w in ws:
                v, b = rows[w][r.name]["values"], rows[w][DEFAULT_ROW]["values"]
                ok = test(v, b)
                met &= ok
                nums = ", ".join(f"{shown[k][0]} {v[k]:.{shown[k][2]}f} against {b[k]:.{shown[k][2]}f}"
                                 f"{' ' + shown[k][1] if shown[k][1] else ''} ({100 * (v[k] / b[k] - 1):+.2f} %)"
                                 for k in keys if k in v and k in b)
                parts.append(f"{w}: {nums}, {'met' if ok else 'missed'}")
            out.append({"target": f"{r.label}: {wants} {in_weathers(ws)}", "measured": "; ".join(parts),
                        "met": bool(met)})
    out += literature_targets(settings, data, base_ok)
    cpu, chain, per_decision = {}, {}, []
    for r in settings.rows:
        dry = [g for g in (store.load(settings.dry_run(r, s)) for s in settings.seeds) if g is not None]
        wet = [g for g in (store.load(settings.weather_run(r, w, s)) for w in ws for s in settings.seeds)
               if g is not None]
        cpu[r.label] = sum(g.meta.get("cpu_s", 0.0) for g in dry + wet) / 60.0
        chain[r.label] = (max((g.meta.get("cpu_s", 0.0) for g in dry), default=0.0)
                          + max((g.meta.get("cpu_s", 0.0) for g in wet), default=0.0)) / 60.0
        if r.controller.name == "nmpc" and dry + wet:  # what one decision costs
            n = sum(len(g.steps["cost_EUR"]) for g in dry + wet) / settings.decision_every(r)
            per_decision.append(f"{r.label} {60.0 * cpu[r.label] / n:.2f} s")
    training = (store.load(itpi_training_run()) if any(r.trained for r in settings.rows) else None)
    if training is not None:
        cpu["ITPI training (paper preset)"] = training.meta.get("cpu_s", 0.0) / 60.0
    total, longest = sum(cpu.values()), max(chain.values(), default=0.0)
    out.append({"target": f"the whole scoreboard in at most {TARGET_CPU_MIN / 2:g} min on 2 cores: at most "
                          f"{TARGET_CPU_MIN:g} min of CPU over its runs, and no chain of runs (a row's dry run, then "
                          f"a weather run from its end) longer than {TARGET_CPU_MIN / 2:g} min",
                "measured": f"{total:.1f} min of CPU over its stored runs (" + ", ".join(
                    f"{k} {v:.1f}" for k, v in cpu.items()) + f"); longest chain {longest:.1f} min of CPU" + (
                    "; CPU per NMPC decision, plant and estimator included: " + ", ".join(per_decision)
                    if per_decision else ""),
                "met": bool(total <= TARGET_CPU_MIN and longest <= TARGET_CPU_MIN / 2)})
    return out


__all__ = ["targets", "collect", "handles_worth", "HANDLE_PAIRS", "entry", "fields", "pareto", "published",
           "BASE_FIELDS", "MAIN_FIELDS", "LIMITED",
           "cost_field"]
