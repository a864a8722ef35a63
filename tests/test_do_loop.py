"""DO-loop analysis: linear models against the nonlinear plant, FOPDT fit, SIMC, margins, anti-windup;
the analysis' settings, its cache keyed by them and the report text generated from them."""
import argparse
import dataclasses
import json
import re
import shutil

import control
import numpy as np
import pytest

from controllers.tuning import (
    FOPDT,
    LagChain,
    fit_fopdt,
    frequency_response,
    loop_metrics,
    loop_response,
    loop_transfer,
    pi_tf,
    simc_pi,
    step_metrics,
)
from experiments import do_loop_analysis as dla
from experiments.core.store import settings_key
from experiments.do_loop_analysis import AntiWindupCase, DOLoopSettings, analysis, linear_vs_nonlinear_kla_step
from experiments.do_loop_analysis.models import DOLoopSimulator
from experiments.do_loop_analysis.report import findings, metrics_rows, setup_lines, table_notes
from experiments.do_loop_analysis.run import cache_paths, load_cached
from experiments.do_loop_analysis.settings import add_arguments, settings_from_args
from plant.bsm1.linearize import frozen_steady_state, linearize, operating_points
from plant.bsm1.model import INPUT_NAMES
from plant.bsm1.system import SYSTEM_STATE_INDEX
from plant.instrumentation.loops import bsm1_do_pi, pi_law

KLA5 = INPUT_NAMES.index("KLa5")


@pytest.fixture(scope="module")
def points(sim):
    return operating_points(sim, 1.5)


def test_dc_gain_matches_finite_difference_of_the_nonlinear_plant(sim, points):
    p = points[0]
    assert p.equilibrium
    P = linearize(sim.model, p)
    i = SYSTEM_STATE_INDEX["tank5.S_O"]
    up, dn = p.u.copy(), p.u.copy()
    up[KLA5] *= 1.001
    dn[KLA5] *= 0.999
    fd = (frozen_steady_state(sim.model, p, up)[i] - frozen_steady_state(sim.model, p, dn)[i]) / (up[KLA5] - dn[KLA5])
    assert P.dcgain() == pytest.approx(fd, rel=1e-4)
    assert 0.01 < fd < 0.1  # g/m3 per 1/d: +10 1/d of KLa5 raise S_O,5 by a few tenths


def test_linear_model_predicts_small_kla_steps_of_the_nonlinear_plant(sim, points):
    curves, err = linear_vs_nonlinear_kla_step(sim, points[0])
    assert err < 0.02                      # within 2 % of the response over the first hour
    assert curves["nonlinear_+"][-1] > 0.1  # and the response is not trivially small [g/m3]


def test_linearize_rejects_unknown_signals(sim, points):
    with pytest.raises(ValueError, match="unknown input"):
        linearize(sim.model, points[0], inputs=("KLa6",))
    with pytest.raises(ValueError, match="frozen"):
        linearize(sim.model, points[0], outputs=("tank5.X_BH",))


def test_fopdt_fit_recovers_known_parameters():
    true = FOPDT(gain=0.04, tau_d=8 / 1440, theta_d=1.5 / 1440)
    t = np.linspace(0, 1 / 24, 361)
    rng = np.random.default_rng(0)
    y = true.step(t, 5.0) + rng.normal(0, 1e-4, t.size)
    fit = fit_fopdt(t, y, 5.0)
    assert fit.gain == pytest.approx(true.gain, rel=1e-2)
    assert fit.tau_d == pytest.approx(true.tau_d, rel=2e-2)
    assert fit.theta_d == pytest.approx(true.theta_d, abs=0.1 / 1440)


@pytest.mark.parametrize("tau_c, kc, ti", [(1.0, 5.0, 8.0), (3.0, 2.5, 10.0)])
def test_simc_gives_the_textbook_gains(tau_c, kc, ti):
    """Skogestad (2003): k = 1, tau = 10, theta = 1."""
    pi = simc_pi(FOPDT(1.0, 10.0, 1.0), tau_c)
    assert pi.K == pytest.approx(kc) and pi.Ti_d == pytest.approx(ti) and pi.Tt_d == pytest.approx(ti / 2)


def test_margins_of_a_known_loop():
    """L = 2 / (s + 1)^3: phase crossover at sqrt(3) with |L| = 1/4; gain crossover where (1 + w^2)^1.5 = 2."""
    m = loop_metrics(control.tf([2.0], [1, 3, 3, 1]), np.logspace(-3, 3, 20000))
    wgc = np.sqrt(2 ** (2 / 3) - 1)
    assert m["gain_margin"] == pytest.approx(4.0, rel=1e-4)
    assert m["w_phase_crossover_rad_d"] == pytest.approx(np.sqrt(3), rel=1e-4)
    assert m["w_gain_crossover_rad_d"] == pytest.approx(wgc, rel=1e-3)
    assert m["phase_margin_deg"] == pytest.approx(180 - 3 * np.degrees(np.arctan(wgc)), abs=0.1)


def test_modal_frequency_response_matches_direct_evaluation():
    sys = control.rss(40, 1, 1, strictly_proper=True)
    sys = control.ss(sys.A - 0.1 * np.eye(40), sys.B, sys.C, sys.D)
    w = np.logspace(-2, 2, 50)
    direct = np.array([(sys.C @ np.linalg.solve(1j * wk * np.eye(40) - sys.A, sys.B)).item() for wk in w])
    assert np.allclose(frequency_response(sys, w), direct, rtol=1e-8)


def test_lag_chain_reaches_90_percent_at_t90():
    lag = LagChain(t90_d=4 / 1440, n=2)
    assert lag.time_constant_d * 1440 == pytest.approx(4 / 3.89, rel=1e-3)  # BSM1's T = T90 / 3.89
    r = control.step_response(lag.tf(), T=np.array([0.0, lag.t90_d]))
    assert r.outputs.ravel()[-1] == pytest.approx(0.9, abs=1e-6)


def test_step_metrics_of_a_first_order_response():
    t = np.linspace(0, 10, 100001)
    m = step_metrics(t, 1 - np.exp(-t), 0.0, 1.0)
    assert m["rise_time_d"] == pytest.approx(np.log(9), abs=1e-3)
    assert m["settling_time_d"] == pytest.approx(np.log(50), abs=1e-3)
    assert m["overshoot_percent"] == 0.0


def test_anti_windup_prevents_overshoot_after_saturation(sim, points):
    """Set-point 2.5 g/m3 for 40 min with KLa5 limited to 130 1/d (saturates), then back to 1.5."""
    p = points[0]
    limited = dataclasses.replace(bsm1_do_pi(), u_max=130.0)
    dt = 10 / 86400
    sp = np.r_[np.full(240, 2.5), np.full(360, 1.5)]
    stuck, excess = {}, {}
    for aw in (True, False):
        loop = DOLoopSimulator(sim.model, limited, anti_windup=aw)
        r = loop.run(loop.initial_state(p.x, p.u, 1.5), p.u, p.d, sp, dt)
        assert np.max(r["command"][:240]) == pytest.approx(130.0)      # it did saturate
        after = slice(241, 241 + 90)                                    # the 15 min after the set-point drop
        stuck[aw] = np.sum(r["command"][after] >= 130.0 - 1e-9) * dt * 1440   # min still saturated
        excess[aw] = np.mean(np.abs(r["S_O"][after] - 1.5))             # g/m3
    assert stuck[True] < 0.5 and stuck[False] > 3.0                     # the wound-up integral holds it
    assert excess[False] > 1.3 * excess[True]


def test_loop_as_a_state_space_model_matches_its_frequency_response(sim, points):
    P = linearize(sim.model, points[0])
    w = np.logspace(0, 4, 7)
    L_ss = loop_transfer(P, bsm1_do_pi())                       # an LTI object for python-control's tools
    frd = loop_response(P, bsm1_do_pi(), w)
    direct = np.array([(L_ss.C @ np.linalg.solve(1j * wk * np.eye(L_ss.nstates) - L_ss.A, L_ss.B)).item()
                       + L_ss.D.item() for wk in w])
    assert np.allclose(direct, np.asarray(frd.frdata if hasattr(frd, "frdata") else frd.fresp).ravel(), rtol=1e-6)


# ----------------------------------------------------------------------------- settings, cache, report

def small_settings(**reference_pi) -> DOLoopSettings:
    """A scaled-down analysis (coarse steps, short tests, few frequencies, one storm day): about 6 s."""
    s = dataclasses.replace(DOLoopSettings(), step_dt_s=60.0, step_test_min=30.0, linear_step_samples=601,
                            sequence_end_min=45.0, setpoint_sequence=((0.0, 1.2), (5.0, 1.85), (25.0, 1.5)),
                            tau_c_sweep_min=(1.0, 4.0), frequency_points=1500,
                            anti_windup=AntiWindupCase(days=("storm",), dt_min=15.0))
    return s.with_reference_pi(**reference_pi)


def test_command_line_builds_the_settings():
    ap = add_arguments(argparse.ArgumentParser())
    assert settings_from_args(ap.parse_args([])) == DOLoopSettings()
    # the BSM1 tuning given explicitly is the default analysis (same cache key)
    explicit = settings_from_args(ap.parse_args(["--K", "25", "--Ti-min", "2.88"]))
    assert settings_key(explicit) == settings_key(DOLoopSettings())
    s = settings_from_args(ap.parse_args(["--K", "20", "--Ti-min", "3.5", "--target-ms", "1.4"]))
    assert (s.reference_pi.K, s.reference_pi.Ti_d * 1440, s.target_ms) == (20.0, 3.5, 1.4)
    assert s.plant.loops.do_tank5 == s.reference_pi and s.plant.loops.do_tank3 == bsm1_do_pi()
    assert settings_key(s) != settings_key(DOLoopSettings())


def test_settings_reject_bad_values():
    with pytest.raises(ValueError, match="setpoint_sequence"):
        dataclasses.replace(DOLoopSettings(), setpoint_sequence=((0.0, 1.2), (5.0, 1.5), (3.0, 1.0)))
    with pytest.raises(ValueError, match="target_ms"):
        dataclasses.replace(DOLoopSettings(), target_ms=0.0)
    with pytest.raises(ValueError, match="dt_min"):
        AntiWindupCase(dt_min=7.0)


@pytest.fixture
def counted_compute(monkeypatch):
    """Replace the computation by a fast stand-in that records the settings it ran with."""
    calls = []

    def fake(settings):
        calls.append(settings)
        return {"K": settings.reference_pi.K, "inf": float("inf")}, {"y": np.arange(4.0) * settings.reference_pi.K}

    monkeypatch.setattr(analysis, "compute", fake)
    return calls


def test_changing_the_pi_gain_misses_the_cache_and_changing_it_back_hits_it(tmp_path, counted_compute):
    s25, s30 = DOLoopSettings(), DOLoopSettings().with_reference_pi(K=30.0)
    assert dla.run(s25, tmp_path)["K"] == 25.0 and len(counted_compute) == 1
    assert dla.run(s30, tmp_path)["K"] == 30.0 and len(counted_compute) == 2   # another K: recomputed
    assert dla.run(s25, tmp_path)["K"] == 25.0 and len(counted_compute) == 2   # back to 25: reused
    assert dla.run(s30, tmp_path)["K"] == 30.0 and len(counted_compute) == 2
    summary, curves = load_cached(s30, tmp_path)
    assert np.array_equal(curves["y"], np.arange(4.0) * 30) and summary["inf"] == float("inf")
    jpath, npath = cache_paths(s30, tmp_path)
    assert settings_key(s30) in jpath.name and npath.exists()
    doc = json.loads(jpath.read_text())                                    # the settings in plain JSON
    assert doc["settings"]["plant"]["loops"]["do_tank5"]["K"] == 30.0 and doc["key"] == settings_key(s30)


@pytest.mark.parametrize("which, damage", [("json", "truncate"), ("npz", "truncate"), ("json", "garbage"),
                                           ("npz", "garbage"), ("npz", "missing")])
def test_a_corrupt_cache_file_is_named_in_a_warning_and_recomputed(tmp_path, counted_compute, which, damage):
    s = DOLoopSettings()
    dla.run(s, tmp_path)
    path = cache_paths(s, tmp_path)[0 if which == "json" else 1]
    if damage == "truncate":
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    elif damage == "garbage":
        path.write_bytes(b"not a cache file \x00\xff")
    else:
        path.unlink()
    with pytest.warns(RuntimeWarning, match=re.escape(str(path))):
        assert dla.run(s, tmp_path)["K"] == 25.0
    assert len(counted_compute) == 2
    assert load_cached(s, tmp_path) is not None                             # rewritten whole
    dla.run(s, tmp_path)
    assert len(counted_compute) == 2


def test_a_cache_file_of_other_settings_is_not_trusted(tmp_path, counted_compute):
    s, other = DOLoopSettings(), DOLoopSettings().with_reference_pi(K=30.0)
    dla.run(other, tmp_path)
    for src, dst in zip(cache_paths(other, tmp_path), cache_paths(s, tmp_path), strict=True):
        shutil.copy(src, dst)                                              # renamed to the default key
    with pytest.warns(RuntimeWarning, match="other settings"):
        assert dla.run(s, tmp_path)["K"] == 25.0


def test_plot_reads_only_the_cache(tmp_path):
    with pytest.raises(FileNotFoundError, match="no cached results"):
        dla.plot(small_settings(), tmp_path / "out", tmp_path / "store")


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """The scaled-down analysis with a non-BSM1 reference tuning, computed, cached and plotted."""
    root = tmp_path_factory.mktemp("do_loop")
    s = small_settings(K=20.0, Ti_min=3.5)
    summary = dla.run(s, root / "store")
    outputs = dla.plot(s, root / "out", root / "store")
    return s, summary, outputs


def test_the_analysis_runs_the_tuning_of_its_settings(small_run):
    s, summary, _ = small_run
    ref = summary["tunings"]["reference"]
    assert (ref["K"], ref["Ti_min"], ref["label"]) == (20.0, 3.5, "reference PI")
    simc = summary["tunings"]["simc"]
    assert simc["Tt_min"] == pytest.approx(simc["Ti_min"] / 2)
    assert len(summary["tradeoff"]) == 2 and len(summary["points"]) == 3
    assert summary["anti_windup"]["u_max_1_d"] == 240.0
    assert load_cached(s, small_run[2]["report"].parent.parent / "store")[0] == summary


def test_report_set_up_text_carries_the_tuning_and_targets_that_ran(small_run):
    s, summary, _ = small_run
    text = " ".join(setup_lines(s, summary) + findings(s, summary) + table_notes(s))
    assert "K 20 (1/d)/(g/m3), Ti 3.5 min" in text
    assert "K 25" not in text and "2.88" not in text
    assert "Targets set for this analysis: Ms < 1.6 and 2 % settling within 15 min" in text
    assert "issue" not in text.lower()
    assert "1.85 g/m3 at 5 min, 1.50 g/m3 at 25 min, until 45 min" in text
    assert "steps of 60 s" in text and "storm" in text
    assert {r[0] for r in metrics_rows(s, summary)} == {"reference PI", "SIMC (tau_c = theta)", "SIMC scheduled"}
    assert all(r[2] == "20.0" and r[3] == "3.50" for r in metrics_rows(s, summary) if r[0] == "reference PI")
    default = " ".join(setup_lines(DOLoopSettings(), summary))
    assert "K 25 (1/d)/(g/m3), Ti 2.88 min" in default


def test_report_pdf_carries_the_tuning_that_ran(small_run, pdf_text):
    _, _, outputs = small_run
    pdf = outputs["report"]
    assert pdf.exists() and pdf.stat().st_size > 10000
    assert all(p.exists() for name, ps in outputs.items() if name != "report" for p in ps)
    flat = pdf_text(pdf)
    assert "K 20 (1/d)/(g/m3), Ti 3.5 min" in flat and "Targets set for this analysis" in flat
    assert "K 25" not in flat and "of the issue" not in flat
    s, summary, _ = small_run
    for row in metrics_rows(s, summary):                                # the table's cells as computed
        assert " ".join(row[1:]) in flat, row


def test_pi_transfer_function_is_k_times_one_plus_one_over_ti_s():
    """pi_tf against the textbook PI, K (1 + 1/(Ti s)), evaluated by hand at a few frequencies."""
    p = bsm1_do_pi()
    for w in (10.0, 300.0, 5000.0):  # rad/d
        expected = p.K * (1.0 + 1.0 / (p.Ti_d * 1j * w))
        assert complex(pi_tf(p)(1j * w)) == pytest.approx(expected, rel=1e-12)


def test_pi_transfer_function_and_the_plants_pi_law_give_the_same_step_response():
    """A unit error step: the PI law in the plant (dI/dt = K/Ti e, u = offset + K e + I, unsaturated)
    gives u - offset = K (1 + t/Ti); the transfer function's step response must be the same ramp."""
    p = dataclasses.replace(bsm1_do_pi(), u_min=-1e9, u_max=1e9)
    t = np.linspace(0.0, 0.01, 11)  # d
    _, y = control.step_response(pi_tf(p) * control.tf([1.0], [1e-9, 1.0]), T=t)  # proper: a 1e-9 d lag
    integral = p.K / p.Ti_d * t                # dI/dt = K/Ti * e with e = 1
    u, _ = pi_law(1.0, 0.0, integral, p)       # e = setpoint - measurement = 1
    assert np.asarray(y).ravel()[1:] == pytest.approx(np.asarray(u)[1:] - p.offset, rel=1e-6)
