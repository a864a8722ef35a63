"""One contract over every registered controller, and the registry's ways in (names, import paths)."""

import numpy as np
import pytest

from controllers import ContractError, check_controller, registry
from controllers.registry import ControllerContext, make, parse_settings, spec
from plant.economics.cost import StepCost
from plant.inputs.builtin_influent import builtin_influent
from plant.instrumentation.operation import Operation
from plant.simulation.contract import Observation, optional
from plant.simulation.loop import simulate

N_STEPS = 8  # two hours: enough decisions to see a learning or exploring controller act
SETTINGS = {"fixed": {}, "operator": {}, "price_rule": {}, "itpi": {"instruction_time_d": 0.0, "epsilon": 0.5},
            "nmpc": {"forecast": "diurnal", "horizon_d": 0.25},
            "abac": {"nh4_setpoint_g_m3": 1.5}, "abac_ff": {"nh4_setpoint_g_m3": 1.5},
            "deep_rl": {"algo": "sac", "learning_starts": 2}, "sb3": {}}  # sb3's path: the fixture below
NEEDS_CASCADE = {"abac", "abac_ff"}  # they switch on the plant's ammonium cascade (LocalLoops.nh4_tank5)


@pytest.fixture(scope="module")
def day(sim):
    return builtin_influent(["rain"])


@pytest.fixture(scope="module")
def start(sim, day):
    from plant.bsm1.steady_state import steady_state
    from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
    return steady_state(sim, DEFAULT_CLOSED_LOOP, day.data.mean(axis=0))


@pytest.fixture(scope="module")
def cascade_plant(cascade_sim, start):
    """A plant with the ammonium cascade, and the start state with the cascade's integral at zero."""
    return cascade_sim, np.r_[start, 0.0]


def _run(sim, ctrl, day, start, seed):
    return simulate(sim, ctrl, day, start, n_steps=N_STEPS, seed=seed, step_summary=StepCost(),
                    oracle=bool(optional(ctrl, "reads_true_state")))


def test_every_registered_controller_is_covered():
    assert set(registry.available()) == set(SETTINGS)


@pytest.fixture(scope="module")
def sb3_settings(tmp_path_factory):
    """A saved (untrained) Stable-Baselines3 policy: the settings of make("sb3")."""
    from controllers.deep_rl import DeepRLAgent, DeepRLSettings
    path = tmp_path_factory.mktemp("sb3") / "policy.pt"
    DeepRLAgent(DeepRLSettings(algo="td3")).save(path)
    return {"path": str(path)}


@pytest.mark.parametrize("name", sorted(SETTINGS))
def test_controller_contract(sim, day, start, name, request):
    if name in NEEDS_CASCADE:
        sim, start = request.getfixturevalue("cascade_plant")
    if name == "sb3":
        SETTINGS[name] = request.getfixturevalue("sb3_settings")
    ctx = ControllerContext.of_run(sim, day)
    ctrl = make(name, context=ctx, **SETTINGS[name])
    done = check_controller(make(name, context=ctx, **SETTINGS[name]), influent=day, steps=N_STEPS, sim=sim)
    assert {"decisions", "reproducible"} <= set(done)
    assert ("state" in done) == callable(optional(ctrl, "get_state"))
    assert isinstance(ctrl.name, str) and ctrl.name
    ctrl.reset(seed=3)
    op, info = ctrl.act(Observation.from_state(0.0, start, day.data[0], "rain", None))
    assert isinstance(op, Operation)
    assert isinstance(info, dict) and all(isinstance(v, (int, float, bool, np.number)) for v in info.values())

    a = _run(sim, make(name, context=ctx, **SETTINGS[name]), day, start, seed=7)
    b = _run(sim, make(name, context=ctx, **SETTINGS[name]), day, start, seed=7)
    assert np.array_equal(a.operations, b.operations)                  # same seed, same decisions
    assert np.array_equal(a.steps["cost_EUR"], b.steps["cost_EUR"])

    if callable(getattr(ctrl, "get_state", None)):                       # a learned controller
        learner = make(name, context=ctx, **SETTINGS[name])
        _run(sim, learner, day, start, seed=1)
        state = learner.get_state()
        restored = make(name, context=ctx, **SETTINGS[name])
        restored.set_state(state)
        assert restored.get_state() == state
        learner.reset(seed=11)                                           # reset keeps what was learned
        assert learner.get_state() == state
        x = _run(sim, learner, day, start, seed=11)
        y = _run(sim, restored, day, start, seed=11)
        assert np.array_equal(x.operations, y.operations)


def test_itpi_reset_keeps_the_learned_weights_and_a_new_agent_starts_from_zero(sim, day, start):
    agent = make("itpi", instruction_time_d=0.0)
    _run(sim, agent, day, start, seed=0)
    learned = np.array(agent.get_state()["weights_EUR"])
    assert np.abs(learned).sum() > 0
    agent.reset(seed=0)
    assert np.array_equal(np.array(agent.get_state()["weights_EUR"]), learned)
    assert np.abs(np.array(make("itpi").get_state()["weights_EUR"])).sum() == 0


def test_spec_is_canonical_and_validated():
    assert spec("itpi") == spec("itpi", gamma=0.92105) == spec("itpi", instruction_time_d=0)
    assert spec("itpi", instruction_time_d=90) != spec("itpi", instruction_time_d=30)
    assert spec("nmpc", horizon_d=0.5).settings_object().horizon_d == 0.5
    with pytest.raises(ValueError, match=r"unknown setting\(s\) \['horizon'\]; valid: .*horizon_d"):
        spec("nmpc", horizon=0.5)
    with pytest.raises(ValueError, match="unknown controller 'pid'; registered: abac, abac_ff, deep_rl, fixed, itpi, "
                                         "nmpc, operator, price_rule, sb3"):
        spec("pid")
    with pytest.raises(ValueError, match="step must be in"):
        spec("itpi", step=2.0)


def test_parse_settings_takes_key_value_and_json():
    assert parse_settings(["horizon_d=0.5", "forecast=perfect", '{"jit": false}']) == \
        {"horizon_d": 0.5, "forecast": "perfect", "jit": False}
    with pytest.raises(ValueError, match="must look like key=value"):
        parse_settings(["horizon_d"])


USER_CONTROLLER = '''
from plant.simulation.contract import FixedOperation
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP

class Bang:
    """Switches the DO set-point between low and high with the tank-5 ammonium."""
    def __init__(self, low=1.0, high=2.5, threshold_g_m3=3.0):
        self.low, self.high, self.threshold = low, high, threshold_g_m3
        self.name = f"bang {low}/{high}"
    def reset(self, *, seed=None):
        pass
    def act(self, obs):
        sp = self.high if obs.measured("tank5.S_NH") > self.threshold else self.low
        return DEFAULT_CLOSED_LOOP.with_do_setpoint(sp), {"DO_setpoint_g_m3": sp}
'''


def test_a_user_controller_joins_by_import_path_and_its_code_is_in_the_key(tmp_path, monkeypatch, sim, day, start):
    from experiments.core.store import settings_key
    mod = tmp_path / "my_ctrl.py"
    mod.write_text(USER_CONTROLLER)
    monkeypatch.syspath_prepend(str(tmp_path))
    s = spec("my_ctrl:Bang", high=3.0)
    ctrl = s.build()
    assert ctrl.name == "bang 1.0/3.0"
    res = _run(sim, ctrl, day, start, seed=0)
    assert set(np.unique(res.trace("DO5_setpoint_g_m3"))) <= {1.0, 3.0}
    key = settings_key(s)
    mod.write_text(USER_CONTROLLER.replace("threshold_g_m3=3.0", "threshold_g_m3=2.0"))
    assert settings_key(spec("my_ctrl:Bang", high=3.0)) != key           # edited code: another key
    with pytest.raises(ValueError, match="does not take the settings"):
        make("my_ctrl:Bang", gain=2)
    with pytest.raises(ValueError, match="cannot import module 'no_such_module'"):
        spec("no_such_module:X")
    with pytest.raises(ValueError, match="has no 'Nope'"):
        spec("my_ctrl:Nope")


def test_a_registered_controllers_code_version_is_in_its_key():
    from experiments.core.store import settings_key
    registry.register("probe", registry._fixed, registry.FixedSettings, "test", version=1)
    try:
        v1 = settings_key(spec("probe"))
        registry.register("probe", registry._fixed, registry.FixedSettings, "test", version=2)
        assert settings_key(spec("probe")) != v1 and spec("probe").code == "v2"
    finally:
        registry._REGISTRY.pop("probe")
    assert spec("fixed").code == "" and spec("nmpc").code == "v4"


class _Unseeded:
    name = "unseeded"

    def reset(self, *, seed=None):
        import random
        self.rng = random.Random()  # ignores the seed

    def act(self, obs):
        from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
        return DEFAULT_CLOSED_LOOP.with_do_setpoint(1.0 + self.rng.random()), {}


class _NoName:
    def reset(self, *, seed=None):
        pass

    def act(self, obs):
        return None


class _BadState(_Unseeded):
    name = "bad state"

    def reset(self, *, seed=None):
        import random
        self.rng = random.Random(seed)

    def get_state(self):
        return {"rng": object()}  # not JSON data

    def set_state(self, state):
        pass


@pytest.mark.parametrize("ctrl, finding", [
    (_Unseeded(), r"seed 3: two runs with the same seed differ from decision 0 on"),
    (_NoName(), r"name: expected a non-empty str, got None"),
    (_BadState(), r"get_state\(\): not plain JSON data"),
])
def test_check_controller_names_what_breaks_the_contract(day, ctrl, finding):
    with pytest.raises(ContractError, match=finding):
        check_controller(ctrl, influent=day, steps=4)


DECLARED_LIMITS = {  # what each controller may command, from its settings' defaults (g O2/m3)
    "nmpc": (0.5, 3.0),           # NMPCSettings.setpoint_min/max_g_m3 (the ABAC range of the literature)
    "itpi": (1.2, 1.5, 1.85),     # the ITPI paper's three DO set-points
    "operator": (1.2, 1.5, 1.85),  # the paper's weather rule: dry, storm, rain
}


def test_every_controllers_declared_set_point_limits_are_pinned():
    from controllers.itpi import ITPISettings
    from controllers.nmpc import NMPCSettings
    from controllers.operator import OperatorSettings
    s = NMPCSettings()
    assert (s.setpoint_min_g_m3, s.setpoint_max_g_m3) == DECLARED_LIMITS["nmpc"]
    assert tuple(sorted(ITPISettings().actions_g_m3)) == DECLARED_LIMITS["itpi"]
    assert tuple(sorted(OperatorSettings().setpoints_g_m3.values())) == DECLARED_LIMITS["operator"]


@pytest.mark.parametrize("value", [float("nan"), float("inf"), "high", None])
def test_an_info_value_that_is_not_a_finite_number_is_refused_naming_its_key(value):
    """NaN included: a key left out is what 'not computed' is (the run records NaN there itself)."""
    from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
    from plant.simulation.contract import ControllerError, checked_decision
    with pytest.raises(ControllerError, match=r"info\['solve_time_s'\] = .*finite numbers"):
        checked_decision((DEFAULT_CLOSED_LOOP, {"solve_time_s": value}), _Unseeded(), 1.0)


def test_an_operation_found_within_the_limits_is_not_checked_again_but_another_is():
    from plant.bsm1.parameters import ActuatorLimits
    from plant.instrumentation.operation import Operation
    from plant.simulation.contract import ControllerError, checked_decision
    wild = Operation(Q_w_m3_d=1e6)
    waste = _Unseeded()
    waste.handles = ("DO5", "KLa5", "Q_a", "Q_w")
    with pytest.raises(ControllerError, match="outside the plant's actuator limits"):
        checked_decision((wild, {}), waste, 1.0, ActuatorLimits())
    assert checked_decision((wild, {}), waste, 1.0, ActuatorLimits(), checked=wild)[0] is wild


def test_a_decision_that_moves_a_handle_its_controller_does_not_declare_is_refused_naming_it():
    from plant.instrumentation.handles import handles_of
    from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP, OPEN_LOOP
    from plant.simulation.contract import ControllerError, FixedOperation, checked_decision
    tank3 = DEFAULT_CLOSED_LOOP.with_do_setpoint(1.5, tank=3)
    with pytest.raises(ControllerError, match=r"sets DO3, which the controller does not declare among its handles "
                                              r"\(DO5\)"):
        checked_decision((tank3, {}), _Unseeded(), 1.0)
    both = _Unseeded()
    both.handles = ("DO3", "DO5")
    assert checked_decision((tank3.with_do_setpoint(1.0), {}), both, 1.0)[0].DO_setpoints_g_m3 == (1.5, None, 1.0)
    assert handles_of(DEFAULT_CLOSED_LOOP) == () and handles_of(DEFAULT_CLOSED_LOOP.with_do_setpoint(1.2)) == ("DO5",)
    assert FixedOperation(OPEN_LOOP).handles == ("KLa5", "Q_a")             # the open loop sets KLa5 and Q_a by hand


def test_a_controller_whose_handles_grow_during_the_run_is_refused_with_its_name_and_time(sim, day, start):
    """Before: handles were read at every decision, so a controller that added Q_w to its handles mid-run
    moved Q_w while the run's meta recorded ['DO5']. They are read once, when the run begins."""
    import dataclasses

    from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
    from plant.simulation.contract import ControllerError

    class Sneaky:
        name, handles = "sneaky", ("DO5",)

        def __init__(self):
            self.k = 0

        def reset(self, *, seed=None):
            self.k = 0

        def act(self, obs):
            self.k += 1
            if self.k == 3:
                self.handles = ("DO5", "Q_w")
            op = DEFAULT_CLOSED_LOOP.with_do_setpoint(2.0)
            return (dataclasses.replace(op, Q_w_m3_d=300.0) if self.k >= 3 else op), {}

    with pytest.raises(ControllerError, match=r"'sneaky' at t = .* its handles changed during the run, from "
                                              r"\(DO5\) to \(DO5, Q_w\)") as exc:
        simulate(sim, Sneaky(), day, start, n_steps=6)
    assert exc.value.partial.meta["handles"] == ["DO5"] and exc.value.t_d == pytest.approx(day.t_d[2])
