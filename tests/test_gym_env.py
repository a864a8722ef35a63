"""The Gymnasium environment: registered, checked by Gymnasium, reproducible, the same numbers as the
study runs, adapters both ways, bad options named. Episodes of 1-2 days on the built-in influent."""
import os
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from controllers.registry import spec
from experiments.core.runs import RunSettings, SteadyStart, execute
from experiments.gym import ENV_ID
from experiments.gym.adapters import ControllerPolicy, PolicyController, run_episode
from experiments.gym.env import BSM1Env
from experiments.setups.itpi import ITPIStudySettings, arm_specs
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
from plant.instrumentation.sensors import measurable_signals
from plant.simulation.contract import FixedOperation

ROOT = Path(__file__).resolve().parents[1]
STUDY = ITPIStudySettings(days=2, seeds=1, arms=arm_specs(("operator", "itpi_0d")))


def make(**options):
    return gymnasium.make(ENV_ID, **{"preset": STUDY, "days": 1, **options})


def middle_setpoint(observation):
    """A Gymnasium policy for the tests: always the second of the discrete set-points."""
    return 1


def _fresh_python(code: str, cwd, pythonpath: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=pythonpath)
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120)


def test_module_colon_id_makes_the_env_in_a_fresh_process_without_importing_ours_first(tmp_path):
    out = _fresh_python('''
        import sys
        import gymnasium
        assert not any(m == "experiments" or m.startswith("experiments.") for m in sys.modules)
        env = gymnasium.make("experiments.gym:wwtp_bench/BSM1-v0", days=1)
        obs, info = env.reset(seed=0)
        print(env.spec.id, obs.shape)
    ''', tmp_path, str(ROOT))
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [ENV_ID, "(2,)"]


def test_the_declared_entry_point_registers_the_id_as_a_plugin_loader_calls_it(tmp_path):
    """pyproject declares the gymnasium.envs entry point; loading it as Gymnasium 0.26-0.29 did on
    import (in the namespace named by its key) makes the plain id work. Gymnasium 1.x no longer does
    this itself."""
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"]["gymnasium.envs"]
    meta = tmp_path / "wwtp_bench-0.0.dist-info"
    meta.mkdir()
    (meta / "METADATA").write_text("Metadata-Version: 2.1\nName: wwtp-bench\nVersion: 0.0\n")
    (meta / "entry_points.txt").write_text("[gymnasium.envs]\n" + "".join(f"{k} = {v}\n" for k, v in declared.items()))
    out = _fresh_python('''
        from importlib.metadata import entry_points
        import gymnasium
        from gymnasium.envs.registration import namespace
        (ep,) = [e for e in entry_points(group="gymnasium.envs") if e.value.startswith("experiments.")]
        with namespace(ep.name):
            ep.load()()
        print(gymnasium.make("wwtp_bench/BSM1-v0", days=1).spec.id)
    ''', tmp_path, f"{tmp_path}{os.pathsep}{ROOT}")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ENV_ID


@pytest.mark.parametrize("options", [{}, {"action_space": "box", "observe_weather": True, "decision_interval_min": 60}])
def test_gymnasium_check_env_passes(options):
    env = make(**options)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its advice on unbounded observations is not a failure
        check_env(env.unwrapped)


def _episode(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        out += [obs, reward, info]
    return out


def test_reset_with_a_seed_reproduces_the_episode_exactly():
    env = make(days=2, observe_weather=True)
    actions = [k % 3 for k in range(96)]
    first, again, other = _episode(env, 7, actions), _episode(env, 7, actions), _episode(env, 8, actions)
    for a, b in zip(first, again, strict=True):
        if isinstance(a, dict):
            assert a == b
        else:
            assert np.array_equal(a, b)
    assert [x for x in first if isinstance(x, float)] != [x for x in other if isinstance(x, float)]


def test_the_itpi_agent_costs_the_same_through_the_env_as_through_execute():
    rs = STUDY.run_settings("itpi_0d", 0)
    ref = execute(rs)
    env = make(days=2)
    agent = rs.controller.build()
    ep = run_episode(env, ControllerPolicy(agent, env), seed=0)
    assert np.array_equal(-ep["rewards"], ref.steps["cost_EUR"])                          # the last digit
    for term in ("energy_EUR", "sludge_EUR", "fines_EUR"):
        assert np.array_equal([i[term] for i in ep["infos"]], ref.steps[term])
    assert agent.get_state() == ref.meta["controller_state"]                             # it learnt the same


def test_a_gym_policy_in_a_study_run_costs_the_same_as_the_fixed_setpoint_it_chooses():
    runs = [RunSettings(STUDY.plant, STUDY.scenario(0), s, STUDY.cost, SteadyStart(1.2), days=1)
            for s in (spec("experiments.gym.adapters:PolicyController", policy="tests.test_gym_env:middle_setpoint"),
                      spec("fixed", do_setpoint_g_m3=1.5))]
    policy, fixed = (execute(rs) for rs in runs)
    assert np.array_equal(policy.steps["cost_EUR"], fixed.steps["cost_EUR"])
    env = make()
    assert np.array_equal(-run_episode(env, middle_setpoint, seed=0)["rewards"], policy.steps["cost_EUR"])


def test_a_policy_controller_maps_observations_as_the_env_does():
    env = make(observe_weather=True, signals=["tank2.S_NO", "settler.layer1.S_NH"])
    obs, _ = env.reset(seed=1)
    seen = []
    ctrl = PolicyController(lambda o: seen.append(o) or 0, observe_weather=True,
                            signals=["tank2.S_NO", "settler.layer1.S_NH"])
    ctrl.act(env.unwrapped.plant_observation())
    assert np.array_equal(seen[0], obs) and obs.shape == (5,) and obs[2:].sum() == 1.0


def test_box_actions_set_the_setpoint_and_are_clipped_to_the_bounds():
    discrete, box = make(), make(action_space="box", setpoint_bounds_g_m3=(0.5, 2.5))
    discrete.reset(seed=0)
    box.reset(seed=0)
    d = discrete.step(1)
    b = box.step(np.array([1.5]))
    assert d[1] == b[1] and np.array_equal(d[0], b[0])
    assert box.step(np.array([9.0]))[4]["DO_setpoint_g_m3"] == 2.5


def test_info_has_cost_terms_summing_to_the_reward_and_the_effluent_of_the_interval():
    hourly, quarter = make(decision_interval_min=60), make()
    hourly.reset(seed=2)
    quarter.reset(seed=2)
    obs, reward, _, _, info = hourly.step(2)
    steps = [quarter.step(2) for _ in range(4)]
    assert reward == -info["cost_EUR"]
    assert info["energy_EUR"] + info["sludge_EUR"] + info["fines_EUR"] == pytest.approx(info["cost_EUR"], rel=1e-12)
    assert reward == pytest.approx(sum(s[1] for s in steps), rel=1e-12)
    assert info["EQ_kgPU"] == pytest.approx(sum(s[4]["EQ_kgPU"] for s in steps), rel=1e-12) and info["EQ_kgPU"] > 0
    # the paper preset's sensors are ideal: the measured effluent NH4 is the true one
    assert info["effluent_S_NH_g_m3"] == hourly.unwrapped.plant_observation().measured("settler.layer1.S_NH")
    assert info["t_d"] == pytest.approx(1 / 24)


def test_the_episode_is_truncated_at_its_length_and_then_refuses_steps():
    env = make(days=0.25, decision_interval_min=120)
    env.reset(seed=0)
    flags = [env.step(0)[2:4] for _ in range(3)]
    assert flags == [(False, False), (False, False), (False, True)]
    with pytest.raises(RuntimeError, match="reset"):
        env.unwrapped.step(0)


@pytest.mark.parametrize("options, named", [
    ({"colour": "blue"}, "colour"),
    ({"days": -1}, "days"),
    ({"days": 1 / 200}, "days"),
    ({"decision_interval_min": 10}, "decision_interval_min"),
    ({"action_space": "continuous"}, "action_space"),
    ({"setpoints_g_m3": [1.2, 1.2]}, "setpoints_g_m3"),
    ({"action_space": "box", "setpoint_bounds_g_m3": (3, 1)}, "setpoint_bounds_g_m3"),
    ({"observe_weather": "yes"}, "observe_weather"),
    ({"preset": "no_such_preset"}, "preset"),
])
def test_an_unknown_option_or_invalid_value_is_named(options, named):
    with pytest.raises(ValueError, match=named):
        make(**options)


def test_an_unknown_signal_lists_the_available_ones():
    with pytest.raises(ValueError, match="tank5.S_XX") as exc:
        make(signals=["tank5.S_O", "tank5.S_XX"])
    assert all(name in str(exc.value) for name in measurable_signals())


def test_a_signal_without_a_sensor_in_the_preset_is_refused_naming_what_is_measured():
    with pytest.raises(ValueError, match=r"\['tank3.S_NH'\] has no sensor in the preset's plant") as exc:
        make(preset="daily", signals=["tank5.S_O", "tank3.S_NH"])
    assert "tank5.S_O, tank2.S_NO, tank5.S_NH, settler.layer1.S_NH" in str(exc.value)


def test_an_unknown_preset_lists_the_presets():
    with pytest.raises(ValueError, match="paper"):
        BSM1Env(preset="no_such_preset")


def test_a_controller_the_action_space_cannot_express_is_refused():
    env = make()
    env.reset(seed=0)
    policy = ControllerPolicy(FixedOperation(DEFAULT_CLOSED_LOOP.with_do_setpoint(2.0)), env)
    with pytest.raises(ValueError, match=r"2\.0 g O2/m3, not one of setpoints_g_m3"):
        policy(None)


def test_a_pickled_or_deep_copied_environment_goes_on_with_the_same_numbers():
    import copy
    import pickle
    env = make(days=0.25, action_space="box")
    env.reset(seed=3)
    for a in (1.0, 2.5):
        env.step(np.array([a]))
    restored, copied = pickle.loads(pickle.dumps(env)), copy.deepcopy(env)
    actions = [np.array([a]) for a in (1.5, 0.8, 2.0)]
    rewards = [[e.step(a)[1] for a in actions] for e in (env, restored, copied)]
    assert rewards[0] == rewards[1] == rewards[2]
    fresh = pickle.loads(pickle.dumps(make(days=0.25)))  # before any reset, too
    assert fresh.reset(seed=3)[0].tolist() == env.reset(seed=3)[0].tolist()


@pytest.mark.parametrize("action", ["1.5", b"2", np.array(["1.0"]), None])
def test_a_box_action_that_is_not_a_number_is_refused(action):
    env = make(days=0.25, action_space="box")
    env.reset(seed=0)
    with pytest.raises((ValueError, TypeError), match="action must be one finite DO set-point"):
        env.unwrapped.step(action)


def test_the_environment_can_observe_the_current_and_next_hours_prices():
    import dataclasses

    from plant.economics.cost import CostParameters
    from plant.economics.tariff import Band, TimeOfUse
    tou = TimeOfUse((Band("night", 22, 6, 0.05), Band("day", 6, 22, 0.2)))
    study = dataclasses.replace(STUDY, cost=dataclasses.replace(CostParameters(), tariff=tou,
                                                                price_energy_EUR_kWh=None))
    env = make(preset=study, days=0.5, observe_price_hours=8)
    obs, _ = env.reset(seed=0)
    names = env.unwrapped.observation_names
    assert names[-8:] == tuple(f"price_EUR_kWh+{k}h" for k in range(8))
    assert obs[-8:].tolist() == [0.05] * 6 + [0.2] * 2                 # midnight: 6 night hours, then day
    with pytest.raises(ValueError, match="observe_price_hours: expected an integer from 0 to 24"):
        make(observe_price_hours=25)


EVERY = {"action_space": "box", "handles": ["DO3", "DO4", "DO5", "Q_a"]}
EVERY_ACTION = (1.0, 1.5, 2.0, 30000.0)


def every_handle_constant(observation):
    """A Gymnasium policy for the tests: one constant action on the DO of tanks 3-5 and Q_a."""
    return np.array(EVERY_ACTION)


@pytest.mark.parametrize("preset", [STUDY, "daily"])
def test_gymnasium_check_env_passes_with_an_action_on_every_handle_and_the_time_of_day(preset):
    env = make(preset=preset, observe_time_of_day=True, **EVERY)
    assert env.action_space.shape == (4,) and env.unwrapped.observation_names[-2:] == ("time_of_day_sin",
                                                                                       "time_of_day_cos")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env.unwrapped)


def test_an_action_on_every_handle_sets_each_and_costs_what_the_study_run_of_that_policy_does():
    """On the 'daily' preset's measured plant (the DO loops of tanks 3 and 4 instrumented as tank 5's):
    the episode of a constant action and the study run of the same policy, the last digit equal."""
    env = make(preset="daily", signals=["tank3.S_O", "tank4.S_O"], **EVERY)
    ep = run_episode(env, every_handle_constant, seed=0)
    info = ep["infos"][0]
    keys = ("decided_DO3_g_m3", "decided_DO4_g_m3", "decided_DO5_g_m3", "decided_Q_a_m3_d")
    assert [info[k] for k in keys] == list(EVERY_ACTION) and info["DO_setpoint_g_m3"] == 2.0
    plant = env.unwrapped.study.plant
    assert {"tank3.S_O", "tank4.S_O"} <= set(plant.instrumentation.signals)
    rs = env.unwrapped.run_settings(0, spec("experiments.gym.adapters:PolicyController",
                                            policy="tests.test_gym_env:every_handle_constant", **EVERY))
    run = execute(rs)
    assert np.array_equal(-ep["rewards"], run.steps["cost_EUR"])
    assert tuple(run.meta["handles"]) == ("DO3", "DO4", "DO5", "Q_a")
    assert np.all(run.trace("decided_Q_a_m3_d") == 30000.0)
    last = run_episode(env, every_handle_constant, seed=0)["infos"][-1]  # the DO sensors read each tank's set-point
    obs = env.unwrapped.plant_observation()
    read = (obs.measured("tank3.S_O"), obs.measured("tank4.S_O"))
    assert last["t_d"] == pytest.approx(1.0) and read == pytest.approx((1.0, 1.5), abs=0.15)


def test_an_action_on_every_handle_is_clipped_to_each_handles_bounds_and_a_wrong_size_is_refused():
    env = make(days=0.25, **EVERY)
    env.reset(seed=0)
    info = env.step(np.array([9.0, 0.1, 2.0, 1e6]))[4]
    assert (info["decided_DO3_g_m3"], info["decided_DO4_g_m3"], info["decided_Q_a_m3_d"]) == (3.0, 0.5, 92230.0)
    with pytest.raises(ValueError, match=r"action must be 4 finite numbers \(DO3, DO4, DO5, Q_a\)"):
        env.unwrapped.step(np.array([1.0, 2.0]))


@pytest.mark.parametrize("options, message", [
    ({"action_space": "box", "handles": ["DO2"]}, r"handles: expected distinct handle names, some of DO3, DO4"),
    ({"handles": ["DO3", "DO5"]}, r"handles: \['DO3', 'DO5'\] needs action_space='box'"),
    ({"observe_time_of_day": "yes"}, "observe_time_of_day: expected True or False"),
])
def test_bad_handles_and_time_of_day_options_are_named(options, message):
    with pytest.raises(ValueError, match=message):
        make(**options)


def test_the_time_of_day_is_observed_as_its_sine_and_cosine():
    env = make(days=0.5, decision_interval_min=180, observe_time_of_day=True)
    obs, info = env.reset(seed=0)
    for _ in range(3):
        phase = 2 * np.pi * (info["t_d"] % 1.0)
        assert obs[-2:] == pytest.approx([np.sin(phase), np.cos(phase)], abs=1e-12)
        obs, _, _, _, info = env.step(0)
    assert info["t_d"] == pytest.approx(0.375) and obs[-2] == pytest.approx(np.sin(0.75 * np.pi))


def test_a_controller_on_every_handle_acts_through_the_env_and_one_moving_another_handle_is_refused():
    import dataclasses
    env = make(days=0.25, **EVERY)
    env.reset(seed=0)
    op = dataclasses.replace(DEFAULT_CLOSED_LOOP.with_do_setpoint(1.0, 3).with_do_setpoint(1.5, 4),
                             NO_setpoint_g_m3=None, Q_a_m3_d=30000.0)
    assert ControllerPolicy(FixedOperation(op), env)(None).tolist() == [1.0, 1.5, 2.0, 30000.0]
    with pytest.raises(ValueError, match="sets only DO3, DO4, DO5, Q_a"):
        ControllerPolicy(FixedOperation(dataclasses.replace(op, Q_r_m3_d=20000.0)), env)(None)
    with pytest.raises(ValueError, match="Q_a is one of its handles but the nitrate loop sets it"):
        loop_q_a = DEFAULT_CLOSED_LOOP.with_do_setpoint(1.0, 3).with_do_setpoint(1.5, 4)
        ControllerPolicy(FixedOperation(loop_q_a), env)(None)
