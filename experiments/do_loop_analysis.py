"""The tank-5 DO loop analysed with python-control: linear models, FOPDT + SIMC tuning, margins,
linear vs nonlinear step responses, anti-windup under saturation.

    python -m experiments.do_loop_analysis

``run()`` computes everything and caches it in ``reports/data/do_loop_analysis.json`` (scalars)
and ``do_loop_analysis.npz`` (curves); ``plot()`` reads only those and writes the figures under
``reports/figures/`` and ``reports/do_loop_analysis.pdf``.

The loop includes the BSM1 DO sensor (T90 1 min) and KLa actuator (T90 4 min) lags; Q_a and the
other inputs are held at the operating point (the nitrate loop is slow: Ti = 36 min).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA_JSON = ROOT / "reports" / "data" / "do_loop_analysis.json"
DATA_NPZ = ROOT / "reports" / "data" / "do_loop_analysis.npz"
FIG_DIR = ROOT / "reports" / "figures"
REPORT = ROOT / "reports" / "do_loop_analysis.pdf"
TARGET_SETTLING_MIN = 15.0
TARGET_MS = 1.6
SETPOINT_SEQUENCE = ((0.0, 1.20), (5.0, 1.85), (65.0, 1.50))  # (from minute, set-point g/m3)
SEQUENCE_END_MIN = 125.0
STEP_DT_D = 10.0 / 86400.0  # 10-s steps for the nonlinear loop
KLA_STEP_REL = 0.05
TAU_C_SWEEP_MIN = np.round(np.geomspace(0.5, 20.0, 14), 3)


def _minutes(x_d):
    return np.asarray(x_d) * 1440.0


def _kla5_step_runs(loop, point, steps_1_d, horizon_d):
    """An unstepped open-loop run and one run per manual KLa5 step [1/d] from the point."""
    n = int(round(horizon_d / STEP_DT_D))
    z0 = loop.initial_state(point.x, point.u, 1.5)
    base = loop.run(z0, point.u, point.d, np.full(n, 1.5), STEP_DT_D)
    return base, [loop.run(z0, point.u, point.d, np.full(n, 1.5), STEP_DT_D, manual_kla5=point.u[7] + du)
                  for du in steps_1_d]


def linear_vs_nonlinear_kla_step(sim, point, rel=KLA_STEP_REL, horizon_d=1 / 24):
    """+-rel KLa5 steps on the nonlinear plant (deviation from an unstepped run) and on the linear model."""
    import control
    from controllers.do_loop import DOLoopSimulator
    from plant.linearize import linearize
    P = linearize(sim.model, point)
    loop = DOLoopSimulator(sim.model, sensor=None, actuator=None, open_loop=True)
    steps = [sign * rel * point.u[7] for sign in (+1, -1)]
    base, stepped_runs = _kla5_step_runs(loop, point, steps, horizon_d)
    t = base["t_d"]
    lin_unit = control.step_response(P, T=t).outputs.ravel()
    out = {"t_d": t}
    for du, stepped in zip(steps, stepped_runs):
        sign = 1 if du > 0 else -1
        nl = stepped["S_O"] - base["S_O"]
        out[f"nonlinear_{'+' if sign > 0 else '-'}"] = nl
        out[f"linear_{'+' if sign > 0 else '-'}"] = lin_unit * du
    err = max(np.abs(out[f"linear_{s}"] - out[f"nonlinear_{s}"]).max() / np.abs(out[f"nonlinear_{s}"]).max()
              for s in "+-")
    return out, float(err)


def step_test_fopdt(sim, point, rel=KLA_STEP_REL, horizon_d=1 / 24):
    """Nonlinear step test (KLa5 command +rel, through actuator and sensor) and its FOPDT fit."""
    from controllers.do_loop import DOLoopSimulator, fit_fopdt
    du = rel * point.u[7]
    base, (stepped,) = _kla5_step_runs(DOLoopSimulator(sim.model, open_loop=True), point, [du], horizon_d)
    y = stepped["measured"] - base["measured"]
    return base["t_d"], y, du, fit_fopdt(base["t_d"], y, du)


def _metrics(P, pjw, pi, w):
    import control
    from controllers.do_loop import closed_loop_tracking, loop_metrics, loop_response, step_metrics
    m = loop_metrics(loop_response(pjw, pi, w))
    T = np.linspace(0, 2 / 24, 2401)
    y = control.step_response(closed_loop_tracking(P, pi), T=T).outputs.ravel()
    m.update(step_metrics(T, y, 0.0, 1.0))
    return m, T, y


def _sequence(n_steps):
    t_min = _minutes(STEP_DT_D * np.arange(n_steps))
    sp = np.empty(n_steps)
    for start, value in SETPOINT_SEQUENCE:
        sp[t_min >= start] = value
    return sp


def setpoint_sequence(sim, point12, P12, pi):
    """The set-point sequence 1.20 -> 1.85 -> 1.50 on the nonlinear loop and the linear closed loop."""
    import control
    from controllers.do_loop import DOLoopSimulator, closed_loop_tracking, step_metrics
    n = int(round(SEQUENCE_END_MIN / 1440 / STEP_DT_D))
    sp = _sequence(n)
    loop = DOLoopSimulator(sim.model, pi)
    r = loop.run(loop.initial_state(point12.x, point12.u, 1.2), point12.u, point12.d, sp, STEP_DT_D)
    t = r["t_d"]
    sp_full = np.r_[sp, sp[-1]]
    lin = 1.2 + control.forced_response(closed_loop_tracking(P12, pi), T=t, U=sp_full - 1.2).outputs.ravel()
    steps = []
    bounds = [(SETPOINT_SEQUENCE[i][0], SETPOINT_SEQUENCE[i + 1][0] if i + 1 < len(SETPOINT_SEQUENCE)
               else SEQUENCE_END_MIN, SETPOINT_SEQUENCE[i - 1][1], SETPOINT_SEQUENCE[i][1])
              for i in range(1, len(SETPOINT_SEQUENCE))]
    tm = _minutes(t)
    for a, b, v_from, v_to in bounds:
        m = (tm >= a) & (tm < b)
        for name, y in (("nonlinear", r["S_O"]), ("linear", lin)):
            sm = step_metrics(t[m] - t[m][0], y[m], v_from, v_to)
            steps.append({"from_g_m3": v_from, "to_g_m3": v_to, "model": name,
                          **{k.replace("_d", "_min"): (v * 1440 if k.endswith("_d") else v) for k, v in sm.items()}})
    return {"t_d": t, "setpoint": sp_full, "nonlinear": r["S_O"], "linear": lin, "KLa5": r["KLa5"]}, steps


def anti_windup_storm(sim, pi, setpoint=2.0, u_max=240.0):
    """A dry and a storm day (built-in) with the DO loop saturating, with and without anti-windup.

    With the 360 1/d limit our storm never saturates KLa5 (331 1/d at most, even at a 3 g/m3
    set-point), so this uses the 240 1/d (10 1/h) range of the BSM1 description's text.
    """
    from controllers.base import FixedOperation
    from controllers.do_loop import DOLoopSimulator
    from plant.builtin_influent import builtin_influent
    from plant.simulate import simulate
    from plant.steady_state import steady_state
    from plant.system import DEFAULT_CLOSED_LOOP
    op = DEFAULT_CLOSED_LOOP.with_do_setpoint(setpoint)
    inf = builtin_influent(["dry", "storm"])
    xs = steady_state(sim, op, inf.data[:96].mean(axis=0))
    full = simulate(sim, FixedOperation(op), inf, xs)  # for Q_a from the nitrate loop
    t = np.arange(0, 2 * 1440) / 1440
    D = np.array([np.interp(t, inf.t_d, inf.data[:, j]) for j in range(inf.data.shape[1])]).T
    U = np.array([np.interp(t, full.t_d, full.inputs[:, j]) for j in range(8)]).T
    limited = dataclasses.replace(pi, u_max=u_max)
    out = {"t_d": np.r_[t, t[-1] + t[1]], "setpoint_g_m3": setpoint, "u_max": u_max}
    for aw in (True, False):
        loop = DOLoopSimulator(sim.model, limited, anti_windup=aw)
        r = loop.run(loop.initial_state(xs[:145], full.inputs[0], setpoint), U, D, np.full(t.size, setpoint), t[1])
        key = "with" if aw else "without"
        out[f"S_O_{key}"], out[f"KLa5_{key}"], out[f"command_{key}"] = r["S_O"], r["KLa5"], r["command"]
    return out


def run() -> dict:
    """Compute the analysis and cache it; returns the scalar results."""
    from controllers.do_loop import DEFAULT_W_RAD_D, frequency_response, simc_pi
    from plant.loops import bsm1_do_pi
    from plant.linearize import linearize, operating_points
    from plant.system import Simulator

    sim = Simulator()
    points = operating_points(sim, 1.5)
    point12 = operating_points(sim, 1.2)[0]
    P12 = linearize(sim.model, point12)
    w = DEFAULT_W_RAD_D
    curves, summary = {"w_rad_d": w}, {"points": [], "tunings": {}, "checks": {}}
    Ps, pjws = [], []
    for k, p in enumerate(points):
        P = linearize(sim.model, p)
        Ps.append(P)
        pjws.append(frequency_response(P, w))
        curves[f"P{k}_jw"] = pjws[-1]
        kla, err = linear_vs_nonlinear_kla_step(sim, p)
        for key, v in kla.items():
            curves[f"kla_step{k}_{key}"] = v
        t, y, du, fo = step_test_fopdt(sim, p)
        curves[f"fopdt{k}_t_d"], curves[f"fopdt{k}_y"] = t, y
        summary["points"].append({
            "name": p.name, "note": p.note, "KLa5_1_d": float(p.u[7]), "Q_a_m3_d": float(p.u[0]),
            "S_O5_g_m3": float(p.x[_so_index()]), "states": int(P.nstates),
            "linear_vs_nonlinear_max_rel_err": err, "dc_gain_g_m3_per_1_d": float(P.dcgain()) if p.equilibrium else None,
            "fopdt": {"gain_g_m3_per_1_d": fo.gain, "tau_min": fo.tau_d * 1440, "theta_min": fo.theta_d * 1440,
                      "step_1_d": du}})
    # SIMC on the most demanding FOPDT (highest gain / tau: the low-load point), tau_c = theta ('tight')
    worst = max(range(len(points)), key=lambda k: summary["points"][k]["fopdt"]["gain_g_m3_per_1_d"]
                / summary["points"][k]["fopdt"]["tau_min"])
    from controllers.do_loop import FOPDT
    f = summary["points"][worst]["fopdt"]
    fo = FOPDT(f["gain_g_m3_per_1_d"], f["tau_min"] / 1440, f["theta_min"] / 1440)
    tunings = {"BSM1 reference": bsm1_do_pi(), "SIMC (tau_c = theta)": simc_pi(fo, fo.theta_d)}
    for name, pi in tunings.items():
        rows = []
        for k, (P, pjw) in enumerate(zip(Ps, pjws)):
            m, T, y = _metrics(P, pjw, pi, w)
            curves[f"cl_step_{name}_{k}"] = y
            curves["cl_step_t_d"] = T
            rows.append({"point": points[k].name, **m})
        seq, steps = setpoint_sequence(sim, point12, P12, pi)
        for key, v in seq.items():
            curves[f"seq_{name}_{key}"] = v
        summary["tunings"][name] = {"K": pi.K, "Ti_min": pi.Ti_d * 1440, "Tt_min": pi.Tt_d * 1440,
                                    "per_point": rows, "setpoint_steps": steps}
    summary["tuned_on_point"] = points[worst].name
    # gain scheduling: SIMC on each point's own FOPDT (what a fixed PI cannot do)
    sched = []
    for k, (P, pjw) in enumerate(zip(Ps, pjws)):
        fk = summary["points"][k]["fopdt"]
        fok = FOPDT(fk["gain_g_m3_per_1_d"], fk["tau_min"] / 1440, fk["theta_min"] / 1440)
        pik = simc_pi(fok, fok.theta_d)
        m, _, y = _metrics(P, pjw, pik, w)
        curves[f"cl_step_SIMC scheduled_{k}"] = y
        sched.append({"point": points[k].name, "K": pik.K, "Ti_min": pik.Ti_d * 1440, **m})
    summary["scheduled"] = sched
    # trade-off: SIMC's tau_c against the worst-case Ms and settling time over the points
    trade = []
    for tc in TAU_C_SWEEP_MIN:
        pi = simc_pi(fo, tc / 1440)
        ms = [_metrics(P, pjw, pi, w)[0] for P, pjw in zip(Ps, pjws)]
        trade.append({"tau_c_min": float(tc), "K": pi.K, "Ti_min": pi.Ti_d * 1440,
                      "max_Ms": max(m["Ms"] for m in ms),
                      "max_settling_min": max(m["settling_time_d"] for m in ms) * 1440})
    summary["tradeoff"] = trade
    aw = anti_windup_storm(sim, bsm1_do_pi())
    for key, v in aw.items():
        curves[f"aw_{key}"] = np.asarray(v)
    summary["anti_windup"] = _anti_windup_summary(aw)
    summary["sensor"] = "DO sensor T90 1 min (2 lags), KLa5 actuator T90 4 min (2 lags), BSM1 sensorinit"
    DATA_JSON.parent.mkdir(parents=True, exist_ok=True)
    DATA_JSON.write_text(json.dumps(summary, indent=1, default=_json_default))
    np.savez_compressed(DATA_NPZ, **curves)
    return summary


def _so_index():
    from plant.components import reactor_index
    return reactor_index(5, "S_O")


def _json_default(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")


def _anti_windup_summary(aw) -> dict:
    sp, umax = aw["setpoint_g_m3"], aw["u_max"]
    out = {"setpoint_g_m3": sp, "u_max_1_d": umax}
    for key in ("with", "without"):
        sat = aw[f"command_{key}"] >= umax - 1e-6
        t = aw["t_d"]
        first = np.nonzero(sat)[0]
        over = float((aw[f"S_O_{key}"][first[0]:] - sp).max()) if first.size else float("nan")
        out[key] = {"saturated_min": float(sat.sum() * (t[1] - t[0]) * 1440),
                    "max_S_O_above_setpoint_after_first_saturation_g_m3": over}
    return out


# ----------------------------------------------------------------------------- figures and report

POINT_COLORS = ("#1f77b4", "#2ca02c", "#d62728")
TUNING_STYLES = {"BSM1 reference": "-", "SIMC (tau_c = theta)": "--", "SIMC scheduled": ":"}


def load() -> tuple[dict, dict]:
    if not DATA_JSON.exists() or not DATA_NPZ.exists():
        raise FileNotFoundError(f"do_loop_analysis: no cached results ({DATA_JSON.relative_to(ROOT)}); "
                                "run python -m experiments.do_loop_analysis")
    summary = json.loads(DATA_JSON.read_text())
    with np.load(DATA_NPZ) as z:
        curves = {k: z[k] for k in z.files}
    return summary, curves


def _pi_of(summary, name):
    from plant.loops import bsm1_do_pi
    t = summary["tunings"][name]
    return dataclasses.replace(bsm1_do_pi(), K=t["K"], Ti_d=t["Ti_min"] / 1440, Tt_d=t["Tt_min"] / 1440)


def figure_frequency(summary, curves):
    import matplotlib.pyplot as plt
    from controllers.do_loop import loop_response
    w = curves["w_rad_d"]
    wm = w / 1440
    fig, axes = plt.subplots(3, 1, figsize=(10, 10), sharex=True)
    for name in summary["tunings"]:
        pi = _pi_of(summary, name)
        for k, pt in enumerate(summary["points"]):
            frd = loop_response(curves[f"P{k}_jw"], pi, w)
            L = np.asarray(frd.frdata if hasattr(frd, "frdata") else frd.fresp).ravel()
            st = dict(color=POINT_COLORS[k], ls=TUNING_STYLES[name], lw=1.4)
            axes[0].loglog(wm, np.abs(L), **st, label=f"{pt['name']}, {name}")
            axes[1].semilogx(wm, np.unwrap(np.angle(L)) * 180 / np.pi, **st)
            axes[2].loglog(wm, np.abs(1 / (1 + L)), **st)
    axes[0].axhline(1, color="0.5", lw=0.8)
    axes[1].axhline(-180, color="0.5", lw=0.8)
    axes[2].axhline(TARGET_MS, color="black", lw=0.8, ls="-.", label=f"Ms target {TARGET_MS}")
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
    fig.suptitle("Open loop L = PI x actuator x plant x sensor (Bode) and sensitivity, at the three operating points")
    fig.tight_layout()
    return fig


def figure_linear_check(summary, curves):
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 3, figsize=(13, 7))
    for k, pt in enumerate(summary["points"]):
        t = _minutes(curves[f"kla_step{k}_t_d"])
        ax = axes[0, k]
        for sgn, c in (("+", "#d62728"), ("-", "#1f77b4")):
            ax.plot(t, curves[f"kla_step{k}_nonlinear_{sgn}"], color=c, lw=2, alpha=0.6,
                    label=f"nonlinear, KLa5 {sgn}5 %")
            ax.plot(t, curves[f"kla_step{k}_linear_{sgn}"], color="black", ls="--", lw=1,
                    label="linear" if sgn == "+" else None)
        ax.set_title(f"{pt['name']}: max error {100 * pt['linear_vs_nonlinear_max_rel_err']:.1f} %", fontsize=9)
        ax.set_xlabel("time after the step [min]")
        ax.grid(alpha=0.3)
        ax = axes[1, k]
        fo = pt["fopdt"]
        tt = curves[f"fopdt{k}_t_d"]
        ax.plot(_minutes(tt), curves[f"fopdt{k}_y"], lw=2, alpha=0.6, label="nonlinear step test (measured DO)")
        from controllers.do_loop import FOPDT
        model = FOPDT(fo["gain_g_m3_per_1_d"], fo["tau_min"] / 1440, fo["theta_min"] / 1440)
        ax.plot(_minutes(tt), model.step(tt, fo["step_1_d"]), "k--", lw=1,
                label=f"FOPDT k={fo['gain_g_m3_per_1_d']:.4f}, tau={fo['tau_min']:.1f} min, theta={fo['theta_min']:.1f} min")
        ax.set_xlabel("time after the step [min]")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("S_O,5 deviation [g O2/m3]")
    axes[1, 0].set_ylabel("measured DO deviation [g O2/m3]")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Top: KLa5 steps of +-5 %, plant only, linear model vs nonlinear plant. "
                 "Bottom: +5 % step test through actuator and sensor, FOPDT fit", fontsize=10)
    fig.tight_layout()
    return fig


def figure_setpoint_sequence(summary, curves):
    import matplotlib.pyplot as plt
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    first = True
    for name in summary["tunings"]:
        t = _minutes(curves[f"seq_{name}_t_d"])
        if first:
            ax1.step(t, curves[f"seq_{name}_setpoint"], where="post", color="black", lw=1, label="set-point")
            first = False
        ls = TUNING_STYLES[name]
        ax1.plot(t, curves[f"seq_{name}_nonlinear"], ls=ls, lw=2, alpha=0.7, label=f"{name}, nonlinear")
        ax1.plot(t, curves[f"seq_{name}_linear"], ls=ls, lw=1, color="0.3", label=f"{name}, linear")
        ax2.plot(t, curves[f"seq_{name}_KLa5"], ls=ls, lw=1.5, label=name)
    for start, _ in SETPOINT_SEQUENCE[1:]:
        for ax in (ax1, ax2):
            ax.axvspan(start, start + TARGET_SETTLING_MIN, color="#2ca02c", alpha=0.08, lw=0)
    ax1.set_ylabel("S_O,5 [g O2/m3]")
    ax2.set_ylabel("KLa5 applied [1/d]")
    ax2.set_xlabel("time [min]")
    ax1.legend(fontsize=8, ncol=2)
    ax2.legend(fontsize=8)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.suptitle("Set-point steps 1.20 -> 1.85 -> 1.50 g/m3, constant influent (green: the 15 min after a step)")
    fig.tight_layout()
    return fig


def figure_closed_loop_steps(summary, curves):
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), sharey=True)
    t = _minutes(curves["cl_step_t_d"])
    for k, pt in enumerate(summary["points"]):
        ax = axes[k]
        for name, ls in TUNING_STYLES.items():
            key = f"cl_step_{name}_{k}"
            if key in curves:
                ax.plot(t, curves[key], ls=ls, lw=1.6, label=name)
        ax.axhspan(0.98, 1.02, color="#2ca02c", alpha=0.15, lw=0)
        ax.axvline(TARGET_SETTLING_MIN, color="black", lw=0.8, ls="-.")
        ax.set_title(pt["name"], fontsize=10)
        ax.set_xlabel("time [min]")
        ax.set_xlim(0, 120)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("S_O,5 / set-point step [-]")
    axes[0].legend(fontsize=8)
    fig.suptitle("Linear closed-loop unit set-point step (green band: 2 %; dash-dot: 15 min)")
    fig.tight_layout()
    return fig


def figure_tradeoff(summary, curves):
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 5.5))
    tr = summary["tradeoff"]
    horizon = 120.0
    st = [min(r["max_settling_min"], horizon) for r in tr]
    ax.plot(st, [r["max_Ms"] for r in tr], "o-", label="SIMC, tau_c swept (tuned on the low-load FOPDT)")
    for r, x in zip(tr, st):
        ax.annotate(f"{r['tau_c_min']:g}", (x, r["max_Ms"]), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ref = summary["tunings"]["BSM1 reference"]["per_point"]
    ax.plot(min(max(r["settling_time_d"] for r in ref) * 1440, horizon), max(r["Ms"] for r in ref), "s",
            color="black", label="BSM1 reference tuning")
    sch = summary["scheduled"]
    ax.plot(min(max(r["settling_time_d"] for r in sch) * 1440, horizon), max(r["Ms"] for r in sch), "D",
            color="#d62728", label="SIMC scheduled per operating point")
    ax.axhline(TARGET_MS, color="0.4", ls="-.")
    ax.axvline(TARGET_SETTLING_MIN, color="0.4", ls="-.")
    ax.fill_between([0, TARGET_SETTLING_MIN], 0, TARGET_MS, color="#2ca02c", alpha=0.12, label="target")
    ax.set_xlim(0, horizon + 5)
    ax.set_ylim(1.0, max(3.2, max(r["Ms"] for r in ref) + 0.2))
    ax.set_xlabel(f"worst 2 % settling time over the three points [min] (> {horizon:g} min shown at {horizon:g})")
    ax.set_ylabel("worst sensitivity peak Ms over the three points [-]")
    ax.set_title("Robustness against speed of one fixed PI (labels: tau_c in min)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return fig


def figure_anti_windup(summary, curves):
    import matplotlib.pyplot as plt
    t = curves["aw_t_d"]
    a = summary["anti_windup"]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    for key, ls, lab in (("with", "-", "with anti-windup (back-calculation)"), ("without", "--", "without anti-windup")):
        ax1.plot(t, curves[f"aw_S_O_{key}"], ls=ls, label=lab)
        ax2.plot(t, curves[f"aw_KLa5_{key}"], ls=ls, label=lab)
    ax1.axhline(a["setpoint_g_m3"], color="black", lw=0.8, label="set-point")
    ax2.axhline(a["u_max_1_d"], color="black", lw=0.8, ls="-.", label="actuator limit")
    ax1.set_ylabel("S_O,5 [g O2/m3]")
    ax2.set_ylabel("KLa5 [1/d]")
    ax2.set_xlabel("time [d] (the storm day; the dry day before it is simulated but not shown)")
    ax2.set_xlim(1.0, t[-1])
    ax1.legend(fontsize=8)
    ax2.legend(fontsize=8)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.suptitle(f"Saturation: BSM1 DO loop at {a['setpoint_g_m3']:g} g/m3, KLa5 limited to {a['u_max_1_d']:g} 1/d, "
                 "built-in storm day")
    fig.tight_layout()
    return fig


FIGURES = {"do_loop_frequency": figure_frequency, "do_loop_linear_check": figure_linear_check,
           "do_loop_setpoint_sequence": figure_setpoint_sequence, "do_loop_closed_loop_steps": figure_closed_loop_steps,
           "do_loop_tradeoff": figure_tradeoff, "do_loop_anti_windup": figure_anti_windup}


def _f(v, d=1, window=None):
    if v == float("inf"):
        return f"> {window:g}" if window else "inf"
    return "-" if v is None or v != v else f"{v:.{d}f}"


def metrics_rows(summary) -> list[list[str]]:
    rows = []
    tunings = [(n, t["per_point"], t["K"], t["Ti_min"]) for n, t in summary["tunings"].items()]
    for name, per, K, Ti in tunings + [("SIMC scheduled", summary["scheduled"], None, None)]:
        for r in per:
            k = r.get("K", K)
            ti = r.get("Ti_min", Ti)
            rows.append([name, r["point"], f"{k:.1f}", f"{ti:.2f}", _f(r["gain_margin"], 2), _f(r["phase_margin_deg"], 1),
                         _f(r["w_gain_crossover_rad_d"] / 1440, 3), _f(r["Ms"], 2), _f(r["rise_time_d"] * 1440, 1),
                         _f(r["settling_time_d"] * 1440, 1, window=120), _f(r["overshoot_percent"], 1)])
    return rows


def findings(summary) -> list[str]:
    out = []
    for name, t in list(summary["tunings"].items()) + [("SIMC scheduled", {"per_point": summary["scheduled"]})]:
        ms = max(r["Ms"] for r in t["per_point"])
        st = max(r["settling_time_d"] for r in t["per_point"]) * 1440
        ok = ms < TARGET_MS and st <= TARGET_SETTLING_MIN
        out.append(f"{name}: worst Ms {ms:.2f}, worst 2 % settling {_f(st, window=120)} min (linear unit step): target "
                   f"(Ms < {TARGET_MS}, settling <= {TARGET_SETTLING_MIN:g} min) {'met' if ok else 'not met'}.")
    best = [r for r in summary["tradeoff"] if r["max_Ms"] < TARGET_MS]
    if best:
        b = min(best, key=lambda r: r["max_settling_min"])
        out.append(f"Trade-off: with Ms < {TARGET_MS} at every point, the fastest fixed SIMC PI (tau_c = {b['tau_c_min']:g} min, "
                   f"K = {b['K']:.1f} (1/d)/(g/m3), Ti = {b['Ti_min']:.1f} min) settles in {_f(b['max_settling_min'])} min "
                   "at its worst point: one fixed PI cannot meet both targets, because the plant gain changes "
                   f"{max(p['fopdt']['gain_g_m3_per_1_d'] for p in summary['points']) / min(p['fopdt']['gain_g_m3_per_1_d'] for p in summary['points']):.1f}-fold "
                   "between low and high load.")
    for name, t in summary["tunings"].items():
        st = [s for s in t["setpoint_steps"] if s["model"] == "nonlinear"]
        out.append(f"{name}, nonlinear set-point steps: " + "; ".join(
            f"{s['from_g_m3']:.2f} -> {s['to_g_m3']:.2f}: rise {_f(s['rise_time_min'])} min, settling "
            f"{_f(s['settling_time_min'], window=60)} min, overshoot {_f(s['overshoot_percent'])} %" for s in st) + ".")
    errs = ", ".join(f"{p['name']} {100 * p['linear_vs_nonlinear_max_rel_err']:.1f} %" for p in summary["points"])
    out.append(f"Linear model check: KLa5 +-5 % steps over the first hour, largest error of the linear prediction "
               f"relative to the nonlinear response: {errs}.")
    dc = summary["points"][0]["dc_gain_g_m3_per_1_d"]
    out.append(f"DC gain KLa5 -> S_O,5 at the constant-influent steady state: {dc:.5f} (g/m3)/(1/d) (linear model; the "
               "test suite checks it against finite differences of the nonlinear plant).")
    a = summary["anti_windup"]
    out.append(f"Anti-windup (set-point {a['setpoint_g_m3']:g} g/m3, KLa5 limited to {a['u_max_1_d']:g} 1/d): saturated for "
               f"{a['with']['saturated_min']:.0f} min with and {a['without']['saturated_min']:.0f} min without it; the largest S_O above "
               f"the set-point after saturation is {a['with']['max_S_O_above_setpoint_after_first_saturation_g_m3']:+.2f} g/m3 with "
               f"and {a['without']['max_S_O_above_setpoint_after_first_saturation_g_m3']:+.2f} g/m3 without anti-windup. "
               "With the 360 1/d limit our storm never saturates the loop.")
    return out


def plot(fig_dir: Path = FIG_DIR, report_path: Path = REPORT) -> dict:
    from .report import PdfPages, add_figure_pages, git_commit, save_figure, table_page, text_page
    summary, curves = load()
    figs = {name: make(summary, curves) for name, make in FIGURES.items()}
    outputs = {name: save_figure(f, fig_dir, name) for name, f in figs.items()}
    pts = summary["points"]
    with PdfPages(report_path) as pdf:
        text_page(pdf, "DO loop of tank 5: linearisation, tuning, robustness", [
            ("Set-up", [
                "Plant: the wwtp-bench BSM1 model. Linear models from CasADi Jacobians at three operating points "
                "(DO set-point 1.5 g/m3): " + "; ".join(f"{p['name']} ({p['note']})" for p in pts) + ".",
                "Linear model: the 105 soluble states; particulates and settler TSS frozen (they move over days; the "
                "settler's flux minimum makes the full Jacobian non-smooth). KLa5 -> S_O,5 as a python-control "
                "StateSpace, evaluated by modal residues for the frequency responses.",
                "Loop: PI -> KLa5 actuator -> plant -> DO sensor; " + summary["sensor"] + ". Q_a and the other inputs "
                "are held at the operating point.",
                "Tunings: the BSM1 reference (K 25 (1/d)/(g/m3), Ti 2.88 min); SIMC (Skogestad 2003: Kc = tau/(k(tau_c+theta)), "
                f"Ti = min(tau, 4(tau_c+theta)), tau_c = theta) on the FOPDT fitted to a nonlinear +5 % KLa5 step test at the "
                f"most demanding point ({summary['tuned_on_point']}); SIMC scheduled: the same rule on each point's own FOPDT.",
                f"Margins and Ms from python-control stability_margins on the frequency response; rise (10-90 %) and 2 % "
                f"settling time of the linear closed loop. Built from commit {git_commit()}."]),
            ("Findings", findings(summary))], fontsize=9.0, width_chars=100)
        cols = ["tuning", "operating point", "K\n[(1/d)/(g/m3)]", "Ti\n[min]", "gain\nmargin", "phase\nmargin [deg]",
                "crossover\n[rad/min]", "Ms", "rise\n[min]", "settling 2 %\n[min]", "overshoot\n[%]"]
        table_page(pdf, "Margins and step-response figures per tuning and operating point", cols, metrics_rows(summary),
                   notes=["Linear loop with the sensor and actuator lags; '> 120' settling: not within 2 % in 2 h.",
                          f"Targets of the issue: Ms < {TARGET_MS} and settling within {TARGET_SETTLING_MIN:g} min at every point."],
                   col_widths=[0.13, 0.12] + [0.075] * 9)
        add_figure_pages(pdf, figs)
    outputs["report"] = report_path
    return outputs


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plot-only", action="store_true", help="only redraw from the cached results")
    args = ap.parse_args(argv)
    if not args.plot_only:
        run()
    for name, path in plot().items():
        for p in (path if isinstance(path, list) else [path]):
            print(f"{name}: {Path(p).relative_to(ROOT)}")


if __name__ == "__main__":
    main()


__all__ = ["run", "plot", "main"]
