"""The text and the PDF of the DO-loop report; every line is generated from the settings that ran
(those stored with the cached results) and from the results themselves."""
from __future__ import annotations

from pathlib import Path

from experiments.core.pages import PdfPages, add_figure_pages, git_commit, save_figure, table_page, text_page
from experiments.core.paths import shown
from plant.bsm1.parameters import PlantParameters

from .analysis import sequence_segments
from .figures import make_figures
from .run import cache_paths, load_cached
from .settings import DEFAULT_OUT, DEFAULT_SETTINGS, DEFAULT_STORE, DOLoopSettings

TITLE = "DO loop of tank 5: linearisation, tuning, robustness"
TABLE_COLUMNS = ["tuning", "operating point", "K\n[(1/d)/(g/m3)]", "Ti\n[min]", "gain\nmargin", "phase\nmargin [deg]",
                 "crossover\n[rad/min]", "Ms", "rise\n[min]", "settling\n[min]", "overshoot\n[%]"]


def _f(v, d=1, window=None):
    if v == float("inf"):
        return f"> {window:g}" if window else "inf"
    return "-" if v is None or v != v else f"{v:.{d}f}"


def _signed(v, d=2) -> str:
    return "- (never saturated)" if v != v else f"{v:+.{d}f}"


def _band(settings) -> str:
    return f"{100 * settings.settling_band:g} %"


def pi_text(K: float, Ti_min: float, Tt_min: float | None = None) -> str:
    """A PI tuning as the report prints it."""
    tt = "" if Tt_min is None else f", Tt {Tt_min:.3g} min"
    return f"K {K:.3g} (1/d)/(g/m3), Ti {Ti_min:.3g} min{tt}"


def lag_text(what: str, t90_min: float, n: int) -> str:
    return f"{what} T90 {t90_min:g} min ({n} equal first-order lag{'s' if n > 1 else ''})"


def targets_text(settings: DOLoopSettings) -> str:
    return (f"Targets set for this analysis: Ms < {settings.target_ms:g} and {_band(settings)} settling within "
            f"{settings.target_settling_min:g} min at every operating point.")


def setup_lines(settings: DOLoopSettings, summary: dict, commit: str | None = None) -> list[str]:
    """The set-up section: the plant, the loop, the controllers, the experiments and the targets that ran."""
    pts = summary["points"]
    ref, simc = settings.reference_pi, summary["tunings"]["simc"]
    solver = settings.plant.solver
    params = "BSM1 parameters" if settings.plant.params == PlantParameters() else "non-default plant parameters"
    lines = [
        f"Plant: the wwtp-bench BSM1 model ({params}; integrated with {solver.describe()}"
        + f"). Linear models from CasADi Jacobians at {len(pts)} operating points, DO set-point "
        f"{settings.operating_setpoint_g_m3:g} g/m3 in tank 5: " + "; ".join(f"{p['name']} ({p['note']})" for p in pts)
        + ".",
        f"Linear model: the {pts[0]['states']} soluble states; particulates and settler TSS frozen (they move over "
        "days; the settler's flux minimum makes the full Jacobian non-smooth). KLa5 -> S_O,5 as a python-control "
        "StateSpace, evaluated by modal residues for the frequency responses "
        f"({settings.frequency_points} frequencies, 1e{settings.frequency_decades[0]:g} to "
        f"1e{settings.frequency_decades[1]:g} rad/d).",
        "Loop: PI -> KLa5 actuator -> plant -> DO sensor; " + lag_text("DO sensor", settings.sensor_t90_min,
                                                                       settings.sensor_lags)
        + ", " + lag_text("KLa5 actuator", settings.actuator_t90_min, settings.actuator_lags)
        + ". Q_a and the other inputs are held at the operating point.",
        f"Tunings: the {summary['tunings']['reference']['label']} (the plant's tank-5 DO loop: "
        f"{pi_text(ref.K, ref.Ti_d * 1440, ref.Tt_d * 1440)}, offset {ref.offset:g} 1/d, KLa5 range "
        f"{ref.u_min:g}-{ref.u_max:g} 1/d); {summary['tunings']['simc']['label']}: Skogestad's SIMC rule "
        "(Kc = tau/(k(tau_c+theta)), Ti = min(tau, 4(tau_c+theta)), Tt = Ti/2) on the FOPDT fitted to a nonlinear "
        f"+{100 * settings.kla_step_rel:g} % KLa5 step test ({settings.step_test_min:g} min) at the most demanding "
        f"point ({summary['tuned_on_point']}), giving {pi_text(simc['K'], simc['Ti_min'])}; "
        "SIMC scheduled: the same rule on each point's own FOPDT.",
        "Set-point test on the nonlinear loop (constant influent, from the steady state at "
        f"{settings.setpoint_sequence[0][1]:.2f} g/m3): "
        + ", ".join(f"{v_to:.2f} g/m3 at {a:g} min" for a, _, _, v_to in sequence_segments(settings))
        + f", until {settings.sequence_end_min:g} min; nonlinear simulations in steps of {settings.step_dt_s:g} s "
        f"(CVODES rtol {settings.loop_rtol:g}, atol {settings.loop_atol:g}).",
        f"Trade-off: SIMC with tau_c over {len(settings.tau_c_sweep_min)} values from "
        f"{min(settings.tau_c_sweep_min):g} to {max(settings.tau_c_sweep_min):g} min.",
        f"Saturation: the {summary['tunings']['reference']['label']} loop with KLa5 limited to "
        f"{settings.anti_windup.u_max_1_d:g} 1/d at a set-point of {settings.anti_windup.setpoint_g_m3:g} g/m3 on the "
        f"built-in days {', '.join(settings.anti_windup.days)} (steps of {settings.anti_windup.dt_min:g} min), "
        "with and without back-calculation anti-windup.",
        "Margins and Ms from python-control stability_margins on the frequency response; rise (10-90 %) and "
        f"{_band(settings)} settling time of the linear closed loop over {settings.linear_step_min:g} min.",
        targets_text(settings),
    ]
    if commit is not None:
        lines.append(f"Built from commit {commit}.")
    return lines


def metrics_rows(settings: DOLoopSettings, summary: dict) -> list[list[str]]:
    rows = []
    tunings = [(t["label"], t["per_point"], t["K"], t["Ti_min"]) for t in summary["tunings"].values()]
    for name, per, K, Ti in tunings + [("SIMC scheduled", summary["scheduled"], None, None)]:
        for r in per:
            k = r.get("K", K)
            ti = r.get("Ti_min", Ti)
            rows.append([name, r["point"], f"{k:.1f}", f"{ti:.2f}", _f(r["gain_margin"], 2),
                         _f(r["phase_margin_deg"], 1),
                         _f(r["w_gain_crossover_rad_d"] / 1440, 3), _f(r["Ms"], 2), _f(r["rise_time_d"] * 1440, 1),
                         _f(r["settling_time_d"] * 1440, 1, window=settings.linear_step_min),
                         _f(r["overshoot_percent"], 1)])
    return rows


def table_notes(settings: DOLoopSettings) -> list[str]:
    return [f"Linear loop with the sensor and actuator lags; settling into a {_band(settings)} band; "
            f"'> {settings.linear_step_min:g}': not within it in {settings.linear_step_min:g} min.",
            targets_text(settings)]


def findings(settings: DOLoopSettings, summary: dict) -> list[str]:
    out = []
    tms, tst = settings.target_ms, settings.target_settling_min
    horizon = settings.linear_step_min
    groups = [(t["label"], t["per_point"]) for t in summary["tunings"].values()]
    for name, per in groups + [("SIMC scheduled", summary["scheduled"])]:
        ms = max(r["Ms"] for r in per)
        st = max(r["settling_time_d"] for r in per) * 1440
        ok = ms < tms and st <= tst
        out.append(f"{name}: worst Ms {ms:.2f}, worst {_band(settings)} settling {_f(st, window=horizon)} min (linear "
                   f"unit step): target (Ms < {tms:g}, settling <= {tst:g} min) {'met' if ok else 'not met'}.")
    gains = [p["fopdt"]["gain_g_m3_per_1_d"] for p in summary["points"]]
    best = [r for r in summary["tradeoff"] if r["max_Ms"] < tms]
    if best:
        b = min(best, key=lambda r: r["max_settling_min"])
        met = b["max_settling_min"] <= tst
        out.append(f"Trade-off: with Ms < {tms:g} at every point, the fastest SIMC PI of the sweep (tau_c = "
                   f"{b['tau_c_min']:g} min, K = {b['K']:.1f} (1/d)/(g/m3), Ti = {b['Ti_min']:.1f} min) settles in "
                   f"{_f(b['max_settling_min'], window=horizon)} min at its worst point"
                   + (": this fixed PI meets both targets." if met else
                      ": no fixed PI of the sweep meets both targets, because the plant gain changes "
                      f"{max(gains) / min(gains):.1f}-fold between the operating points."))
    else:
        out.append(f"Trade-off: no SIMC PI of the sweep keeps Ms < {tms:g} at every point.")
    window = min(b - a for a, b, _, _ in sequence_segments(settings))
    for t in summary["tunings"].values():
        st = [s for s in t["setpoint_steps"] if s["model"] == "nonlinear"]
        out.append(f"{t['label']}, nonlinear set-point steps: " + "; ".join(
            f"{s['from_g_m3']:.2f} -> {s['to_g_m3']:.2f}: rise {_f(s['rise_time_min'])} min, settling "
            f"{_f(s['settling_time_min'], window=window)} min, overshoot {_f(s['overshoot_percent'])} %"
            for s in st) + ".")
    errs = ", ".join(f"{p['name']} {100 * p['linear_vs_nonlinear_max_rel_err']:.1f} %" for p in summary["points"])
    out.append(f"Linear model check: KLa5 +-{100 * settings.kla_step_rel:g} % steps over the first "
               f"{settings.step_test_min:g} min, largest error of the linear prediction relative to the nonlinear "
               f"response: {errs}.")
    eq = [p for p in summary["points"] if p["dc_gain_g_m3_per_1_d"] is not None]
    if eq:
        out.append(f"DC gain KLa5 -> S_O,5 at the {eq[0]['name']} steady state: {eq[0]['dc_gain_g_m3_per_1_d']:.5f} "
                   "(g/m3)/(1/d) (linear model; the test suite checks it against finite differences of the nonlinear "
                   "plant).")
    a = summary["anti_windup"]
    w, wo = a["with"], a["without"]
    key = "max_S_O_above_setpoint_after_first_saturation_g_m3"
    out.append(f"Anti-windup (set-point {a['setpoint_g_m3']:g} g/m3, KLa5 limited to {a['u_max_1_d']:g} 1/d): "
               f"saturated for {w['saturated_min']:.0f} min with and {wo['saturated_min']:.0f} min without it; "
               "the largest S_O "
               f"above the set-point after saturation is {_signed(w[key])} g/m3 with and {_signed(wo[key])} g/m3 "
               "without anti-windup. The plant's own tank-5 loop (KLa5 range up to "
               f"{settings.reference_pi.u_max:g} 1/d, ideal "
               f"sensor) reaches {a['KLa5_max_plant_loop_1_d']:.0f} 1/d at most on these days.")
    return out


def write_report(settings: DOLoopSettings, summary: dict, figs: dict, path: Path) -> Path:
    """The PDF: set-up and findings, the table of margins and step figures, one page per figure."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with PdfPages(path) as pdf:
        text_page(pdf, TITLE, [("Set-up", setup_lines(settings, summary, git_commit())),
                               ("Findings", findings(settings, summary))], fontsize=9.0, width_chars=100)
        table_page(pdf, "Margins and step-response figures per tuning and operating point", TABLE_COLUMNS,
                   metrics_rows(settings, summary), notes=table_notes(settings),
                   col_widths=[0.13, 0.12] + [0.075] * 9)
        add_figure_pages(pdf, figs)
    return path


REPORT_NAME = "do_loop_analysis.pdf"


def plot(settings: DOLoopSettings = DEFAULT_SETTINGS, out=DEFAULT_OUT, store=DEFAULT_STORE) -> dict:
    """Figures (``<out>/figures/``) and the report (``<out>/do_loop_analysis.pdf``) from the cache only."""
    cached = load_cached(settings, store)
    if cached is None:
        raise FileNotFoundError(f"do_loop_analysis: no cached results for these settings "
                                f"({shown(cache_paths(settings, store)[0])}); run python -m "
                                "experiments.do_loop_analysis with the same options first")
    summary, curves = cached
    out = Path(out)
    figs = make_figures(settings, summary, curves)
    outputs = {name: save_figure(f, out / "figures", name) for name, f in figs.items()}
    outputs["report"] = write_report(settings, summary, figs, out / REPORT_NAME)
    return outputs


__all__ = ["setup_lines", "findings", "metrics_rows", "table_notes", "targets_text", "write_report", "plot", "TITLE",
           "REPORT_NAME"]
