"""A controller cannot change the plant it observes, and what it returns is checked where it returns it:
each error names the controller and the simulated time, and a failing run keeps what it had made."""
import numpy as np
import pytest

from plant.bsm1.parameters import ActuatorLimits
from plant.inputs.weather import weather_influent
from plant.instrumentation.handles import HANDLES
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP, Operation
from plant.simulation.contract import ControllerError, FixedOperation, ObservationWriteError
from plant.simulation.loop import simulate


@pytest.fixture(scope="module")
def inf():
    return weather_influent(1, seed=3).slice(0, 9)  # 8 steps of 15 min


@pytest.fixture(scope="module")
def baseline(sim, closed_loop_ss, inf):
    return simulate(sim, FixedOperation(DEFAULT_CLOSED_LOOP, "default"), inf, closed_loop_ss, oracle=True)


class Vandal:
    """Tries to write to every array and dict of its observation, counting the refusals."""

    name = "vandal"

    def __init__(self):
        self.refused = []

    def reset(self, *, seed=None):
        pass

    def act(self, obs):
        attempts = {
            "influent[9]": lambda: obs.influent.__setitem__(9, obs.influent[9] + 20),
            "influent +=": lambda: obs.influent.__iadd__(1.0),
            "influent via np.asarray": lambda: np.asarray(obs.influent).__setitem__(0, 1e3),
            "influent via np.multiply out": lambda: np.multiply(obs.influent, 2, out=obs.influent),
            "influent slice": lambda: obs.influent[:3].fill(0.0),
            "state[...] halved": lambda: obs.state.__setitem__(slice(None), obs.state * 0.5),
            "state view": lambda: obs.state.view().__setitem__(0, 0.0),
            "measurements": lambda: obs.measurements.__setitem__("tank5.S_O", 9.0),
            "measurements.update": lambda: obs.measurements.update({"tank5.S_O": 9.0}),
            "attribute": lambda: setattr(obs, "state", None),
        }
        if obs.last_step is not None:
            attempts["last_step"] = lambda: obs.last_step.__setitem__("cost_EUR", 0.0)
        for what, attempt in attempts.items():
            try:
                attempt()
            except (ObservationWriteError, ValueError, AttributeError):  # ValueError: numpy's read-only flag
                self.refused.append(what)
            else:
                raise AssertionError(f"writing {what} was not refused")
        return DEFAULT_CLOSED_LOOP, {}


def test_writing_to_any_part_of_an_observation_is_refused_and_the_run_is_unchanged(sim, closed_loop_ss, inf,
                                                                                  baseline):
    vandal, before = Vandal(), inf.data.copy()
    res = simulate(sim, vandal, inf, closed_loop_ss, oracle=True)
    assert len(vandal.refused) >= 10 * (len(inf) - 1)
    np.testing.assert_array_equal(res.states, baseline.states)
    np.testing.assert_array_equal(res.influent, baseline.influent)
    np.testing.assert_array_equal(inf.data, before)


def test_a_write_names_the_field_written():
    from plant.simulation.contract import Observation
    obs = Observation(0.0, np.ones(149), np.ones(14), measurements={"tank5.S_O": 2.0})
    with pytest.raises(ObservationWriteError, match=r"Observation\.influent is read-only"):
        obs.influent[9] += 20
    with pytest.raises(ObservationWriteError, match=r"Observation\.state is read-only"):
        obs.state *= 0.5
    with pytest.raises(ObservationWriteError, match=r"Observation\.measurements is read-only.*dict\(obs"):
        obs.measurements["tank5.S_O"] = 1.0
    copy = np.array(obs.influent)
    copy[9] = 5.0  # a copy is the controller's own
    assert obs.influent[9] == 1.0 and copy[9] == 5.0


class Returns:
    """Returns ``decision`` from the second decision on (the first is the default closed loop); it declares
    every handle, so what is checked is the operation itself."""

    handles = HANDLES

    def __init__(self, decision):
        self.decision, self.name, self.k = decision, "returns-bad", 0

    def reset(self, *, seed=None):
        self.k = 0

    def act(self, obs):
        self.k += 1
        if self.k == 1:
            return DEFAULT_CLOSED_LOOP, {}
        return self.decision() if callable(self.decision) else self.decision


T_SECOND = r"t = 0\.0104 d"  # the second decision of a 15-min grid


@pytest.mark.parametrize("decision, message", [
    (DEFAULT_CLOSED_LOOP, "returned a bare Operation; return \\(operation, info\\)"),
    ((DEFAULT_CLOSED_LOOP,), "returned tuple; expected the pair"),
    (("DO 2", {}), "returned str as its operation"),
    ((DEFAULT_CLOSED_LOOP, ["x"]), "returned list as its info"),
    ((DEFAULT_CLOSED_LOOP, {"status": "ok"}), r"info\['status'\] = 'ok'; info values must be finite numbers"),
    ((DEFAULT_CLOSED_LOOP, {"gain": float("inf")}), r"info\['gain'\] = inf"),
    ((Operation(KLa_d=(0, 0, 240, 240, 1e6)), {}), r"actuator limits.*KLa5 = 1e\+06 1/d outside \[0, 360\]"),
    ((Operation(Q_a_m3_d=1e9), {}), r"Q_a_m3_d = 1e\+09 outside \[0, 92230\] m3/d"),
    ((Operation(Q_r_m3_d=5e4), {}), r"Q_r_m3_d = 50000 outside \[0, 36892\] m3/d"),
    (lambda: (DEFAULT_CLOSED_LOOP.with_do_setpoint(float("nan")), {}), r"act\(\) raised ValueError: .*DO_setpoints"),
    (lambda: (DEFAULT_CLOSED_LOOP.with_do_setpoint(-1.0), {}), r"act\(\) raised ValueError: .*DO_setpoints"),
    (lambda: (Operation(KLa_d=(0, 0, 240, 240, float("inf"))), {}), r"Operation\.KLa_d must be 5 fin"),
    (lambda: (Operation(Q_a_m3_d=float("inf")), {}), r"Operation\.Q_a_m3_d must be a finite flow"),
])
def test_what_a_controller_returns_is_checked_naming_the_controller_and_the_time(sim, closed_loop_ss, inf, decision,
                                                                                message):
    with pytest.raises(ControllerError, match=rf"controller 'returns-bad' at {T_SECOND}: .*{message}") as exc:
        simulate(sim, Returns(decision), inf, closed_loop_ss)
    assert exc.value.controller == "returns-bad" and exc.value.t_d == pytest.approx(1 / 96)
    assert exc.value.partial.n_steps == 1  # the step made before the bad decision is kept


def test_the_actuator_limits_are_the_bsm1_ones_and_a_limit_can_be_set():
    lim = ActuatorLimits()
    assert (lim.KLa_max_d, lim.Q_a_max_m3_d, lim.Q_r_max_m3_d, lim.Q_w_max_m3_d) == (360.0, 92230.0, 36892.0, 1844.6)
    assert ActuatorLimits(KLa_max_d=500.0).violations(Operation(KLa_d=(0, 0, 240, 240, 400))) == []
    with pytest.raises(ValueError, match="ActuatorLimits.KLa_max_d must be a finite number > 0"):
        ActuatorLimits(KLa_max_d=float("inf"))


def test_a_controller_that_raises_is_named_with_the_time_and_the_run_so_far_is_kept(sim, closed_loop_ss, inf):
    from tests.failing import FailsLater
    with pytest.raises(ControllerError, match=r"controller 'fails later' at t = 0\.0521 d: act\(\) raised "
                                              r"RuntimeError: deliberate failure") as exc:
        simulate(sim, FailsLater(after_d=0.05), inf, closed_loop_ss)
    assert exc.value.partial.n_steps == 5
    assert isinstance(exc.value.__cause__, RuntimeError)


@pytest.mark.parametrize("change, message", [
    (lambda x: x.__setitem__(3, -5.0), r"x0 has tank1\.X_S = -5 \(state units\); plant states must be >= -0\.001"),
    (lambda x: x.__setitem__(0, np.nan), r"x0 has tank1\.S_I = nan; every state must be finite"),
])
def test_a_start_state_that_cannot_be_is_refused_naming_the_state(sim, closed_loop_ss, inf, change, message):
    x0 = np.array(closed_loop_ss)
    change(x0)
    with pytest.raises(ValueError, match=message):
        simulate(sim, FixedOperation(DEFAULT_CLOSED_LOOP), inf, x0)


def test_a_study_with_a_failing_controller_stores_the_rest_names_the_failure_and_exits_non_zero(tmp_path, capsys):
    from experiments.core.store import Store
    from experiments.instruction_time import cli
    args = ["--preset", "daily", "--days", "1", "--seeds", "1", "--settings", "operator", "--controller",
            "tests.failing:FailsLater", "--store", str(tmp_path / "store"), "--out", str(tmp_path / "out"),
            "--workers", "1", "--no-progress"]
    with pytest.raises(SystemExit) as exc:
        cli.main(args)
    message = str(exc.value.code)
    assert exc.value.code != 0 and "1 of 2 runs failed (1 stored" in message
    assert "run user_FailsLater_seed0 (controller tests.failing:FailsLater(), seed 0) failed" in message
    assert "controller 'fails later' at t = 0.0521 d" in message and "no report was written" in message
    assert len(list(Store(tmp_path / "store").root.glob("operator_seed0-*.npz"))) == 1  # the other arm is kept


def test_an_influent_is_read_only_once_checked_and_leaves_the_callers_array_its_own():
    from plant.inputs.influent import Influent
    inf = weather_influent(1, seed=3).slice(0, 9)
    with pytest.raises(ValueError, match="read-only"):
        inf.data[3, 9] = np.nan  # past the check: refused
    mine = inf.data.copy()
    made = Influent(inf.t_d, mine, source="mine")
    mine[0, 0] = 1e6  # the caller's array stays writable, and the influent does not follow it
    assert made.data[0, 0] == inf.data[0, 0]


def test_two_arms_of_one_user_class_with_other_settings_are_two_arms(tmp_path):
    from experiments.instruction_time import cli
    args = cli.parser().parse_args(["--preset", "daily", "--days", "2", "--seeds", "1", "--settings", "operator",
                                    "--controller", "tests.failing:FailsLater", "--set", "after_d=1",
                                    "--controller", "tests.failing:FailsLater", "--set", "after_d=2"])
    arms = cli.build_settings(args).arm_names
    assert arms == ("operator", "user_FailsLater_after_d1", "user_FailsLater_after_d2")


def test_a_full_disk_ends_the_command_in_one_line_naming_the_runs_and_where_they_went(tmp_path, monkeypatch):
    import errno
    import tempfile

    from experiments.instruction_time import cli
    store = tmp_path / "store"
    real = np.savez_compressed

    def savez(file, *args, **kwargs):
        if str(file).startswith(str(store)):
            raise OSError(errno.EFBIG, "File too large")
        return real(file, *args, **kwargs)
    monkeypatch.setattr(np, "savez_compressed", savez)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    with pytest.raises(SystemExit) as exc:
        cli.main(["--preset", "daily", "--days", "1", "--seeds", "1", "--settings", "operator", "--store", str(store),
                  "--out", str(tmp_path / "out"), "--workers", "1", "--no-progress"])
    message = str(exc.value.code)
    assert "error: 1 finished run(s) could not be stored (operator_seed0)" in message
    assert "File too large" in message and "wwtp-bench-unsaved" in message and "\n" not in message


def test_an_operation_applied_from_outside_the_loop_is_checked_against_the_actuator_limits(sim, closed_loop_ss, inf):
    from plant.simulation.loop import Stepping
    run = Stepping(sim, inf, closed_loop_ss)
    with pytest.raises(ValueError, match=r"at t = 0\.0000 d is outside the plant's actuator limits.*Q_a_m3_d = 1e\+09"):
        run.advance(Operation(Q_a_m3_d=1e9))
