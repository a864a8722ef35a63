"""The BSM1 sensors and actuators: response times, noise, saturation, and what a controller may read.

The numbers are the BSM1 description's (sensorinit.m): class A T90 = 1 min (2 lags), class B0
T90 = 10 min (8 lags), KLa actuator T90 = 4 min (2 lags), noise sd = 2.5 % of the upper limit.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from plant.bsm1.simulator import Simulator
from plant.bsm1.steady_state import steady_state
from plant.inputs.influent import read_influent
from plant.instrumentation.noise import NoiseSequence
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP, OPEN_LOOP, Operation
from plant.instrumentation.sensors import BSM1, BSM1_NOISE_FREE, IDEAL, Instrumentation, Sensor
from plant.simulation.contract import FixedOperation, Observation
from plant.simulation.loop import simulate


@pytest.fixture(scope="module")
def noise_free():
    return Simulator(instrumentation=BSM1_NOISE_FREE)


@pytest.fixture(scope="module")
def const_row(bsm1_data):
    return read_influent(bsm1_data / "constinfluent.ascii").data[0]


@pytest.fixture(scope="module")
def inf(bsm1_data):
    return read_influent(bsm1_data / "dryinfluent.ascii")


def _share_after(sim, x0, d, op, state_prefix, n_states, target, start, t_min):
    """Set the chain ``state_prefix.1..n`` to ``start``, integrate ``t_min`` minutes in one step and
    return the share of the way to ``target`` its last state has covered (0.9 at T90). One step, as
    the simulation makes them: restarting CVODES every few seconds would add its start-up error."""
    x = x0.copy()
    for i in range(n_states):
        x[sim.state_index[f"{state_prefix}.{i + 1}"]] = start
    x = sim.step(x, op, d, d, t_min / 1440)
    return (x[sim.state_index[f"{state_prefix}.{n_states}"]] - start) / (target - start)


def test_class_a_do_sensor_and_class_b0_nitrate_sensor_respond_in_their_t90(noise_free, const_row):
    op = OPEN_LOOP.vector()  # loops off: the sensors only watch a steady plant
    x = steady_state(noise_free, OPEN_LOOP, const_row)
    do_true, no_true = x[noise_free.state_index["tank5.S_O"]], x[noise_free.state_index["tank2.S_NO"]]
    # 90 % at T90 (the official factors 3.89 and 11.7724 put it 0.01 % early); +-0.002 is +-0.3 % of T90
    # on the response's slope there, so 1 or 3 lags, or T90 off by 1 %, fail
    for prefix, n, true, t90 in (("sensor.tank5.S_O", 2, do_true, 1.0), ("sensor.tank2.S_NO", 8, no_true, 10.0)):
        assert _share_after(noise_free, x, const_row, op, prefix, n, true, 0.0, t90) == pytest.approx(0.9, abs=2e-3)
        assert _share_after(noise_free, x, const_row, op, prefix, n, true, 0.0, 0.97 * t90) < 0.9 - 2e-3
        assert _share_after(noise_free, x, const_row, op, prefix, n, true, 0.0, 1.03 * t90) > 0.9 + 2e-3


def test_the_kla_actuator_reaches_a_new_command_in_4_min(noise_free, const_row):
    x = steady_state(noise_free, OPEN_LOOP, const_row)
    new = dataclasses.replace(OPEN_LOOP, KLa_d=(0.0, 0.0, 240.0, 240.0, 120.0)).vector()
    assert x[noise_free.state_index["actuator.KLa5.2"]] == pytest.approx(84.0, rel=1e-9)
    def share(t_min):
        return _share_after(noise_free, x, const_row, new, "actuator.KLa5", 2, 120.0, 84.0, t_min)

    assert share(4.0) == pytest.approx(0.9, abs=2e-3) and share(3.88) < 0.9 - 2e-3
    # the plant sees the actuator's output, not the command
    x1 = noise_free.step(x, new, const_row, const_row, 1 / 1440)
    assert noise_free.applied_inputs(x1, new, const_row)[0, 7] < 100.0


def test_noise_has_the_description_sd_and_does_not_depend_on_the_order_it_is_read():
    seq = NoiseSequence(BSM1, seed=3)
    t = np.arange(0, 5, 1 / 1440)  # 5 days of 1-min samples
    e = seq.at(t)
    assert e.shape == (len(BSM1.stateful_sensors), t.size)
    n = t.size
    # standard normal: sd within 3 standard errors (sd of a sample sd ~ 1/sqrt(2n)), mean within 3/sqrt(n)
    assert np.all(np.abs(e.std(axis=1) - 1) < 3 / np.sqrt(2 * n))
    assert np.all(np.abs(e.mean(axis=1)) < 3 / np.sqrt(n))
    assert abs(np.corrcoef(e[0], e[1])[0, 1]) < 3 / np.sqrt(n)  # independent streams per sensor
    later = NoiseSequence(BSM1, seed=3)
    assert np.array_equal(later.at(t[::-1])[:, ::-1], e)  # day blocks: any order, same numbers
    assert not np.array_equal(NoiseSequence(BSM1, seed=4).at(t[:100]), e[:, :100])
    half = seq.at(0.5 / 1440)  # linear between the 1-min samples
    assert np.allclose(half, (e[:, 0] + e[:, 1]) / 2)
    assert [s.noise_sd for s in BSM1.stateful_sensors][:2] == [0.25, 0.5]  # 2.5 % of 10 and 20 g/m3


@pytest.fixture(scope="module")
def day_runs(noise_free, inf):
    noisy = Simulator(instrumentation=BSM1)
    x0 = steady_state(noise_free, DEFAULT_CLOSED_LOOP, inf.data[:96].mean(axis=0))
    ctrl = FixedOperation(DEFAULT_CLOSED_LOOP)
    runs = {name: simulate(s, ctrl, inf, x0, n_steps=96, noise_seed=seed)
            for name, s, seed in (("quiet", noise_free, 0), ("a", noisy, 0), ("a again", noisy, 0), ("b", noisy, 1))}
    return runs


def test_the_do_loop_acts_on_its_noisy_sensor_and_the_same_seed_gives_the_same_run(day_runs):
    quiet, a = day_runs["quiet"], day_runs["a"]
    assert np.array_equal(a.states, day_runs["a again"].states)
    assert not np.array_equal(a.states, day_runs["b"].states)
    # with noise the PI's KLa (through the actuator) departs from the noise-free loop's by about the
    # proportional action on the noise, K * sd = 25 (1/d)/(g/m3) * 0.25 g/m3 = 6.25 1/d (measured 6.2)
    assert 0.5 * 6.25 < np.std(a.trace("KLa5") - quiet.trace("KLa5")) < 1.5 * 6.25
    # and the true DO wanders around the set-point more than without noise, still centred on it
    so_q, so_a = quiet.trace("tank5.S_O")[48:], a.trace("tank5.S_O")[48:]
    assert np.std(so_a - 2.0) > np.std(so_q - 2.0)
    assert abs(np.mean(so_a) - 2.0) < 0.05


def test_a_sensor_beyond_its_range_saturates_and_is_counted(inf):
    narrow = BSM1_NOISE_FREE.with_sensor(Sensor("tank5.S_O", "A", 0.0, 1.0))
    sim = Simulator(instrumentation=narrow)
    x0 = steady_state(sim, DEFAULT_CLOSED_LOOP.with_do_setpoint(0.8), inf.data[:96].mean(axis=0))
    seen = []

    class Reader(FixedOperation):
        def act(self, obs):
            seen.append(obs.measured("tank5.S_O"))
            return self.operation, {}

    res = simulate(sim, Reader(DEFAULT_CLOSED_LOOP), inf, x0, n_steps=16)  # set-point 2 above the range
    assert max(seen) == 1.0 and res.meta["sensor_saturations"]["tank5.S_O"] >= 8
    # the loop sees at most 1 g/m3 against its set-point of 2: it drives KLa5 to the top of its range
    assert res.trace("KLa5")[-1] == pytest.approx(360.0, rel=1e-3)


def test_unknown_signals_and_bad_sensors_are_named():
    obs = Observation.from_state(0.0, np.zeros(149), np.zeros(14))
    with pytest.raises(KeyError, match="tank5.S_XX.*tank5.S_O"):
        obs.measured("tank5.S_XX")
    with pytest.raises(ValueError, match="no true state"):
        Observation(0.0, None, np.zeros(14), measurements={"tank5.S_O": 2.0}).get("tank5.S_O")
    with pytest.raises(ValueError, match="tank9.S_O.*not measurable"):
        Sensor("tank9.S_O")
    with pytest.raises(ValueError, match="sensor_class"):
        Sensor("tank5.S_O", "Z")
    with pytest.raises(ValueError, match="measured twice"):
        Instrumentation(sensors=(Sensor("tank5.S_O"), Sensor("tank5.S_O", "B0")))
    with pytest.raises(ValueError, match="range_max"):
        Sensor("tank5.S_O", "A", 5.0, 1.0)


def test_a_controller_that_reads_the_true_state_needs_an_oracle(inf):
    sim = Simulator(instrumentation=IDEAL)

    class Peeker(FixedOperation):
        reads_true_state = True

    x0 = steady_state(sim, DEFAULT_CLOSED_LOOP, inf.data[:96].mean(axis=0))
    with pytest.raises(ValueError, match="oracle=True"):
        simulate(sim, Peeker(Operation()), inf, x0, n_steps=2)
    res = simulate(sim, Peeker(Operation()), inf, x0, n_steps=2, oracle=True)
    assert res.meta["oracle"] is True


def test_ideal_instrumentation_is_the_plant_without_sensor_states():
    sim = Simulator(instrumentation=IDEAL)
    assert sim.n_states == 149 and sim.n_loop_noise == 0
    assert Simulator(instrumentation=BSM1).n_states == 149 + 2 + 8 + 8 + 2 + 2 + 2


def test_the_buffered_sensor_read_gives_exactly_the_measure_function(inf):
    """``read_sensors`` (what every step's observation uses) is ``measure`` without its DM
    conversions: the same numbers to the last bit, for states and influent rows that differ."""
    sim = Simulator(instrumentation=BSM1)
    x = steady_state(sim, DEFAULT_CLOSED_LOOP, inf.data[0])
    rng = np.random.default_rng(0)
    for k in (0, 40, 95):
        xk = x * (1 + 0.1 * rng.standard_normal(x.size))
        got = sim.read_sensors(xk, inf.data[k])
        want = np.asarray(sim.measure(xk, inf.data[k])).ravel()
        assert got.tobytes() == want.tobytes()
    # each call reads its own arguments and returns its own array (no stale buffer is handed out);
    # an ideal influent-flow sensor reads the influent row itself
    ideal = Simulator()
    q = list(IDEAL.signals).index("influent.Q")
    a = ideal.read_sensors(ideal.initial_guess(), inf.data[0])
    b = ideal.read_sensors(ideal.initial_guess(), inf.data[60])
    assert (a[q], b[q]) == (inf.data[0][-1], inf.data[60][-1])
    assert inf.data[60][-1] != inf.data[0][-1]
