"""The computations of the DO-loop analysis, each reading ``DOLoopSettings``.

``compute(settings)`` runs all of them and returns ``(summary, curves)``: plain-JSON scalars and
named numpy arrays. Time is in days inside (frequencies rad/d); the summary gives minutes where
its keys say ``_min``.
"""
from __future__ import annotations

import dataclasses

import control
import numpy as np

from controllers.tuning import (
    FOPDT,
    closed_loop_tracking,
    fit_fopdt,
    frequency_response,
    loop_metrics,
    loop_response,
    simc_pi,
    step_metrics,
)
from plant.bsm1.layout import N_PLANT_STATES
from plant.bsm1.linearize import linearize, operating_points
from plant.bsm1.model import INPUT_NAMES
from plant.bsm1.steady_state import steady_state
from plant.bsm1.system import SYSTEM_STATE_INDEX
from plant.inputs.builtin_influent import builtin_influent
from plant.inputs.influent import STEPS_PER_DAY
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
from plant.simulation.contract import FixedOperation
from plant.simulation.loop import simulate

from .models import DOLoopSimulator
from .settings import DEFAULT_SETTINGS, DOLoopSettings

SO5 = SYSTEM_STATE_INDEX["tank5.S_O"]  # a plant state: the plant states lead the system state
ROLES = ("reference", "simc")
"""The two fixed tunings: the reference (the plant's tank-5 loop) and SIMC on the most demanding FOPDT."""


def _u(point, name: str) -> float:
    """A plant input of an operating point by name ('KLa5', 'Q_a', ...)."""
    return float(point.u[INPUT_NAMES.index(name)])


def minutes(x_d):
    return np.asarray(x_d) * 1440.0


def tuning_label(settings: DOLoopSettings, role: str) -> str:
    """How the report names a tuning."""
    if role == "reference":
        return "BSM1 reference" if settings.reference_is_bsm1 else "reference PI"
    if role == "simc":
        r = settings.simc_tau_c_per_theta
        return "SIMC (tau_c = theta)" if r == 1 else f"SIMC (tau_c = {r:g} theta)"
    if role == "scheduled":
        return "SIMC scheduled"
    raise KeyError(role)


def _kla5_step_runs(loop, point, steps_1_d, settings: DOLoopSettings):
    """An unstepped open-loop run and one run per manual KLa5 step [1/d] from the point."""
    dt = settings.step_dt_d
    n = int(round(settings.step_test_min / 1440 / dt))
    sp = settings.operating_setpoint_g_m3
    z0 = loop.initial_state(point.x, point.u, sp)
    base = loop.run(z0, point.u, point.d, np.full(n, sp), dt)
    return base, [loop.run(z0, point.u, point.d, np.full(n, sp), dt, manual_kla5=_u(point, "KLa5") + du)
                  for du in steps_1_d]


def _loop(model, settings: DOLoopSettings, pi=None, *, lags: bool = True, **kw) -> DOLoopSimulator:
    return DOLoopSimulator(model, pi or settings.reference_pi, sensor=settings.sensor if lags else None,
                           actuator=settings.actuator if lags else None, rtol=settings.loop_rtol,
                           atol=settings.loop_atol, **kw)


def linear_vs_nonlinear_kla_step(sim, point, settings: DOLoopSettings = DEFAULT_SETTINGS):
    """+-kla_step_rel KLa5 steps on the nonlinear plant (deviation from an unstepped run) and on the linear model."""
    P = linearize(sim.model, point)
    loop = _loop(sim.model, settings, lags=False, open_loop=True)
    steps = [sign * settings.kla_step_rel * _u(point, "KLa5") for sign in (+1, -1)]
    base, stepped_runs = _kla5_step_runs(loop, point, steps, settings)
    t = base["t_d"]
    lin_unit = control.step_response(P, T=t).outputs.ravel()
    out = {"t_d": t}
    for du, stepped in zip(steps, stepped_runs, strict=True):
        sign = "+" if du > 0 else "-"
        out[f"nonlinear_{sign}"] = stepped["S_O"] - base["S_O"]
        out[f"linear_{sign}"] = lin_unit * du
    err = max(np.abs(out[f"linear_{s}"] - out[f"nonlinear_{s}"]).max() / np.abs(out[f"nonlinear_{s}"]).max()
              for s in "+-")
    return out, float(err)


def step_test_fopdt(sim, point, settings: DOLoopSettings = DEFAULT_SETTINGS):
    """Nonlinear step test (KLa5 command +kla_step_rel, through actuator and sensor) and its FOPDT fit."""
    du = settings.kla_step_rel * _u(point, "KLa5")
    base, (stepped,) = _kla5_step_runs(_loop(sim.model, settings, open_loop=True), point, [du], settings)
    y = stepped["measured"] - base["measured"]
    return base["t_d"], y, du, fit_fopdt(base["t_d"], y, du)


def closed_loop_metrics(P, pjw, pi, settings: DOLoopSettings):
    """Margins and Ms of the loop, and the linear closed-loop unit set-point step and its figures of merit."""
    m = loop_metrics(loop_response(pjw, pi, settings.w_rad_d, settings.sensor, settings.actuator))
    T = np.linspace(0, settings.linear_step_min / 1440, settings.linear_step_samples)
    y = control.step_response(closed_loop_tracking(P, pi, settings.sensor, settings.actuator), T=T).outputs.ravel()
    m.update(step_metrics(T, y, 0.0, 1.0, band=settings.settling_band))
    return m, T, y


def setpoint_trace(settings: DOLoopSettings, n_steps: int) -> np.ndarray:
    """The set-point of each step of the sequence [g O2/m3]."""
    t_min = minutes(settings.step_dt_d * np.arange(n_steps))
    sp = np.empty(n_steps)
    for start, value in settings.setpoint_sequence:
        sp[t_min >= start] = value
    return sp


def sequence_segments(settings: DOLoopSettings):
    """(from minute, to minute, set-point before, set-point after) of each step of the sequence."""
    seq = settings.setpoint_sequence
    return [(seq[i][0], seq[i + 1][0] if i + 1 < len(seq) else settings.sequence_end_min, seq[i - 1][1], seq[i][1])
            for i in range(1, len(seq))]


def setpoint_sequence(sim, point0, P0, pi, settings: DOLoopSettings):
    """The set-point sequence on the nonlinear loop and the linear closed loop, from ``point0``
    (the constant-influent steady state at the sequence's first set-point)."""
    dt = settings.step_dt_d
    n = int(round(settings.sequence_end_min / 1440 / dt))
    sp = setpoint_trace(settings, n)
    sp0 = settings.setpoint_sequence[0][1]
    loop = _loop(sim.model, settings, pi)
    r = loop.run(loop.initial_state(point0.x, point0.u, sp0), point0.u, point0.d, sp, dt)
    t = r["t_d"]
    sp_full = np.r_[sp, sp[-1]]
    lin = sp0 + control.forced_response(closed_loop_tracking(P0, pi, settings.sensor, settings.actuator),
                                        T=t, U=sp_full - sp0).outputs.ravel()
    steps = []
    tm = minutes(t)
    for a, b, v_from, v_to in sequence_segments(settings):
        m = (tm >= a) & (tm < b)
        for name, y in (("nonlinear", r["S_O"]), ("linear", lin)):
            sm = step_metrics(t[m] - t[m][0], y[m], v_from, v_to, band=settings.settling_band)
            steps.append({"from_g_m3": v_from, "to_g_m3": v_to, "model": name,
                          **{k.replace("_d", "_min"): (v * 1440 if k.endswith("_d") else v) for k, v in sm.items()}})
    return {"t_d": t, "setpoint": sp_full, "nonlinear": r["S_O"], "linear": lin, "KLa5": r["KLa5"]}, steps


def anti_windup_storm(sim, settings: DOLoopSettings):
    """Built-in days (default a dry and a storm day) with the reference DO loop saturating at the
    case's KLa5 limit, with and without anti-windup. The other inputs (Q_a from the nitrate loop)
    come from the plant under its own loops; the DO loop simulation replaces KLa5."""
    case = settings.anti_windup
    op = DEFAULT_CLOSED_LOOP.with_do_setpoint(case.setpoint_g_m3)
    inf = builtin_influent(list(case.days))
    xs = steady_state(sim, op, inf.data[:STEPS_PER_DAY].mean(axis=0))
    full = simulate(sim, FixedOperation(op), inf, xs)
    t = np.arange(case.n_steps) * case.dt_min / 1440
    D = np.array([np.interp(t, inf.t_d, column) for column in inf.data.T]).T
    U = np.array([np.interp(t, full.t_d, full.trace(name)) for name in INPUT_NAMES]).T
    limited = dataclasses.replace(settings.reference_pi, u_max=case.u_max_1_d)
    out = {"t_d": np.r_[t, t[-1] + t[1]], "setpoint_g_m3": case.setpoint_g_m3, "u_max": case.u_max_1_d,
           "KLa5_max_plant_loop": float(full.trace("KLa5").max())}
    for aw in (True, False):
        loop = _loop(sim.model, settings, limited, anti_windup=aw)
        r = loop.run(loop.initial_state(xs[:N_PLANT_STATES], full.inputs[0], case.setpoint_g_m3), U, D,
                     np.full(t.size, case.setpoint_g_m3), t[1])
        key = "with" if aw else "without"
        out[f"S_O_{key}"], out[f"KLa5_{key}"], out[f"command_{key}"] = r["S_O"], r["KLa5"], r["command"]
    return out


def anti_windup_summary(aw) -> dict:
    sp, umax = aw["setpoint_g_m3"], aw["u_max"]
    out = {"setpoint_g_m3": float(sp), "u_max_1_d": float(umax),
           "KLa5_max_plant_loop_1_d": float(aw["KLa5_max_plant_loop"])}
    for key in ("with", "without"):
        sat = aw[f"command_{key}"] >= umax - 1e-6
        t = aw["t_d"]
        first = np.nonzero(sat)[0]
        over = float((aw[f"S_O_{key}"][first[0]:] - sp).max()) if first.size else float("nan")
        out[key] = {"saturated_min": float(sat.sum() * (t[1] - t[0]) * 1440),
                    "max_S_O_above_setpoint_after_first_saturation_g_m3": over}
    return out


def _fopdt(summary_point) -> FOPDT:
    f = summary_point["fopdt"]
    return FOPDT(f["gain_g_m3_per_1_d"], f["tau_min"] / 1440, f["theta_min"] / 1440)


def compute(settings: DOLoopSettings = DEFAULT_SETTINGS) -> tuple[dict, dict]:
    """Every computation of the analysis: ``(summary, curves)``."""
    sim = settings.plant.simulator()
    w = settings.w_rad_d
    ref = settings.reference_pi
    points = operating_points(sim, settings.operating_setpoint_g_m3)
    point0 = operating_points(sim, settings.setpoint_sequence[0][1])[0]
    P0 = linearize(sim.model, point0)
    curves = {"w_rad_d": w}
    summary = {"points": [], "tunings": {}}
    Ps, pjws = [], []
    for k, p in enumerate(points):
        P = linearize(sim.model, p)
        Ps.append(P)
        pjws.append(frequency_response(P, w))
        curves[f"P{k}_jw"] = pjws[-1]
        kla, err = linear_vs_nonlinear_kla_step(sim, p, settings)
        for key, v in kla.items():
            curves[f"kla_step{k}_{key}"] = v
        t, y, du, fo = step_test_fopdt(sim, p, settings)
        curves[f"fopdt{k}_t_d"], curves[f"fopdt{k}_y"] = t, y
        summary["points"].append({
            "name": p.name, "note": p.note, "KLa5_1_d": _u(p, "KLa5"), "Q_a_m3_d": _u(p, "Q_a"),
            "S_O5_g_m3": float(p.x[SO5]), "states": int(P.nstates),
            "linear_vs_nonlinear_max_rel_err": err,
            "dc_gain_g_m3_per_1_d": float(P.dcgain()) if p.equilibrium else None,
            "fopdt": {"gain_g_m3_per_1_d": fo.gain, "tau_min": fo.tau_d * 1440, "theta_min": fo.theta_d * 1440,
                      "step_1_d": du}})
    # SIMC on the most demanding FOPDT (highest gain / tau: the low-load point)
    worst = max(range(len(points)), key=lambda k: summary["points"][k]["fopdt"]["gain_g_m3_per_1_d"]
                / summary["points"][k]["fopdt"]["tau_min"])
    fo = _fopdt(summary["points"][worst])
    tunings = {"reference": ref, "simc": simc_pi(fo, settings.simc_tau_c_per_theta * fo.theta_d, base=ref)}
    curves["cl_step_t_d"] = np.linspace(0, settings.linear_step_min / 1440, settings.linear_step_samples)
    for role, pi in tunings.items():
        rows = []
        for k, (P, pjw) in enumerate(zip(Ps, pjws, strict=True)):
            m, _, y = closed_loop_metrics(P, pjw, pi, settings)
            curves[f"cl_step_{role}_{k}"] = y
            rows.append({"point": points[k].name, **m})
        seq, steps = setpoint_sequence(sim, point0, P0, pi, settings)
        for key, v in seq.items():
            curves[f"seq_{role}_{key}"] = v
        summary["tunings"][role] = {"label": tuning_label(settings, role), "K": pi.K, "Ti_min": pi.Ti_d * 1440,
                                    "Tt_min": pi.Tt_d * 1440, "per_point": rows, "setpoint_steps": steps}
    summary["tuned_on_point"] = points[worst].name
    # gain scheduling: SIMC on each point's own FOPDT (what a fixed PI cannot do)
    sched = []
    for k, (P, pjw) in enumerate(zip(Ps, pjws, strict=True)):
        fok = _fopdt(summary["points"][k])
        pik = simc_pi(fok, settings.simc_tau_c_per_theta * fok.theta_d, base=ref)
        m, _, y = closed_loop_metrics(P, pjw, pik, settings)
        curves[f"cl_step_scheduled_{k}"] = y
        sched.append({"point": points[k].name, "K": pik.K, "Ti_min": pik.Ti_d * 1440, **m})
    summary["scheduled"] = sched
    # trade-off: SIMC's tau_c against the worst-case Ms and settling time over the points
    trade = []
    for tc in settings.tau_c_sweep_min:
        pi = simc_pi(fo, tc / 1440, base=ref)
        ms = [closed_loop_metrics(P, pjw, pi, settings)[0] for P, pjw in zip(Ps, pjws, strict=True)]
        trade.append({"tau_c_min": float(tc), "K": pi.K, "Ti_min": pi.Ti_d * 1440,
                      "max_Ms": max(m["Ms"] for m in ms),
                      "max_settling_min": max(m["settling_time_d"] for m in ms) * 1440})
    summary["tradeoff"] = trade
    aw = anti_windup_storm(sim, settings)
    for key, v in aw.items():
        curves[f"aw_{key}"] = np.asarray(v)
    summary["anti_windup"] = anti_windup_summary(aw)
    return summary, curves


__all__ = ["compute", "linear_vs_nonlinear_kla_step", "step_test_fopdt", "closed_loop_metrics", "setpoint_sequence",
           "anti_windup_storm", "anti_windup_summary", "tuning_label", "sequence_segments", "ROLES", "minutes"]
