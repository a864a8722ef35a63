"""The simulation loop and its result: save/load, named traces, decision interval, partial results."""
import re

import numpy as np
import pytest

from controllers.operator import Operator
from plant.bsm1.layout import reactor_index
from plant.economics.cost import StepCost
from plant.errors import PlantError
from plant.inputs.influent import Influent
from plant.inputs.weather import weather_influent
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
from plant.simulation.loop import simulate
from plant.simulation.result import SimulationResult

SETPOINTS = {"dry": 1.20, "rain": 1.85, "storm": 1.50}  # the operator's rule, written out


@pytest.fixture(scope="module")
def inf():
    """13 samples across the boundary of a dry day and a rain day (seed 7: dry, rain)."""
    full = weather_influent(2, seed=7)
    assert full.weather[0] == "dry" and full.weather[96] == "rain"
    return full.slice(90, 103)


@pytest.fixture(scope="module")
def run(sim, closed_loop_ss, inf):
    return simulate(sim, Operator(), inf, closed_loop_ss, step_summary=StepCost(), seed=0)


def _same(a, b):
    assert type(a) is type(b)
    if a is None:
        return
    np.testing.assert_array_equal(a, b)


def _assert_same_result(loaded: SimulationResult, res: SimulationResult):
    for name in SimulationResult.ARRAYS:
        _same(getattr(loaded, name), getattr(res, name))
    for group in ("infos", "steps", "traces"):
        a, b = getattr(loaded, group), getattr(res, group)
        assert sorted(a) == sorted(b), group
        for k in b:
            np.testing.assert_array_equal(a[k], b[k])
    assert loaded.weather == res.weather and isinstance(loaded.weather, tuple)
    assert loaded.meta == res.meta


def test_a_full_result_survives_save_and_load_unchanged(run, tmp_path):
    assert run.infos and run.steps and run.weather is not None  # the fields the round trip must carry
    assert {"dry", "rain"} <= set(run.weather)
    path = tmp_path / "sub" / "full.npz"
    run.save(path)
    loaded = SimulationResult.load(path)
    _assert_same_result(loaded, run)
    assert loaded.end_state is None
    np.testing.assert_array_equal(loaded.final_state, run.states[-1])
    assert not list(path.parent.glob(".*tmp*"))  # the temporary file of the atomic write is gone


def test_a_compact_result_survives_save_and_load_with_traces_and_end_state(run, tmp_path):
    names = ("tank5.S_NH", "KLa5", "DO5_setpoint_g_m3", "cost_EUR")
    small = run.compact(names)
    assert small.states is None and small.inputs is None and sorted(small.traces) == sorted(names)
    path = tmp_path / "compact.npz"
    small.save(path)
    loaded = SimulationResult.load(path)
    _assert_same_result(loaded, small)
    np.testing.assert_array_equal(loaded.end_state, run.states[-1])
    np.testing.assert_array_equal(loaded.final_state, run.states[-1])
    np.testing.assert_array_equal(loaded.trace("tank5.S_NH"), run.states[:, reactor_index(5, "S_NH")])
    np.testing.assert_array_equal(loaded.trace("cost_EUR"), run.steps["cost_EUR"])
    assert loaded.weather == run.weather


def test_loading_a_truncated_or_foreign_file_raises_value_error_naming_the_file(run, tmp_path):
    path = tmp_path / "cut.npz"
    run.save(path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match=re.escape(str(path))):
        SimulationResult.load(path)
    other = tmp_path / "not_a_result.npz"
    other.write_text("hello")
    with pytest.raises(ValueError, match=re.escape(str(other))):
        SimulationResult.load(other)


def test_trace_reads_states_operation_slots_inputs_and_step_values_by_name(run):
    n = run.n_steps
    np.testing.assert_array_equal(run.trace("tank5.S_NH"), run.states[:, reactor_index(5, "S_NH")])
    np.testing.assert_array_equal(run.trace("tank3.S_O"), run.states[:, reactor_index(3, "S_O")])
    # the operator's set-point per weather label, in effect from each sample
    expected_sp = [SETPOINTS[w] for w in run.weather]
    np.testing.assert_array_equal(run.trace("DO5_setpoint_g_m3")[:n], expected_sp[:n])
    # inputs the operation fixes: Q_w 385 m3/d and KLa1 0 1/d (tank 1 unaerated), KLa3 240 1/d (no loop)
    np.testing.assert_array_equal(run.trace("Q_w"), np.full(n + 1, 385.0))
    np.testing.assert_array_equal(run.trace("KLa1"), np.zeros(n + 1))
    np.testing.assert_array_equal(run.trace("KLa3"), np.full(n + 1, 240.0))
    assert np.all(run.trace("KLa5") > 0) and not np.allclose(run.trace("KLa5"), 84.0)  # the DO loop's output
    cost = run.trace("cost_EUR")
    assert cost.shape == (n,) and np.all(cost > 0)
    np.testing.assert_allclose(cost, run.trace("energy_EUR") + run.trace("sludge_EUR") + run.trace("fines_EUR"))
    np.testing.assert_array_equal(run.trace("DO_setpoint_g_m3"), expected_sp[:n])  # the operator's info


def test_trace_of_an_unknown_name_raises_key_error_listing_what_is_available(run):
    with pytest.raises(KeyError, match="tank9.S_NH") as exc:
        run.trace("tank9.S_NH")
    msg = str(exc.value)
    for name in ("cost_EUR", "fines_EUR", "decision_time_s", "DO_setpoint_g_m3", "tank5.S_NH", "KLa5"):
        assert name in msg
    small = run.compact(["tank5.S_O"])
    with pytest.raises(KeyError, match="available: .*tank5.S_O"):
        small.trace("tank5.S_NH")  # not kept by compact


class _Counting:
    """A tiny controller: a new DO set-point at every call, the call number as info."""

    name = "counting"
    SETPOINTS = (1.0, 1.5, 2.0, 2.5, 3.0)

    def __init__(self):
        self.times = []

    def reset(self, *, seed=None):
        self.times = []

    def act(self, obs):
        self.times.append(obs.t_d)
        sp = self.SETPOINTS[(len(self.times) - 1) % len(self.SETPOINTS)]
        return DEFAULT_CLOSED_LOOP.with_do_setpoint(sp), {"call": len(self.times)}


@pytest.mark.parametrize("every", [1, 3, 4])
def test_the_controller_is_asked_every_k_steps_and_its_operation_held_in_between(sim, closed_loop_ss, inf, every):
    n = 10
    ctrl = _Counting()
    res = simulate(sim, ctrl, inf, closed_loop_ss, n_steps=n, decision_every=every)
    decisions = list(range(0, n, every))
    assert len(ctrl.times) == len(decisions)
    np.testing.assert_allclose(ctrl.times, inf.t_d[0] + np.array(decisions) / 96, atol=1e-12)
    held = [ctrl.SETPOINTS[k // every % len(ctrl.SETPOINTS)] for k in range(n)]
    sp = res.trace("DO5_setpoint_g_m3")
    np.testing.assert_array_equal(sp[:n], held)
    assert sp[n] == held[-1]  # the last operation stays in effect at the final sample
    calls = res.infos["call"]
    np.testing.assert_array_equal(calls[decisions], np.arange(1, len(decisions) + 1))
    assert np.all(np.isnan(np.delete(calls, decisions)))  # no decision between decision times


def _fail_at_step(sim, monkeypatch, k_fail):
    real = sim.step
    done = []

    def step(xs, op, d0, d1, dt, t_d=float("nan"), noise_knots=None):
        if len(done) == k_fail:
            raise PlantError(f"injected failure at t = {t_d:.6f} d", t_d, np.array(xs))
        done.append(t_d)
        return real(xs, op, d0, d1, dt, t_d=t_d, noise_knots=noise_knots)
    monkeypatch.setattr(sim, "step", step)


def test_a_plant_error_carries_the_partial_result_of_the_steps_done(sim, closed_loop_ss, inf, run, monkeypatch):
    _fail_at_step(sim, monkeypatch, 5)
    with pytest.raises(PlantError, match="injected failure") as exc:
        simulate(sim, Operator(), inf, closed_loop_ss, step_summary=StepCost(), seed=0)
    part = exc.value.partial
    assert part.n_steps == 5
    np.testing.assert_array_equal(part.t_d, run.t_d[:6])
    np.testing.assert_array_equal(part.states, run.states[:6])  # the states reached before the failure
    np.testing.assert_array_equal(part.influent, run.influent[:6])
    assert part.weather == run.weather[:6]
    for key in StepCost.TERMS:
        np.testing.assert_array_equal(part.steps[key], run.steps[key][:5])
    np.testing.assert_array_equal(part.trace("DO5_setpoint_g_m3"), run.trace("DO5_setpoint_g_m3")[:6])


def test_a_nan_or_negative_influent_value_is_refused_naming_its_column_and_time(inf):
    data = inf.data.copy()
    data[6, 0] = np.nan  # S_I of sample 6
    with pytest.raises(ValueError, match=r"with a NaN: S_I = nan at t = 1\.0000 d \(sample 6\)"):
        Influent(inf.t_d, data, inf.weather, source="with a NaN")
    data = inf.data.copy()
    data[3, -1] = -5.0
    with pytest.raises(ValueError, match=r"negative: Q = -5\.0 at t = 0\.9688 d \(sample 3\)"):
        Influent(inf.t_d, data, inf.weather, source="negative")


def test_a_partial_result_is_consistent_and_can_be_saved_and_loaded(sim, closed_loop_ss, inf, monkeypatch, tmp_path):
    _fail_at_step(sim, monkeypatch, 5)
    with pytest.raises(PlantError) as exc:
        simulate(sim, Operator(), inf, closed_loop_ss, step_summary=StepCost(), seed=0)
    part = exc.value.partial
    for key, values in {**part.infos, **part.steps}.items():
        assert values.shape == (part.n_steps,), key
    part.save(tmp_path / "partial.npz")
    assert SimulationResult.load(tmp_path / "partial.npz").n_steps == 5


def test_over_a_decision_interval_the_controller_sees_the_summed_step_summary(sim, closed_loop_ss, inf):
    """With a decision every 3 steps and a step summary of 1 per step, each decision after the first
    sees 3 (the interval's total, e.g. its cost), not the last step's 1."""
    seen = []

    class Recorder:
        name = "recorder"

        def reset(self, *, seed=None):
            pass

        def act(self, obs):
            seen.append(None if obs.last_step is None else obs.last_step["one"])
            return DEFAULT_CLOSED_LOOP, {}

    simulate(sim, Recorder(), inf, closed_loop_ss, n_steps=9, decision_every=3,
             step_summary=lambda *args: {"one": 1.0})
    assert seen == [None, 3.0, 3.0]


class _SwitchAt:
    """The operator until ``t_d``, then a constant 2.5 g/m3: a run that does what another did, then not."""

    def __init__(self, t_d: float):
        self.t_d, self.op, self.name = t_d, Operator(), "switch"

    def reset(self, *, seed=None):
        self.op.reset(seed=seed)

    def act(self, obs):
        if obs.t_d < self.t_d:
            return self.op.act(obs)
        return DEFAULT_CLOSED_LOOP.with_do_setpoint(2.5), {"late": 1.0}


def _noisy_sim():
    from plant.bsm1.simulator import PlantSetup
    from plant.instrumentation.sensors import BSM1
    return PlantSetup(instrumentation=BSM1).simulator()


def test_a_replayed_tape_gives_the_numbers_of_simulating_it_and_stops_where_the_run_departs(inf):
    from plant.bsm1.steady_state import steady_state
    from plant.simulation.loop import Tape

    sim = _noisy_sim()
    x0 = steady_state(sim, DEFAULT_CLOSED_LOOP, inf.data.mean(axis=0))
    donor = simulate(sim, Operator(), inf, x0, step_summary=StepCost(), seed=3)
    tape = Tape.of(donor, 10)
    t_switch = float(inf.t_d[6])                      # the operator's first 6 decisions, then its own
    plain = simulate(sim, _SwitchAt(t_switch), inf, x0, step_summary=StepCost(), seed=3)
    replayed = simulate(sim, _SwitchAt(t_switch), inf, x0, step_summary=StepCost(), seed=3, tape=tape)
    assert replayed.meta.pop("replayed_steps") == 6
    for name in ("states", "operations", "inputs"):
        np.testing.assert_array_equal(getattr(replayed, name), getattr(plain, name))
    assert sorted(replayed.steps) == sorted(plain.steps)
    for k in plain.steps:
        np.testing.assert_array_equal(replayed.steps[k], plain.steps[k])
    for k in set(plain.infos) - {"decision_time_s"}:
        np.testing.assert_array_equal(replayed.infos[k], plain.infos[k])
    assert not np.array_equal(plain.states[7:], donor.states[7:])   # the runs did depart
    # the whole donor replays itself from its tape, and a tape of another start is refused
    again = simulate(sim, Operator(), inf, x0, step_summary=StepCost(), seed=3, tape=Tape.of(donor, donor.n_steps))
    assert again.meta["replayed_steps"] == donor.n_steps
    np.testing.assert_array_equal(again.states, donor.states)
    with pytest.raises(ValueError, match="another state than x0"):
        simulate(sim, Operator(), inf, x0 * 1.01, step_summary=StepCost(), seed=3, tape=tape)
    with pytest.raises(ValueError, match="step summaries"):
        simulate(sim, Operator(), inf, x0, seed=3, tape=tape)
