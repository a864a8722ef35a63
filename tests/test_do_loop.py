"""DO-loop analysis: linear models against the nonlinear plant, FOPDT fit, SIMC, margins, anti-windup."""
import control
import numpy as np
import pytest

from controllers.do_loop import (DOLoopSimulator, FOPDT, LagChain, fit_fopdt, frequency_response,
                                 loop_metrics, simc_pi, step_metrics)
from plant.loops import bsm1_do_pi
from plant.components import reactor_index
from plant.linearize import frozen_steady_state, linearize, operating_points


@pytest.fixture(scope="module")
def points(sim):
    return operating_points(sim, 1.5)


def test_dc_gain_matches_finite_difference_of_the_nonlinear_plant(sim, points):
    p = points[0]
    assert p.equilibrium
    P = linearize(sim.model, p)
    i = reactor_index(5, "S_O")
    up, dn = p.u.copy(), p.u.copy()
    up[7] *= 1.001
    dn[7] *= 0.999
    fd = (frozen_steady_state(sim.model, p, up)[i] - frozen_steady_state(sim.model, p, dn)[i]) / (up[7] - dn[7])
    assert P.dcgain() == pytest.approx(fd, rel=1e-4)
    assert 0.01 < fd < 0.1  # g/m3 per 1/d: +10 1/d of KLa5 raise S_O,5 by a few tenths


def test_linear_model_predicts_small_kla_steps_of_the_nonlinear_plant(sim, points):
    from experiments.do_loop_analysis import linear_vs_nonlinear_kla_step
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
    import dataclasses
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
    from controllers.do_loop import loop_response, loop_transfer
    P = linearize(sim.model, points[0])
    w = np.logspace(0, 4, 7)
    L_ss = loop_transfer(P, bsm1_do_pi())                       # an LTI object for python-control's tools
    frd = loop_response(P, bsm1_do_pi(), w)
    direct = np.array([(L_ss.C @ np.linalg.solve(1j * wk * np.eye(L_ss.nstates) - L_ss.A, L_ss.B)).item()
                       + L_ss.D.item() for wk in w])
    assert np.allclose(direct, np.asarray(frd.frdata if hasattr(frd, "frdata") else frd.fresp).ravel(), rtol=1e-6)
