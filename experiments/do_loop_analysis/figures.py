"""The figures of the DO-loop analysis, drawn from the cached results and the settings that made them."""
from __future__ import annotations

import dataclasses

import numpy as np

from controllers.tuning import FOPDT, loop_response
from experiments.core.pages import plt  # the project's matplotlib, already set to the file backend

from .analysis import minutes, sequence_segments
from .settings import DOLoopSettings

POINT_COLORS = ("#1f77b4", "#2ca02c", "#d62728")
ROLE_STYLES = {"reference": "-", "simc": "--", "scheduled": ":"}


def _pi_of(settings: DOLoopSettings, tuning: dict):
    return dataclasses.replace(settings.reference_pi, K=tuning["K"], Ti_d=tuning["Ti_min"] / 1440,
                               Tt_d=tuning["Tt_min"] / 1440)


def _band_pct(settings) -> str:
    return f"{100 * settings.settling_band:g} %"


def _sequence_text(settings) -> str:
    return " -> ".join(f"{v:.2f}" for _, v in settings.setpoint_sequence) + " g/m3"


def figure_frequency(settings, summary, curves):
    w = curves["w_rad_d"]
    wm = w / 1440
    fig, axes = plt.subplots(3, 1, figsize=(10, 10), sharex=True)
    for role, tuning in summary["tunings"].items():
        pi = _pi_of(settings, tuning)
        for k, pt in enumerate(summary["points"]):
            frd = loop_response(curves[f"P{k}_jw"], pi, w, settings.sensor, settings.actuator)
            L = np.asarray(frd.frdata if hasattr(frd, "frdata") else frd.fresp).ravel()
            st = dict(color=POINT_COLORS[k % len(POINT_COLORS)], ls=ROLE_STYLES[role], lw=1.4)
            axes[0].loglog(wm, np.abs(L), **st, label=f"{pt['name']}, {tuning['label']}")
            axes[1].semilogx(wm, np.unwrap(np.angle(L)) * 180 / np.pi, **st)
            axes[2].loglog(wm, np.abs(1 / (1 + L)), **st)
    axes[0].axhline(1, color="0.5", lw=0.8)
    axes[1].axhline(-180, color="0.5", lw=0.8)
    axes[2].axhline(settings.target_ms, color="black", lw=0.8, ls="-.", label=f"Ms target {settings.target_ms:g}")
    axes[0].set_ylabel("|L| [-]")
    axes[1].set_ylabel("phase of L [deg]")
    axes[2].set_ylabel("|S| = |1/(1+L)| [-]")
    axes[2].set_xlabel("frequency [rad/min]")
    axes[0].set_ylim(1e-3, 1e4)
    axes[1].set_ylim(-400, 0)
    axes[2].set_ylim(0.05, 5)
    axes[2].set_xlim(1e-3, 1e2)
    axes[0].legend(fontsize=7, ncol=2)
    axes[2].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
    fig.suptitle(f"Open loop L = PI x actuator x plant x sensor (Bode) and sensitivity, at the "
                 f"{len(summary['points'])} operating points")
    fig.tight_layout()
    return fig


def figure_linear_check(settings, summary, curves):
    n = len(summary["points"])
    pct = f"{100 * settings.kla_step_rel:g} %"
    fig, axes = plt.subplots(2, n, figsize=(13, 7), squeeze=False)
    for k, pt in enumerate(summary["points"]):
        t = minutes(curves[f"kla_step{k}_t_d"])
        ax = axes[0, k]
        for sgn, c in (("+", "#d62728"), ("-", "#1f77b4")):
            ax.plot(t, curves[f"kla_step{k}_nonlinear_{sgn}"], color=c, lw=2, alpha=0.6,
                    label=f"nonlinear, KLa5 {sgn}{pct}")
            ax.plot(t, curves[f"kla_step{k}_linear_{sgn}"], color="black", ls="--", lw=1,
                    label="linear" if sgn == "+" else None)
        ax.set_title(f"{pt['name']}: max error {100 * pt['linear_vs_nonlinear_max_rel_err']:.1f} %", fontsize=9)
        ax.set_xlabel("time after the step [min]")
        ax.grid(alpha=0.3)
        ax = axes[1, k]
        fo = pt["fopdt"]
        tt = curves[f"fopdt{k}_t_d"]
        ax.plot(minutes(tt), curves[f"fopdt{k}_y"], lw=2, alpha=0.6, label="nonlinear step test (measured DO)")
        model = FOPDT(fo["gain_g_m3_per_1_d"], fo["tau_min"] / 1440, fo["theta_min"] / 1440)
        ax.plot(minutes(tt), model.step(tt, fo["step_1_d"]), "k--", lw=1,
                label=f"FOPDT k={fo['gain_g_m3_per_1_d']:.4f} (g/m3)/(1/d), tau={fo['tau_min']:.1f} min, "
                      f"theta={fo['theta_min']:.1f} min")
        ax.set_xlabel("time after the step [min]")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("S_O,5 deviation [g O2/m3]")
    axes[1, 0].set_ylabel("measured DO deviation [g O2/m3]")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"Top: KLa5 steps of +-{pct}, plant only, linear model vs nonlinear plant. "
                 f"Bottom: +{pct} step test through actuator and sensor, FOPDT fit", fontsize=10)
    fig.tight_layout()
    return fig


def figure_setpoint_sequence(settings, summary, curves):
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    first = True
    for role, tuning in summary["tunings"].items():
        t = minutes(curves[f"seq_{role}_t_d"])
        if first:
            ax1.step(t, curves[f"seq_{role}_setpoint"], where="post", color="black", lw=1, label="set-point")
            first = False
        ls, name = ROLE_STYLES[role], tuning["label"]
        ax1.plot(t, curves[f"seq_{role}_nonlinear"], ls=ls, lw=2, alpha=0.7, label=f"{name}, nonlinear")
        ax1.plot(t, curves[f"seq_{role}_linear"], ls=ls, lw=1, color="0.3", label=f"{name}, linear")
        ax2.plot(t, curves[f"seq_{role}_KLa5"], ls=ls, lw=1.5, label=name)
    for start, *_ in sequence_segments(settings):
        for ax in (ax1, ax2):
            ax.axvspan(start, start + settings.target_settling_min, color="#2ca02c", alpha=0.08, lw=0)
    ax1.set_ylabel("S_O,5 [g O2/m3]")
    ax2.set_ylabel("KLa5 applied [1/d]")
    ax2.set_xlabel("time [min]")
    ax1.legend(fontsize=8, ncol=2)
    ax2.legend(fontsize=8)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.suptitle(f"Set-point steps {_sequence_text(settings)}, constant influent (green: the "
                 f"{settings.target_settling_min:g} min after a step)")
    fig.tight_layout()
    return fig


def figure_closed_loop_steps(settings, summary, curves):
    n = len(summary["points"])
    fig, axes = plt.subplots(1, n, figsize=(13, 4.2), sharey=True, squeeze=False)
    axes = axes[0]
    t = minutes(curves["cl_step_t_d"])
    labels = {role: tu["label"] for role, tu in summary["tunings"].items()}
    labels["scheduled"] = "SIMC scheduled"
    band = settings.settling_band
    for k, pt in enumerate(summary["points"]):
        ax = axes[k]
        for role, ls in ROLE_STYLES.items():
            key = f"cl_step_{role}_{k}"
            if key in curves:
                ax.plot(t, curves[key], ls=ls, lw=1.6, label=labels[role])
        ax.axhspan(1 - band, 1 + band, color="#2ca02c", alpha=0.15, lw=0)
        ax.axvline(settings.target_settling_min, color="black", lw=0.8, ls="-.")
        ax.set_title(pt["name"], fontsize=10)
        ax.set_xlabel("time [min]")
        ax.set_xlim(0, settings.linear_step_min)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("S_O,5 / set-point step [-]")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Linear closed-loop unit set-point step (green band: {_band_pct(settings)}; dash-dot: "
                 f"{settings.target_settling_min:g} min target)")
    fig.tight_layout()
    return fig


def figure_tradeoff(settings, summary, curves):
    fig, ax = plt.subplots(figsize=(8, 5.5))
    tr = summary["tradeoff"]
    horizon = settings.linear_step_min
    n = len(summary["points"])
    st = [min(r["max_settling_min"], horizon) for r in tr]
    ax.plot(st, [r["max_Ms"] for r in tr], "o-",
            label=f"SIMC, tau_c swept (tuned on the {summary['tuned_on_point']} FOPDT)")
    for r, x in zip(tr, st, strict=True):
        ax.annotate(f"{r['tau_c_min']:g}", (x, r["max_Ms"]), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ref = summary["tunings"]["reference"]
    ax.plot(min(max(r["settling_time_d"] for r in ref["per_point"]) * 1440, horizon),
            max(r["Ms"] for r in ref["per_point"]), "s", color="black", label=f"{ref['label']} tuning")
    sch = summary["scheduled"]
    ax.plot(min(max(r["settling_time_d"] for r in sch) * 1440, horizon), max(r["Ms"] for r in sch), "D",
            color="#d62728", label="SIMC scheduled per operating point")
    ax.axhline(settings.target_ms, color="0.4", ls="-.")
    ax.axvline(settings.target_settling_min, color="0.4", ls="-.")
    ax.fill_between([0, settings.target_settling_min], 0, settings.target_ms, color="#2ca02c", alpha=0.12,
                    label="target")
    ax.set_xlim(0, horizon + 5)
    ax.set_ylim(1.0, max(3.2, max(r["Ms"] for r in ref["per_point"]) + 0.2, max(r["max_Ms"] for r in tr) + 0.2))
    ax.set_xlabel(f"worst {_band_pct(settings)} settling time over the {n} points [min] "
                  f"(> {horizon:g} min shown at {horizon:g})")
    ax.set_ylabel(f"worst sensitivity peak Ms over the {n} points [-]")
    ax.set_title("Robustness against speed of one fixed PI (labels: tau_c in min)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return fig


def figure_anti_windup(settings, summary, curves):
    t = curves["aw_t_d"]
    a = summary["anti_windup"]
    days = settings.anti_windup.days
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    for key, ls, lab in (("with", "-", "with anti-windup (back-calculation)"),
                         ("without", "--", "without anti-windup")):
        ax1.plot(t, curves[f"aw_S_O_{key}"], ls=ls, label=lab)
        ax2.plot(t, curves[f"aw_KLa5_{key}"], ls=ls, label=lab)
    ax1.axhline(a["setpoint_g_m3"], color="black", lw=0.8, label="set-point")
    ax2.axhline(a["u_max_1_d"], color="black", lw=0.8, ls="-.", label="actuator limit")
    ax1.set_ylabel("S_O,5 [g O2/m3]")
    ax2.set_ylabel("KLa5 [1/d]")
    many = len(days) > 2
    before = (f"; the {', '.join(days[:-1])} day{'s' if many else ''} before it {'are' if many else 'is'} simulated "
              "but not shown") if len(days) > 1 else ""
    ax2.set_xlabel(f"time [d] (the {days[-1]} day{before})")
    ax2.set_xlim(len(days) - 1.0, t[-1])
    ax1.legend(fontsize=8)
    ax2.legend(fontsize=8)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.suptitle(f"Saturation: {summary['tunings']['reference']['label']} DO loop at {a['setpoint_g_m3']:g} g/m3, "
                 f"KLa5 limited to {a['u_max_1_d']:g} 1/d, built-in {days[-1]} day")
    fig.tight_layout()
    return fig


FIGURES = {"do_loop_frequency": figure_frequency, "do_loop_linear_check": figure_linear_check,
           "do_loop_setpoint_sequence": figure_setpoint_sequence, "do_loop_closed_loop_steps": figure_closed_loop_steps,
           "do_loop_tradeoff": figure_tradeoff, "do_loop_anti_windup": figure_anti_windup}
"""Figure name -> function(settings, summary, curves) returning a matplotlib figure."""


def make_figures(settings, summary, curves) -> dict:
    return {name: make(settings, summary, curves) for name, make in FIGURES.items()}


__all__ = ["FIGURES", "make_figures"]
