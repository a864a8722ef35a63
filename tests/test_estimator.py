"""The EKF of the measured signals: it finds the plant's state from a wrong start, and it refuses an
outlier with a record instead of following it."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controllers.estimator import EKFSettings, ExtendedKalmanFilter
from controllers.registry import ControllerContext, spec
from plant.bsm1.simulator import PlantSetup
from plant.bsm1.steady_state import steady_state
from plant.inputs.influent import read_influent
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
from plant.instrumentation.sensors import BSM1
from plant.simulation.loop import Stepping

SETUP = PlantSetup(instrumentation=BSM1)
OP = DEFAULT_CLOSED_LOOP.with_do_setpoint(1.5)


@pytest.fixture(scope="module")
def case(bsm1_data):
    sim = SETUP.simulator()
    inf = read_influent(bsm1_data / "dryinfluent.ascii")
    x_true = steady_state(sim, OP, inf.data[:96].mean(axis=0))
    guess = x_true.copy()
    for k in range(1, 6):  # 2 g N/m3 too much ammonium in every tank
        guess[sim.state_index[f"tank{k}.S_NH"]] += 2.0
    return sim, inf, x_true, guess


def _track(sim, inf, x_true, guess, n_steps, settings=None, tamper=None):
    ekf = ExtendedKalmanFilter(sim, settings)
    ekf.reset(guess)
    run = Stepping(sim, inf, x_true, n_steps=n_steps, noise_seed=0)
    i = sim.state_index["tank5.S_NH"]
    err, prev = [], None
    while not run.done:
        obs = run.observation()
        if tamper is not None:
            obs = tamper(obs)
        x = ekf.x if prev is None else ekf.update(obs, OP.vector(), prev.influent, obs.t_d - prev.t_d)
        err.append(abs(x[i] - run.X[run.k][i]))
        prev = obs
        run.advance(OP)
    return ekf, np.array(err)


def test_the_ekf_finds_the_ammonium_from_a_start_2_g_m3_off(case):
    sim, inf, x_true, guess = case
    ekf, err = _track(sim, inf, x_true, guess, 48)
    model_only, err_model = _track(sim, inf, x_true, guess, 48, EKFSettings(innovation_bound_sd=1e-9,
                                                                                  reinit_after_rejections=0))
    assert err[0] == pytest.approx(2.0)
    # in the first 2 h the sensors (NH4 class B0, sd 0.5 g/m3) pull the estimate in (measured: 0.58 after
    # 15 min, 0.008-0.26 after 1 h) far faster than the model alone forgets the start as the tanks are
    # flushed (1.52 after 15 min, 0.8 after 1 h); after 3 h both are within 0.3 g/m3
    assert err[1] < 0.5 * err_model[1] and err[1:9].mean() < 0.4 * err_model[1:9].mean()
    assert err[12:].mean() < 0.3
    assert ekf.n_rejected == 0 and model_only.n_rejected == 47


def test_an_outlier_is_refused_with_its_time_and_not_followed(case):
    sim, inf, x_true, _ = case

    def tamper(obs):
        if abs(obs.t_d - 0.25) < 1e-6:  # one reading of 15 g N/m3 NH4 at 6:00
            m = dict(obs.measurements, **{"tank5.S_NH": 15.0})
            return dataclasses.replace(obs, measurements=m)
        return obs

    ekf, err = _track(sim, inf, x_true, x_true, 30, tamper=tamper)
    assert ekf.n_rejected == 1 and "tank5.S_NH" in ekf.failures[0][1]
    assert ekf.failures[0][0] == pytest.approx(0.25, abs=1e-6)
    assert err.max() < 0.5


def test_the_estimating_nmpc_does_not_read_the_true_state(case):
    sim, inf, _, _ = case
    ctx = ControllerContext.of_run(sim, inf, plant=SETUP)
    ekf_nmpc = spec("nmpc", forecast="diurnal", state_source="ekf").build(ctx)
    oracle = spec("nmpc", forecast="diurnal").build(ctx)
    assert not ekf_nmpc.reads_true_state and oracle.reads_true_state
    assert "EKF" in ekf_nmpc.name and "oracle" in oracle.name
    with pytest.raises(ValueError, match="state_source"):
        spec("nmpc", state_source="kalman")


def test_a_start_refused_again_and_again_restarts_the_covariance(case, bsm1_data):
    """A start from the steady state of the wettest rain day (nitrifiers washed out, NH4 17.6 against
    a true 0.9 g N/m3): the model, which carries the particulates, keeps pulling the NH4 estimate away,
    the readings end up beyond the outlier bound, and refusing them forever leaves the estimate lost
    (measured: 16-21 g/m3 off after 6-12 h). After 4 refusals running the covariance starts afresh and
    the readings pull the estimate back (measured: 2.6-9.6 off, mean 4.0 over hours 3-12): bounded, not
    cured, because the washed-out nitrifiers are carried, not estimated; hence the nominal start."""
    sim, inf, x_true, _ = case
    rain = read_influent(bsm1_data / "raininfluent.ascii")
    k = 12 * int(np.argmax([rain.data[j:j + 96, -1].mean() for j in range(0, len(rain) - 96, 12)]))
    far = steady_state(sim, OP, rain.data[k:k + 96].mean(axis=0))
    assert far[sim.state_index["tank5.S_NH"]] > 15 and far[sim.state_index["tank5.X_BA"]] < 1
    stuck, err_stuck = _track(sim, inf, x_true, far, 48, EKFSettings(reinit_after_rejections=0))
    ekf, err = _track(sim, inf, x_true, far, 48)
    assert stuck.n_reinitialised == 0 and stuck.n_rejected >= 30
    assert err_stuck[12:].mean() > 12.0
    assert ekf.n_reinitialised >= 2 and "re-initialised" in " ".join(m for _, m in ekf.failures)
    assert err[12:].mean() < 0.4 * err_stuck[12:].mean()
    assert err[12:].mean() > 1.0   # the limit of a filter that carries the particulates


def test_an_estimating_nmpc_carried_on_from_a_run_s_end_estimates_as_one_run_over_both(case):
    """``get_state`` at a run's end and ``set_state`` in the next run's controller carry the EKF on (the
    scoreboard's dry run into its weather runs): the next controller's first estimate is the one an
    unbroken run makes there, whatever its own ``estimator_start`` (here 2 g N/m3 of NH4 off)."""
    import json

    from plant.instrumentation.sensors import BSM1_NOISE_FREE

    _, inf, x_true, guess = case
    setup = PlantSetup(instrumentation=BSM1_NOISE_FREE)  # no noise: the split run sees the same readings
    sim = setup.simulator()
    nmpc_spec = spec("nmpc", forecast="diurnal", state_source="ekf", horizon_d=0.25)
    unbroken = nmpc_spec.build(ControllerContext.of_run(sim, inf, plant=setup, estimator_start=x_true))
    assert unbroken.get_state() is None
    run = Stepping(sim, inf, x_true, n_steps=3)
    estimates, obs_list, carried = [], [], None
    while not run.done:
        obs = run.observation()
        if run.k == 2:
            carried = json.loads(json.dumps(unbroken.get_state()))  # plain JSON data, as the store keeps it
        op, _ = unbroken.act(obs)
        estimates.append(unbroken.system_state(obs).copy())
        obs_list.append(obs)
        run.advance(op)
    i = sim.state_index["tank5.S_NH"]
    fresh = nmpc_spec.build(ControllerContext.of_run(sim, inf, plant=setup, estimator_start=guess))
    fresh.act(obs_list[2])
    assert abs(fresh.system_state(obs_list[2])[i] - estimates[2][i]) > 0.1  # its own start is another estimate
    next_run = nmpc_spec.build(ControllerContext.of_run(sim, inf, plant=setup, estimator_start=guess))
    next_run.set_state(carried)
    next_run.reset(seed=0)  # a run resets its controller after restoring it: the carried estimate stays
    next_run.act(obs_list[2])
    # not bitwise: the unbroken run's interval is a difference of times, one ulp off the decision interval the
    # carried state names, and the integrator's steps follow it (measured: 8e-9 relative at most)
    np.testing.assert_allclose(next_run.system_state(obs_list[2]), estimates[2], rtol=1e-7, atol=1e-9)
    with pytest.raises(ValueError, match="covariance"):
        next_run.set_state(dict(carried, P=[[1.0]]))
