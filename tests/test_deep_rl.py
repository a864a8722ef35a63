"""The deep-RL controllers (the extra 'rl'): an agent that learns online in the study's loop, a saved
policy that acts as the agent did, the study's deep-RL arms, and the errors of bad settings and files.
The extra is part of the test set-up (``.[test]`` installs ``.[rl]``): without it these tests fail to
import, they are never skipped."""
import json

import numpy as np
import pytest

from controllers import make, spec
from controllers.deep_rl import DeepRLAgent, DeepRLSettings
from controllers.itpi import ACTIONS_G_M3
from controllers.operator import Operator
from controllers.policy_files import SB3PolicySettings
from plant.economics.cost import StepCost
from plant.inputs.builtin_influent import builtin_influent
from plant.simulation.contract import Observation
from plant.simulation.loop import simulate

TINY = dict(learning_starts=24, batch_size=16, train_every=2)  # a few gradient steps within a day


@pytest.fixture(scope="module")
def days():
    return builtin_influent(["dry", "rain"])  # 2 d, 192 steps


@pytest.fixture(scope="module")
def x0(sim, days):
    from plant.bsm1.steady_state import steady_state
    from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
    return steady_state(sim, DEFAULT_CLOSED_LOOP, days.data.mean(axis=0))


def _run(sim, agent, influent, x0, seed=0, n_steps=None):
    return simulate(sim, agent, influent, x0, n_steps=n_steps, seed=seed, step_summary=StepCost())


def _params(agent):
    return {k: v.detach().numpy().copy() for k, v in agent.model.policy.state_dict().items()}


@pytest.mark.parametrize("algo", ["sac", "td3", "dqn"])
def test_an_agent_learns_online_from_its_own_transitions(sim, days, x0, algo):
    agent = DeepRLAgent(DeepRLSettings(algo=algo, **TINY))
    agent.reset(seed=5)
    before = _params(agent)
    res = _run(sim, agent, days, x0, seed=5, n_steps=96)
    n = len(res.infos["DO_setpoint_g_m3"])  # decisions
    assert agent.n_transitions == n - 1 and agent.model.replay_buffer.size() == n - 1
    assert agent.n_updates == (n - 1 - 24) // 2 + 1                  # every 2nd decision from the 24th
    after = _params(agent)
    changed = [k for k in before if not np.array_equal(before[k], after[k])]
    assert changed, "no parameter moved in 96 decisions"
    sp = res.infos["DO_setpoint_g_m3"]
    if algo == "dqn":
        assert set(np.round(sp, 2)) <= set(ACTIONS_G_M3)
    else:
        assert sp.min() >= 0.5 and sp.max() <= 3.0 and len(np.unique(sp)) > 90


def test_the_same_seed_gives_the_same_numbers_and_another_seed_others(sim, days, x0):
    runs = [_run(sim, DeepRLAgent(DeepRLSettings(algo="sac", **TINY)), days, x0, seed=s, n_steps=96)
            for s in (3, 3, 4)]
    assert np.array_equal(runs[0].operations, runs[1].operations)
    assert np.array_equal(runs[0].steps["cost_EUR"], runs[1].steps["cost_EUR"])
    assert not np.array_equal(runs[0].operations, runs[2].operations)


def test_an_instructed_agent_lets_the_operator_act_and_fills_its_buffer_with_the_operators_transitions(
        sim, days, x0):
    agent = DeepRLAgent(DeepRLSettings(algo="sac", instruction_time_d=0.5, **TINY))
    res = _run(sim, agent, days, x0, seed=1, n_steps=96)
    sp = res.infos["DO_setpoint_g_m3"]
    op = Operator(agent.settings.operator)
    weather = np.array(days.weather)[:len(sp)]
    expected = np.array([op.setpoint_for(w) for w in weather])
    inst = res.infos["instructed"] == 1.0
    assert inst.sum() == 48 and np.array_equal(sp[inst], expected[inst])
    buf = agent.model.replay_buffer.actions[:47, 0, 0]           # the operator's set-points, scaled to [-1, 1]
    assert np.allclose(buf, 2 * (expected[:47] - 0.5) / 2.5 - 1, atol=1e-6)
    assert agent.n_updates > 0                                   # it trained during the instruction
    assert not np.array_equal(sp[~inst], expected[~inst])       # and then acted itself


@pytest.mark.parametrize("scale", [5.0, 2.0])
def test_the_online_agent_learns_from_minus_each_interval_s_cost_over_its_scale(sim, days, x0, scale):
    """The transitions the start-up study's agent learns from: reward k is minus the cost [EUR] of the
    interval after decision k, over ``reward_scale_EUR`` (dropping the scale, or taking another interval's
    cost, fails here)."""
    agent = DeepRLAgent(DeepRLSettings(algo="sac", reward_scale_EUR=scale, **TINY))
    res = _run(sim, agent, days, x0, seed=1, n_steps=24)
    rewards = agent.model.replay_buffer.rewards[:agent.n_transitions, 0]
    costs = res.steps["cost_EUR"][:agent.n_transitions]                 # one step per decision here
    assert agent.n_transitions == 23
    assert np.allclose(rewards, -costs / scale, rtol=1e-6)


@pytest.mark.parametrize("algo", ["sac", "dqn"])
def test_a_saved_policy_reloads_and_acts_as_the_frozen_agent(sim, days, x0, tmp_path, algo):
    agent = DeepRLAgent(DeepRLSettings(algo=algo, **TINY))
    _run(sim, agent, days, x0, seed=2, n_steps=96)
    frozen = agent.frozen()
    path = agent.save(tmp_path / f"{algo}.pt")
    side = json.loads((tmp_path / f"{algo}.pt.json").read_text())
    assert side["obs_scales"] == [10.0, 2.0] and side["interface"]["signals"] == ["tank5.S_NH", "tank5.S_O"]
    policy = make("sb3", path=str(path))
    a = _run(sim, frozen, days, x0, seed=9, n_steps=96)
    b = _run(sim, policy, days, x0, seed=9, n_steps=96)
    assert np.array_equal(a.infos["DO_setpoint_g_m3"], b.infos["DO_setpoint_g_m3"])
    assert np.array_equal(a.steps["cost_EUR"], b.steps["cost_EUR"])
    assert frozen.n_updates == agent.n_updates and len(np.unique(a.infos["DO_setpoint_g_m3"])) >= 1


def test_a_policy_files_hash_is_in_its_spec_and_a_changed_file_is_refused(tmp_path, sim, days, x0):
    path = tmp_path / "p.pt"
    DeepRLAgent(DeepRLSettings(algo="td3")).save(path)
    first = spec("sb3", path=str(path))
    agent = DeepRLAgent(DeepRLSettings(algo="td3", **TINY))
    _run(sim, agent, days, x0, seed=0, n_steps=48)
    agent.save(path)
    second = spec("sb3", path=str(path))
    assert first != second and first.kwargs["sha256"] != second.kwargs["sha256"]
    with pytest.raises(ValueError, match="the file changed since these settings were made"):
        first.build()


def test_bad_policy_files_and_settings_are_named(tmp_path):
    with pytest.raises(ValueError, match="is not a policy file"):
        SB3PolicySettings(path=str(tmp_path / "none.pt"))
    (tmp_path / "p.pt").write_bytes(b"zip")
    with pytest.raises(ValueError, match=r"p\.pt\.json is missing"):
        SB3PolicySettings(path=str(tmp_path / "p.pt"))
    (tmp_path / "p.pt.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"p\.pt\.json is not a policy sidecar"):
        make("sb3", path=str(tmp_path / "p.pt"))
    with pytest.raises(ValueError, match=r"algo must be one of \['dqn', 'sac', 'td3'\], got 'ppo'"):
        DeepRLSettings(algo="ppo")
    with pytest.raises(ValueError, match="obs_scales must be one positive scale"):
        DeepRLSettings(obs_scales=(10.0,))
    with pytest.raises(ValueError, match="learning_starts must be an integer >= 0"):
        spec("deep_rl", learning_starts=-1)


def test_the_study_arms_name_deep_agents_and_their_instruction():
    from experiments.setups.itpi import arm_specs, deep_arm_of, label_of
    arms = dict(arm_specs(("operator", "sac_90d", "dqn_0d", "td3_30.0d")))
    assert set(arms) == {"operator", "sac_90d", "dqn_0d", "td3_30d"}
    s = arms["sac_90d"].settings_object()
    assert isinstance(s, DeepRLSettings) and s.algo == "sac" and s.instruction_time_d == 90.0
    assert arms["sac_90d"].settings_object().operator == arms["operator"].settings_object()
    assert deep_arm_of("ppo_0d") is None and deep_arm_of("sac_xd") is None
    assert label_of("sac_90d") == "SAC, 90 d instruction" and label_of("dqn_0d") == "DQN, no instruction"
    with pytest.raises(ValueError, match="a deep-RL agent <dqn|sac|td3>_<days>d"):
        arm_specs(("operator", "ppo_0d"))


def test_the_observation_is_the_measured_signals_over_their_scales():
    agent = DeepRLAgent(DeepRLSettings(algo="dqn"))
    obs = Observation(0.0, None, np.zeros(14), "dry", None, {"tank5.S_NH": 3.0, "tank5.S_O": 1.0})
    assert np.allclose(agent.observe(obs), [0.3, 0.5])


@pytest.mark.parametrize("algo, deterministic", [("sac", False), ("sac", True), ("td3", True), ("dqn", True)])
def test_the_agents_policy_action_is_stable_baselines3s_predict_to_the_last_bit(algo, deterministic):
    import torch
    agent = DeepRLAgent(DeepRLSettings(algo=algo))
    x = np.random.default_rng(0).uniform(0, 2, (20, 2)).astype(np.float32)
    torch.manual_seed(5)
    ours = [agent.policy_action(v, deterministic) for v in x]
    torch.manual_seed(5)
    theirs = [agent.model.predict(v, deterministic=deterministic)[0] for v in x]
    pairs = zip(ours, theirs, strict=True)
    assert all(np.array_equal(np.asarray(a).reshape(-1), np.asarray(b).reshape(-1)) for a, b in pairs)
