"""The comparison's outputs from the store only: figures (PNG + PDF), the table (JSON) and the PDF.

Every set-up line of the report is generated from the settings of the runs it shows: the
``RunSettings`` of each loaded run (the store returns a run only when its stored settings equal
them), its pre-run and training run, the sweep's and the prediction check's stored settings; never
from literals or defaults.
"""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from controllers.operator import PAPER_SETPOINTS
from controllers.registry import spec
from plant.bsm1.parameters import PlantParameters
from plant.economics.cost import COST_FORMS, cost_shares
from plant.inputs.influent import STEPS_PER_DAY
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP

from ..core.pages import (
    PdfPages,
    add_figure_pages,
    docs_table,
    git_commit,
    save_figure,
    sensor_line,
    table_page,
    text_page,
)
from ..core.paths import shown
from ..core.runs import FromRun, RunSettings
from ..core.store import MODEL_VERSION, Store, canonical_json
from ..setups import sweep as setpoint_sweep
from .analysis import estimator_rows, findings, scenario_title, summary_rows
from .figures import figure_cost_eqi, figure_price_week, figure_setpoints
from .run import MissingRunError, check_settings, load_prediction_check, load_results, make_command
from .settings import ComparisonSettings

FORECAST_TEXT = {"perfect": "perfect (the true future influent)",
                 "diurnal": "diurnal (the built-in dry-weather day at the same time of day)",
                 "persistence": "persistence (the current influent sample held)"}


KIND = {"fixed": "fixed", "operator": "operator", "itpi": "ITPI", "nmpc": "economic NMPC"}


def _h(d: float) -> str:
    return f"{d * 24:g} h"


def _min(d: float) -> str:
    return f"{d * 1440:g} min"


def _pi_line(name: str, p, mv: str, unit: str) -> str:
    return (f"{name}: K = {p.K:g} {unit}, Ti = {p.Ti_d:g} d, Tt = {p.Tt_d:g} d, offset {p.offset:g}, "
            f"{mv} limited to [{p.u_min:g}, {p.u_max:g}]")


def _changed(obj, default) -> str:
    diffs = [f.name for f in dataclasses.fields(obj) if getattr(obj, f.name) != getattr(default, f.name)]
    return "the BSM1 defaults" if not diffs else "changed from the BSM1 defaults: " + ", ".join(diffs)


def _unique(items: list, what: str):
    """The one value all shown runs share (they do by construction); else say that they differ."""
    keys = list(dict.fromkeys(canonical_json(x) for x in items))
    if len(keys) != 1:
        raise ValueError(f"controller_comparison: the runs shown differ in their {what}; report them separately")
    return items[0]


def _fixed_text(sp) -> str:
    if sp is None:
        return "the BSM1 open loop"
    return (f"a constant DO set-point of {float(sp):g} g O2/m3 in tank 5 (nitrate loop at "
            f"{DEFAULT_CLOSED_LOOP.NO_setpoint_g_m3:g} g N/m3 in tank 2)")


def operator_text(obj) -> str:
    return "DO set-point by the weather it sees: " + ", ".join(f"{w} {v:g}" for w, v in obj.setpoints_g_m3.items()) \
        + " g O2/m3"


def controller_text(spec) -> str:
    """What a (pre-)controller does, from its spec."""
    obj = spec.settings_object()
    if spec.name == "fixed":
        return _fixed_text(obj.do_setpoint_g_m3)
    if spec.name == "operator":
        return f"the operator ({operator_text(obj)})"
    return spec.describe()


def _start_text(rs: RunSettings) -> str:
    st = rs.start
    return (f"the steady state with the DO set-point {st.do_setpoint_g_m3:g} g O2/m3 on the mean influent of "
            f"the first {st.mean_days:g} d")


def scenario_lines(settings: ComparisonSettings, runs: dict) -> list[str]:
    out = []
    for s in settings.scenario_keys:
        rs = runs[(s, settings.controller_keys[0])]
        pre = rs.start.run if isinstance(rs.start, FromRun) else None
        w = rs.scenario
        text = (f"{scenario_title(settings.scenario(s))}: days {w.t0_d:g}-{w.t0_d + rs.days:g} of "
                f"{w.source.describe()} "
                f"evaluated ({round(rs.days * STEPS_PER_DAY)} steps of 15 min).")
        if pre is not None:
            text += (f" Every controller starts from the same state: the end of a pre-run of {pre.days:g} d of "
                     f"{pre.scenario.describe()} under {controller_text(pre.controller)}, from {_start_text(pre)}.")
        out.append(text)
    return out


def plant_lines(runs: dict, settings=None) -> list[str]:
    """The plant section: the one plant of every run (``settings.plant``, where given: the controllers on
    tanks 3-5 have those tanks' DO loops instrumented as tank 5's, said in a line of its own)."""
    if settings is None:
        plant = _unique([rs.plant for rs in runs.values()], "plant set-up")
        more = []
    else:
        plant = settings.plant
        more = sorted({k for (_, k), rs in runs.items() if rs.plant != plant})
    p, loops, solver = plant.params, plant.loops, plant.solver
    multi = ([f"The controllers on the DO of tanks 3-5 ({', '.join(settings.label(k) for k in more)}) run on this "
              "plant with the DO loops of tanks 3 and 4 instrumented as tank 5's (sensor, KLa actuator), from "
              "pre-runs of their own on it."] if more else [])
    return [
        f"IWA BSM1: five ASM1 reactors ({', '.join(f'{v:g}' for v in p.volumes_m3)} m3), {p.settler.n_layers}-layer "
        f"settler; CasADi model integrated with {solver.describe()}. Plant parameters: "
        f"{_changed(p, PlantParameters())}.",
        _pi_line("DO loop of tank 5 (KLa5 from S_O,5)", loops.do_tank5, "KLa5", "(1/d)/(g O2/m3)") + ".",
        _pi_line("Nitrate loop of tank 2 (Q_a from S_NO,2)", loops.nitrate_tank2, "Q_a", "(m3/d)/(g N/m3)") + ".",
        sensor_line(plant.instrumentation, "the local loops act on theirs; the operator sees the weather label; the "
                    "ITPI agent and the EKF read them; the oracle NMPCs read the true state"),
    ] + multi


def cost_lines(runs: dict) -> list[str]:
    cost = _unique([rs.cost for rs in runs.values()], "operation cost")
    fines = "; ".join(f"{n}: {f.da:g} EUR/kg below the limit {f.limit:g} g N/m3, a jump of {f.b0:g} EUR per 1000 m3 "
                      f"at it, {f.db:g} EUR/kg above"
                      for n, f in (("S_NH", cost.fine_S_NH), ("N_tot", cost.fine_N_tot)))
    return [f"Form {cost.form} ({COST_FORMS[cost.form]}): energy (aeration, pumping, mixing) "
            f"{cost.energy_price_text()}, "
            f"sludge at {cost.price_sludge_EUR_kg:g} EUR/kg SS; effluent fines {fines}. Each 15-min step is charged "
            "the trapezoid of its start and end cost rates; the table shows means per day over the window."]


def price_notes(settings: ComparisonSettings, rows: list[dict]) -> list[str]:
    """Under a time-varying tariff, a note of the mean energy price each run paid (none under a flat one)."""
    if settings.cost.flat_price_EUR_kWh is not None:
        return []
    return ["Mean energy price paid (energy bill / energy used) [EUR/kWh]: "
            + "; ".join(f"{r['scenario_title']}, {r['label']}: {r['mean_price_paid_EUR_kWh']:.4f}" for r in rows) + "."]


def _nmpc_line(labels: list[str], rs: RunSettings, forecasts: list[str]) -> str:
    s = rs.controller.settings_object()
    return (f"{' / '.join(labels)}: economic NMPC with a {_h(s.horizon_d)} horizon, {_h(s.move_d)} set-point moves "
            f"in [{s.setpoint_min_g_m3:g}, {s.setpoint_max_g_m3:g}] g O2/m3, a decision every {_min(s.decision_d)} "
            f"({rs.decision_every} plant step(s)); reduced prediction model (controllers/nmpc/prediction.py), "
            f"Radau collocation of degree {s.degree} on {_h(s.element_d)} elements, IPOPT warm-started, at most "
            f"{s.max_cpu_s:g} s per decision (else the previous plan); KLa5 at most {s.kla_max_d:g} 1/d; fines "
            f"smoothed over {s.fine_smoothing_g_m3:g} g/m3, soft effluent limits weighted {s.slack_weight:g} x the "
            f"fine slope, move penalty {s.move_penalty_EUR:g} EUR/(g/m3)^2; Q_a "
            f"{'by the nitrate PI law' if s.predict_nitrate_loop else 'held at its current value'}; "
            f"{_state_text(s, rs)}. Forecasts: " + ", ".join(FORECAST_TEXT.get(f, f) for f in forecasts) + ".")


def _state_text(s, rs: RunSettings) -> str:
    """Where an NMPC's plan starts from, from its settings and the plant's sensors."""
    if s.state_source == "oracle":
        return "it plans from the true plant state (an oracle: no real controller has it)"
    e = s.ekf
    signals = ", ".join(x.signal for x in rs.plant.instrumentation.sensors)
    if rs.estimator_start is not None:
        pre = rs.estimator_start.run
        start = (f"started at each window from the state of the plant's noise-free model run alongside the plant over "
                 f"the window's pre-run ({controller_text(pre.controller)}, the same influent, no measurements: what a "
                 "model run since the plant's start holds)")
    else:
        start = ("started from the BSM1 default control's steady state on the mean built-in dry-weather day, whatever "
                 "the plant went through before the window")
    return (f"it plans from an extended Kalman filter (controllers/estimator.py) of the measured signals ({signals}) "
            f"and the influent, {start}; reduced order (the particulates and settler TSS carried by the model); "
            "initial sd "
            f"{100 * e.initial_rel_sd:g} % of each state + {e.abs_sd:g}, process noise "
            f"{100 * e.process_rel_sd_per_d:g} %/d + {e.abs_sd:g}, measurement sd the sensors' noise sd (at least "
            f"{100 * e.min_measurement_sd_share:g} % of the range); a reading beyond {e.innovation_bound_sd:g} sd of "
            f"its prediction is not used and counted, and after {e.reinit_after_rejections} refusals running the "
            "covariance starts afresh")


def _itpi_line(label: str, rs: RunSettings) -> str:
    run = rs.controller.settings_object()
    tr = rs.trained_by
    if tr is None:
        return f"{label}: {rs.controller.describe()} (not trained)"
    a = tr.controller.settings_object()
    hour = "" if a.hour_of_day is None else f", times {a.hour_of_day} harmonic(s) of the hour of day"
    return (f"{label}: the ITPI Q-learning agent (state: {a.location.description}{hour}; actions "
            f"{', '.join(f'{x:g}' for x in a.actions_g_m3)} g O2/m3), trained on "
            f"{tr.scenario.describe()}{'' if tr.days is None else f' (the first {tr.days:g} d)'} from "
            f"{_start_text(tr)}: {a.instruction_time_d:g} d of instruction by "
            f"{controller_text(_operator_spec(a))}, then its own learning (epsilon-greedy {a.epsilon:g}, step "
            f"{a.step:g}, gamma {a.gamma:g}). Then frozen: it starts every window from the trained Q weights and acts "
            f"{'greedily' if run.epsilon == 0 else f'epsilon-greedily ({run.epsilon:g})'}, "
            f"{'without learning' if not run.learning else 'still learning'}"
            f"{'' if run.instruction_time_d == 0 else f', instructed for {run.instruction_time_d:g} d'}; it does not "
            "see the weather.")


def _operator_spec(agent_settings):
    return spec("operator", **dataclasses.asdict(agent_settings.operator))


def controller_lines(settings: ComparisonSettings, runs: dict) -> list[str]:
    out = []
    by_key = {}
    for c in settings.controller_keys:
        these = [runs[(s, c)] for s in settings.scenario_keys]
        _unique([rs.controller for rs in these], f"controller {c}")
        by_key[c] = these[0]
    nmpc_groups: dict = {}
    for c, rs in by_key.items():
        if rs.controller.name == "nmpc":
            common = {k: v for k, v in rs.controller.kwargs.items() if k != "forecast"}
            nmpc_groups.setdefault(json.dumps(common, sort_keys=True, default=str), []).append(c)
    done = set()
    for c, rs in by_key.items():
        label = settings.label(c)
        if rs.controller.name == "nmpc":
            if c in done:
                continue
            group = next(g for g in nmpc_groups.values() if c in g)
            done.update(group)
            out.append(_nmpc_line([settings.label(g) for g in group], rs,
                                  [by_key[g].controller.kwargs["forecast"] for g in group]))
        elif rs.controller.name == "itpi":
            out.append(_itpi_line(label, rs))
        elif rs.controller.name == "operator":
            out.append(f"{label}: {operator_text(rs.controller.settings_object())}.")
        elif rs.controller.name == "fixed":
            out.append(f"{label}: {controller_text(rs.controller)}.")
        else:
            code = f"; source file hash {rs.controller.code}" if rs.controller.code else ""
            out.append(f"{label}: user controller {rs.controller.describe()}{code}.")
    return out


def sweep_lines(settings: ComparisonSettings, sweep: dict | None) -> list[str]:
    if sweep is None:
        return ["No set-point sweep in these settings."]
    sw = settings.sweep
    runs = sweep["run_settings"]
    one = next(iter(runs.values()))
    sps = sw.setpoints_g_m3
    forms = []
    for name, _ in sw.costs:
        c = next(rs.cost for (w, sp, f), rs in runs.items() if f == name)
        forms.append(f"{name} (energy {c.price_energy_EUR_kWh:g} EUR/kWh, sludge {c.price_sludge_EUR_kg:g} EUR/kg SS, "
                     f"N_tot limit {c.fine_N_tot.limit:g} g N/m3)")
    a, b = sweep["eval_d"]
    lines = [f"Sweep: {len(sps)} constant DO set-points {min(sps):g}-{max(sps):g} g O2/m3 on "
             + "; ".join(w.describe() for w in sw.weeks) + "; each from the steady state at its own set-point on "
             f"the mean influent of the first {one.start.mean_days:g} d; "
             f"cost over days {a:g}-{b:g} in the forms " + ", ".join(forms) + "."]
    paper = PAPER_SETPOINTS.setpoints_g_m3
    op = next((settings.controller(c) for c in settings.controller_keys
               if settings.controller(c).name == "operator"), None)
    for f in sw.forms:
        opt = setpoint_sweep.optimal_setpoints(f, sweep)
        text = (f"Cheapest constant set-point per weather ({f} cost): "
                + ", ".join(f"{w} {v:.3g} g/m3" for w, v in opt.items())
                + " (the paper's: " + ", ".join(f"{w} {paper[w]:.2f}" for w in opt) + ")")
        if op is not None and op.settings_object().setpoints_g_m3 != paper:
            text += "; this comparison's operator: " + ", ".join(
                f"{w} {op.settings_object().setpoints_g_m3[w]:.2f}" for w in opt)
        lines.append(text + ".")
    return lines


def prediction_lines(settings: ComparisonSettings, pred: dict | None) -> list[str]:
    if settings.prediction is None or pred is None:
        return []
    key = check_settings(settings)  # the stored check's settings are these (compared on loading)
    pc, s = key.check, key.nmpc.settings_object()
    return [f"Prediction check: the NMPC above with the {s.forecast} forecast plans at days "
            + ", ".join(f"{t:g}" for t in pc.times_d) + f" of the {pc.scenario.source.describe()}, reached from day "
            f"{pc.scenario.t0_d:g} under {controller_text(pc.scenario.pre_controller)}; the full plant then follows "
            f"each plan over the {_h(s.horizon_d)} horizon with its DO loop."]


def setup_sections(settings: ComparisonSettings, runs: dict, sweep: dict | None, pred: dict | None,
                   store: Store, results: dict, command: str = "") -> list:
    """The report's first page, from the settings of the runs shown."""
    mv = sorted({r.meta.get("model_version", "?") for r in results.values()})
    return [
        ("Scenarios", scenario_lines(settings, runs)),
        ("Plant", plant_lines(runs, settings)),
        ("Operation cost", cost_lines(runs)),
        ("Controllers", controller_lines(settings, runs) + prediction_lines(settings, pred)),
        ("Set-point check", sweep_lines(settings, sweep)),
        ("Provenance", [f"Built from commit {git_commit()}" + (f"; {command}" if command else "") + ".",
                        f"Every number is computed from the {len(results)} evaluated runs (and the runs they start "
                        f"from) stored in {shown(store.root)} "
                        f"(model version {', '.join(mv)}; this code: {MODEL_VERSION}), each stored under the hash "
                        "of its whole settings."]),
    ]


def table_rows(rows: list[dict]) -> tuple[list, list]:
    """(columns, body) of the comparison table (strings), from ``summary_rows``."""
    nh, nt = rows[0]["S_NH_limit_g_m3"], rows[0]["N_tot_limit_g_m3"]
    cols = ["scenario", "controller", "cost\n[EUR/d]", "energy\n[EUR/d]", "fines\n[EUR/d]", "OCI", "EQI\n[kg PU/d]",
            f"S_NH > {nh:g}\n[% time]", f"N_tot > {nt:g}\n[% time]", "KLa5\n[1/d]", "S_O,5\n[g/m3]",
            "decision\nmedian\n[ms]", "decision\np95\n[ms]", "fall-\nbacks", "shares\nE/S/F\n[%]"]
    body = [[r["scenario_title"], r["label"], f"{r['cost_EUR_d']:.0f}", f"{r['energy_EUR_d']:.0f}",
             f"{r['fines_EUR_d']:.0f}", f"{r['OCI']:.0f}", f"{r['EQI_kgPU_d']:.0f}",
             f"{r['S_NH_violation_percent']:.1f}",
             f"{r['N_tot_violation_percent']:.1f}", f"{r['mean_KLa5_1_d']:.0f}", f"{r['mean_S_O5_g_m3']:.2f}",
             f"{r['median_decision_ms']:.3g}", f"{r['p95_decision_ms']:.3g}", str(r["fallbacks"]),
             "/".join(f"{100 * v:.0f}" for v in cost_shares(r["energy_EUR_d"], r["sludge_EUR_d"],
                                                            r["fines_EUR_d"]).values())] for r in rows]
    return cols, body


SHORT = {"tank5.S_NH": "S_NH,5", "tank5.S_NO": "S_NO,5", "tank5.S_O": "S_O,5", "settler.layer1.S_NH": "S_NH,e",
         "settler.layer1.S_NO": "S_NO,e", "settler.layer1.TSS": "TSS,e"}


def estimator_table(est: list[dict]) -> tuple[list, list]:
    """(columns, body) of the oracle-against-EKF table (strings), from ``analysis.estimator_rows``."""
    names = list(dict.fromkeys(n for r in est for n in r["estimation_errors_g_m3"]))
    cols = ["scenario", "NMPC", "cost\n[EUR/d]", "vs oracle\n[%]", "EQI\n[kg PU/d]", "oracle\nEQI",
            "S_NH >\nlimit\n[% time]", "oracle\n[% time]", "decision\nmedian\n[ms]", "decision\np95\n[ms]",
            "readings\nrefused\n(re-init.)"] + [f"RMS error\n{SHORT.get(n, n)}\n[g/m3]" for n in names]
    body = []
    for r in est:
        errs = r["estimation_errors_g_m3"]
        body.append([r["scenario_title"], r["label"], f"{r['cost_EUR_d']:.0f}", f"{r['cost_change_percent']:+.2f}",
                     f"{r['EQI_kgPU_d']:.0f}", f"{r['oracle_EQI_kgPU_d']:.0f}", f"{r['S_NH_violation_percent']:.1f}",
                     f"{r['oracle_S_NH_violation_percent']:.1f}", f"{r['median_decision_with_estimator_ms']:.0f}",
                     f"{r['p95_decision_with_estimator_ms']:.0f}",
                     f"{r['estimator_rejected']} ({r['estimator_reinitialised']})"]
                    + [f"{errs[n][1]:.2f}" if n in errs else "-" for n in names])
    return cols, body


def plot(settings: ComparisonSettings, store: Store, out_dir: Path, command: str = "") -> dict:
    """Figures, table and report from the store only; returns {name: path(s)}. A missing run raises
    MissingRunError (or FileNotFoundError for the sweep) naming the command that makes it."""
    results = load_results(settings, store, command)
    runs = settings.runs()
    sweep = setpoint_sweep.load(settings.sweep, store, command) if settings.sweep is not None else None
    pred = None
    if settings.prediction is not None:
        pred = load_prediction_check(settings, store)
        if pred is None:
            raise MissingRunError(f"controller_comparison: the prediction check is not in the store "
                                  f"{shown(store.root)}; make it with {make_command(command)}")
    out_dir = Path(out_dir)
    rows = summary_rows(settings, results)
    est = estimator_rows(settings, results, rows)
    table = out_dir / "data" / "controller_comparison" / "table.json"
    table.parent.mkdir(parents=True, exist_ok=True)
    table.write_text(json.dumps(rows, indent=1) + "\n")
    est_table = table.with_name("estimator.json")
    if est:
        est_table.write_text(json.dumps(est, indent=1) + "\n")
    figs = {"controller_comparison_cost_eqi": figure_cost_eqi(settings, rows),
            "controller_comparison_setpoints": figure_setpoints(settings, results, rows)}
    price_fig = figure_price_week(settings, results, rows)
    if price_fig is not None:
        figs["controller_comparison_price_week"] = price_fig
    if sweep is not None:
        figs["setpoint_sweep"] = setpoint_sweep.figure(sweep)
    outputs = {n: save_figure(f, out_dir / "figures", n) for n, f in figs.items()}
    outputs["table"] = table
    report_path = out_dir / "controller_comparison.pdf"
    kinds = ", ".join(dict.fromkeys(KIND.get(settings.controller(c).name, "user") for c in settings.controller_keys))
    with PdfPages(report_path) as pdf:
        text_page(pdf, f"Controller comparison: {kinds}" if len(kinds) < 48 else "Controller comparison",
                  setup_sections(settings, runs, sweep, pred, store, results, command), fontsize=8.8, width_chars=104)
        text_page(pdf, "Controller comparison: findings",
                  [("Where each controller wins and loses", findings(settings, rows, pred, est))], fontsize=9.0,
                  width_chars=100)
        cols, body = table_rows(rows)
        per_page = 2 * len(settings.controller_keys) if len(settings.controller_keys) <= 9 else 18
        days = sorted({f"{r['days']:g}" for r in rows})
        for k in range(0, len(body), per_page):
            table_page(pdf, "Per scenario: cost, quality, computation", cols, body[k:k + per_page], fontsize=7.2,
                       col_widths=[0.075, 0.16] + [0.0588] * 13,
                       notes=[f"Costs are means per day over the evaluated window ({' / '.join(days)} d of "
                              f"{STEPS_PER_DAY} steps); OCI, EQI and violation times as BSM1 over the window.",
                              "Decision time: the NMPC's IPOPT solve, the other controllers' whole decision; "
                              "fallbacks: decisions where the NMPC kept its previous plan.",
                              *price_notes(settings, rows),
                              f"The same data as {shown(table)}."])
        if est:
            cols, body = estimator_table(est)
            table_page(pdf, "The NMPC with the true state (oracle) and with the EKF", cols, body, fontsize=7.0,
                       col_widths=[0.085, 0.11] + [0.056] * (len(cols) - 2),
                       notes=["Each pair differs only in where the plan starts: the true plant state (oracle) or the "
                              "extended Kalman filter of the measured signals.",
                              "RMS error: of the filter's estimate at each decision against the true value (the "
                              "bias is in the JSON); _e: the effluent (top settler layer). Decision time: the whole "
                              "decision, the filter's update and the IPOPT solve.",
                              "Readings refused: updates in which the outlier guard left a reading out; re-init.: "
                              "times the covariance started afresh after a reading was refused repeatedly.",
                              f"The same data as {shown(est_table)}."])
        add_figure_pages(pdf, figs)
    if est:
        outputs["estimator"] = est_table
    outputs["report"] = report_path
    sections = [("Per scenario: cost, quality, computation (costs per day over the evaluated window)",
                 *table_rows(rows))]
    if est:
        sections.append(("The NMPC with the true state (oracle) and with the EKF", *estimator_table(est)))
    who = "every controller"
    if any(settings.controller(c).do_tanks != (5,) for c in settings.controller_keys):
        who += "; the controllers on tanks 3-5 add DO sensors and KLa actuators in tanks 3 and 4 like tank 5's"
    outputs["docs table"] = docs_table(out_dir, "controller_comparison", sections, command,
                                       notes=[sensor_line(settings.plant.instrumentation, who)])
    return outputs


__all__ = ["plot", "setup_sections", "table_rows", "estimator_table",
           "controller_lines", "scenario_lines", "plant_lines",
           "cost_lines", "sweep_lines", "prediction_lines", "controller_text"]
