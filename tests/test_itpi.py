"""Behaviour of the ITPI agent: update, greedy choice, instruction, exploration, the measuring tank,
learning a state-dependent policy, stored state, convergence, divergence guard."""
import dataclasses
import json

import numpy as np
import pytest

from controllers.itpi import ITPIAgent, ITPISettings, QDivergenceError, features, features_many
from controllers.registry import make
from plant.simulation.contract import Observation
from tests.helpers import observation


def _obs(t, nh4, o2, weather="dry", cost=None, tank=5, others=None):
    """An observation with NH4 and O2 in ``tank``; ``others``: (nh4, o2) in every other tank."""
    tanks = {} if others is None else {k: {"S_NH": others[0], "S_O": others[1]} for k in range(1, 6)}
    tanks[tank] = {"S_NH": nh4, "S_O": o2}
    return observation(t, weather=weather, cost_EUR=cost, tanks=tanks)


def test_one_decisions_features_are_exactly_the_batch_features():
    """``features`` (one decision, on floats) and ``features_many`` (the analysis) are one formula twice:
    they must agree to the last bit."""
    rng = np.random.default_rng(3)
    nh4, o2 = rng.uniform(0, 30, 500), rng.uniform(0, 4, 500)
    s = ITPISettings()
    batch = features_many(nh4, o2, s)
    assert all(np.array_equal(features(a, b, s), row) for a, b, row in zip(nh4, o2, batch, strict=True))


def test_features_are_the_scaled_polynomial():
    s = ITPISettings()
    phi = features(5.0, 1.0, s)  # n = 0.5, o = 0.5
    assert phi == pytest.approx([1, .5, .25, .5, .25, .125, .25, .125, .0625])


def test_update_on_a_hand_worked_transition():
    agent = ITPIAgent(ITPISettings(step=0.5, gamma=0.9))
    phi = features(10.0, 2.0, agent.settings)       # n = o = 1: all features 1, |phi|^2 = 9
    phi_next = features(0.0, 0.0, agent.settings)   # only the constant feature
    agent.weights[:, 0] = [1.0, 2.0, 3.0]           # min_a Q(s', a) = 1
    delta = agent.update(phi, 2, 10.0, phi_next)
    # Q(s, 2) = 3 (weights of action 2 are [3, 0, ...]); target = 10 + 0.9 * 1 = 10.9
    assert delta == pytest.approx(7.9)
    assert agent.weights[2] == pytest.approx(np.r_[3.0, np.zeros(8)] + 0.5 * 7.9 / 9)
    assert agent.weights[0] == pytest.approx(np.r_[1.0, np.zeros(8)])  # other actions untouched


def test_greedy_choice_minimises_q():
    agent = ITPIAgent(ITPISettings(epsilon=0.0))
    agent.weights[:, 0] = [5.0, 1.0, 3.0]
    op, info = agent.act(_obs(0.0, 2.0, 1.0))
    assert info["action_index"] == 1 and op.DO_setpoints_g_m3[2] == 1.50
    assert not info["instructed"]


def test_during_instruction_it_acts_as_the_operator_while_learning():
    agent = ITPIAgent(ITPISettings(instruction_time_d=1.0, epsilon=0.0))
    weathers = ["dry", "rain", "storm", "dry"]
    seen = []
    for k, w in enumerate(weathers):
        op, info = agent.act(_obs(k / 96, 3.0 + k, 1.0 + 0.1 * k, w, cost=None if k == 0 else 12.0))
        seen.append(op.DO_setpoints_g_m3[2])
        assert info["instructed"]
    assert seen == [1.20, 1.85, 1.50, 1.20]
    assert agent.n_updates == 3 and np.abs(agent.weights).sum() > 0
    _, info = agent.act(_obs(1.5, 3.0, 1.0, "rain", cost=12.0))  # after the instruction: itself
    assert not info["instructed"]


def test_before_the_instruction_time_every_action_is_the_operators_for_the_weather():
    """Even when the agent would explore on every decision and its operator is not the paper's."""
    ops = {"dry_g_m3": 1.85, "rain_g_m3": 1.20, "storm_g_m3": 1.50}
    agent = make("itpi", instruction_time_d=2.0, epsilon=1.0, operator=ops)
    agent.reset(seed=0)
    rng = np.random.default_rng(4)
    weathers = rng.choice(["dry", "rain", "storm"], size=400)
    times = 2.0 + (np.arange(400) - 200) / 96  # 200 decisions before t = 2 d, 200 from exactly t = 2 d on
    assert times[200] == 2.0
    own = []
    for k, (t, w) in enumerate(zip(times, weathers, strict=True)):
        op, info = agent.act(_obs(t, 1.0 + rng.random() * 8, 0.5 + rng.random() * 2, w, cost=None if k == 0 else 10.0))
        operator_sp = ops[f"{w}_g_m3"]
        if t < 2.0:
            assert info["instructed"] and op.DO_setpoints_g_m3[2] == operator_sp, (k, t, w)
        else:
            assert not info["instructed"], (k, t)
            own.append(op.DO_setpoints_g_m3[2] == operator_sp)
    assert agent.n_updates == 399  # it learned from the operator's actions too
    assert np.mean(own) < 0.5  # afterwards it explores: about 1/3 of its actions match the operator's


@pytest.mark.parametrize("epsilon", [0.0, 0.05, 0.3, 1.0])
def test_after_the_instruction_a_share_epsilon_times_2_of_3_of_actions_is_not_greedy(epsilon):
    """Exploration draws any of the 3 actions, the greedy one included: P(non-greedy) = e (n - 1) / n."""
    s = ITPISettings(instruction_time_d=1.0, epsilon=epsilon, learning=False)
    agent = ITPIAgent(s)
    agent.weights[:, 0] = [5.0, 1.0, 3.0]  # greedy: action 1 everywhere
    agent.reset(seed=11)
    n = 20000
    actions = np.array([agent.act(_obs(1.0 + k / 96, 2.0, 1.0))[1]["action_index"] for k in range(n)])
    p = epsilon * 2 / 3
    share = np.mean(actions != 1)
    assert abs(share - p) <= 4.5 * np.sqrt(p * (1 - p) / n) + 1e-12
    if epsilon > 0:  # the non-greedy share splits evenly between the two other actions
        for a in (0, 2):
            q = epsilon / 3
            assert abs(np.mean(actions == a) - q) <= 4.5 * np.sqrt(q * (1 - q) / n)
        agent.reset(seed=11)
        again = [agent.act(_obs(1.0 + k / 96, 2.0, 1.0))[1]["action_index"] for k in range(500)]
        assert np.array_equal(again, actions[:500])  # the seed fixes the exploration
        agent.reset(seed=12)
        other = [agent.act(_obs(1.0 + k / 96, 2.0, 1.0))[1]["action_index"] for k in range(500)]
        assert not np.array_equal(other, actions[:500])


def test_the_state_setting_chooses_the_tank_where_nh4_and_o2_are_read():
    # Q0 = NH4/10 (feature n), Q1 = 0.5, Q2 = 1: greedy 0 below 5 g N/m3 of NH4, 1 above
    by_nh4 = np.zeros((3, 9))
    by_nh4[0, 3], by_nh4[1, 0], by_nh4[2, 0] = 1.0, 0.5, 1.0
    # Q0 = O2/2 (feature o): greedy 0 below 1 g O2/m3 of O2, 1 above
    by_o2 = by_nh4.copy()
    by_o2[0, 3], by_o2[0, 1] = 0.0, 1.0
    nh4_obs = _obs(0.0, 2.0, 1.0, tank=3, others=(8.0, 1.0))  # tank 3: NH4 2, every other tank: NH4 8
    o2_obs = _obs(0.0, 4.0, 0.4, tank=3, others=(4.0, 1.6))   # tank 3: O2 0.4, every other tank: O2 1.6
    for tank, expected in ((3, 0), (5, 1)):
        for weights, obs in ((by_nh4, nh4_obs), (by_o2, o2_obs)):
            agent = make("itpi", state=f"tank{tank}", epsilon=0.0)
            agent.weights = weights.copy()
            _, info = agent.act(obs)
            assert info["action_index"] == expected, (tank, weights is by_o2)
    # what it learns is about the state of tank 3: the update moves the weights along phi(tank 3)
    agent = make("itpi", state="tank3", epsilon=0.0)
    agent.act(_obs(0.0, 3.0, 0.6, tank=3, others=(9.0, 1.8)))
    agent.act(_obs(0.01, 1.0, 1.0, tank=3, others=(9.0, 1.8), cost=5.0))
    assert np.allclose(agent.weights[0] / agent.weights[0, 0], features(3.0, 0.6, agent.settings))


def _two_state_run(agent, n, seed):
    """States low NH4 (1 g N/m3) and high NH4 (8 g N/m3), drawn at random whatever the action; the cost
    of an action depends on the state: low NH4 -> (1, 2, 3) EUR, high NH4 -> (3, 2, 1) EUR."""
    states = {"low": (1.0, 1.5), "high": (8.0, 1.5)}
    costs = {"low": (1.0, 2.0, 3.0), "high": (3.0, 2.0, 1.0)}
    rng = np.random.default_rng(seed)
    s, cost = "low", None
    for k in range(n):
        _, info = agent.act(_obs(k / 96, *states[s], cost=cost))
        cost = costs[s][info["action_index"]]
        s = ("low", "high")[int(rng.integers(2))]
    return {name: features(*x, agent.settings) for name, x in states.items()}, costs


def test_the_agent_learns_a_state_dependent_policy_on_a_two_state_problem():
    agent = ITPIAgent(ITPISettings(epsilon=0.3))
    agent.reset(seed=0)
    phis, costs = _two_state_run(agent, 3000, seed=2)
    assert agent.greedy(phis["low"]) == 0   # the lowest set-point is cheap at low NH4
    assert agent.greedy(phis["high"]) == 2  # the highest at high NH4
    # and Q is close to the true Q: c(s, a) + gamma * V with V = min cost / (1 - gamma) = 1 / (1 - gamma)
    gamma = agent.settings.gamma
    for name in ("low", "high"):
        q_true = np.array(costs[name]) + gamma / (1 - gamma)
        assert agent.q_values(phis[name]) == pytest.approx(q_true, rel=0.06)


def test_an_agent_restored_from_get_state_acts_and_learns_identically():
    s = ITPISettings(epsilon=0.2)
    trained = ITPIAgent(s)
    trained.reset(seed=1)
    _two_state_run(trained, 500, seed=3)
    stored = json.loads(json.dumps(trained.get_state()))  # as plain JSON data
    restored = ITPIAgent(s)
    restored.set_state(stored)
    assert restored.n_updates == trained.n_updates == 499
    fresh = ITPIAgent(s)
    runs = []
    for agent in (trained, restored, fresh):
        agent.reset(seed=7)
        acts, tds = [], []
        for k in range(300):
            _, info = agent.act(_obs(10 + k / 96, 1.0 + (k * 37 % 8), 0.5 + (k * 11 % 4) * 0.4,
                                     cost=None if k == 0 else 2.0 + (k % 3)))
            acts.append(info["action_index"])
            tds.append(info.get("td_error_EUR", 0.0))
        runs.append((acts, tds, agent.weights.copy()))
    (a1, t1, w1), (a2, t2, w2), (a3, _, _) = runs
    assert a1 == a2 and t1 == t2 and np.array_equal(w1, w2)
    assert a3 != a1  # a fresh agent (no stored state) acts otherwise: the restore matters


def test_learning_converges_to_the_true_q_of_a_known_mdp():
    """One state, action costs c = (3, 1, 2) EUR: Q*(a) = c_a + gamma * min(c) / (1 - gamma)."""
    s = ITPISettings(gamma=0.9, step=0.1)
    agent = ITPIAgent(s)
    agent.reset(seed=0)
    costs = np.array([3.0, 1.0, 2.0])
    phi = features(4.0, 1.5, s)
    rng = np.random.default_rng(1)
    for _ in range(20000):
        a = int(rng.integers(3))  # off-policy: uniformly random behaviour
        agent.update(phi, a, costs[a], phi)
    q_true = costs + s.gamma * costs.min() / (1 - s.gamma)
    assert agent.q_values(phi) == pytest.approx(q_true, rel=1e-2)
    assert agent.greedy(phi) == 1


def test_divergence_is_detected_and_reported():
    agent = ITPIAgent(ITPISettings(max_weight=100.0, step=1.0, gamma=0.99))
    phi = features(10.0, 2.0, agent.settings)
    with pytest.raises(QDivergenceError, match="diverged at t = 2.0000 d"):
        for k in range(10000):  # true Q = 50 / (1 - 0.99) = 5000 EUR > max_weight
            agent.update(phi, k % 3, 50.0, phi, t_d=2.0)


def test_bad_settings_and_missing_cost_are_rejected():
    with pytest.raises(ValueError, match="instruction_time_d"):
        ITPISettings(instruction_time_d=-1)
    with pytest.raises(ValueError, match="gamma"):
        ITPISettings(gamma=1.0)
    agent = ITPIAgent()
    agent.act(_obs(0.0, 2.0, 1.0))
    with pytest.raises(ValueError, match="last_step"):
        agent.act(_obs(0.01, 2.0, 1.0))


def test_agent_learns_on_a_short_plant_run(sim, closed_loop_ss):
    from plant.economics.cost import StepCost
    from plant.inputs.weather import weather_influent
    from plant.simulation.loop import simulate
    inf = weather_influent(2, seed=1)
    agent = ITPIAgent(ITPISettings(instruction_time_d=1.0))
    res = simulate(sim, agent, inf, closed_loop_ss, step_summary=StepCost(), seed=3)
    instructed = res.infos["instructed"][:96]
    assert np.all(instructed == 1.0) and np.all(res.infos["instructed"][96:] == 0.0)
    td = np.abs(res.infos["td_error_EUR"][1:])
    assert np.all(np.isfinite(td))
    # during the instruction (dry day: the operator always picks 1.20) the TD error of that
    # action shrinks as Q learns the cost scale (about 15 EUR per step)
    assert td[83:95].mean() < 0.25 * td[:12].mean()  # last 3 h of the day vs its first 3 h
    # afterwards the never-tried actions still have Q = 0, optimistic for a cost: it tries them
    actions = res.infos["action_index"]
    assert set(actions[:96]) == {0.0} and len(set(actions[96:])) > 1


def test_a_frozen_agent_keeps_its_q_and_acts_greedily():
    agent = ITPIAgent(ITPISettings(epsilon=0.5))
    agent.weights[:, 0] = [5.0, 1.0, 3.0]
    frozen = agent.frozen()
    frozen.reset(seed=1)                               # as simulate() does: the weights stay
    for k in range(20):
        _, info = frozen.act(_obs(k / 96, 2.0, 1.0, cost=None if k == 0 else 10.0))
        assert info["action_index"] == 1 and "td_error_EUR" not in info
    assert np.array_equal(frozen.weights, agent.weights) and frozen.n_updates == 0


def test_the_authors_wiring_reads_tank2_nitrate_through_their_limiter_and_tank5_o2():
    from plant.bsm1.system import SYSTEM_STATE_INDEX
    agent = make("itpi", state="authors_wiring", epsilon=0.0)
    x = np.zeros(149)
    x[SYSTEM_STATE_INDEX["tank2.S_NO"]], x[SYSTEM_STATE_INDEX["tank5.S_O"]] = 7.5, 1.3
    x[SYSTEM_STATE_INDEX["tank5.S_NH"]] = 3.0                         # not what this wiring reads
    assert agent.observe(Observation.from_state(0.0, x, np.zeros(14), "dry")) == (7.5, 1.3)
    x[SYSTEM_STATE_INDEX["tank2.S_NO"]] = 25.0                        # beyond the limiter's 20 g N/m3
    assert agent.observe(Observation.from_state(0.0, x, np.zeros(14), "dry"))[0] == 20.0
    x[SYSTEM_STATE_INDEX["tank2.S_NO"]] = 0.0
    assert agent.observe(Observation.from_state(0.0, x, np.zeros(14), "dry"))[0] == 0.1


def test_the_effluent_state_reads_the_settler_top_layer_nh4():
    from plant.bsm1.system import SYSTEM_STATE_INDEX
    agent = make("itpi", state="effluent")
    assert agent.settings.signals == ("settler.layer1.S_NH", "tank5.S_O")
    x = np.zeros(149)
    x[SYSTEM_STATE_INDEX["settler.layer1.S_NH"]], x[SYSTEM_STATE_INDEX["tank5.S_O"]] = 2.5, 0.9
    assert agent.observe(Observation.from_state(0.0, x, np.zeros(14), "dry")) == (2.5, 0.9)


def test_an_unknown_state_location_lists_the_valid_ones():
    with pytest.raises(ValueError, match="ITPISettings.state.*tank5.*effluent.*authors_wiring"):
        ITPISettings(state="tank6")


@pytest.mark.parametrize("field, value", [("actions_g_m3", (1.0, 1.0)), ("actions_g_m3", ("a", 1.0)),
                                          ("actions_g_m3", (True, 2.0)), ("learning", "maybe"), ("learning", 0)])
def test_nonsense_agent_settings_are_refused_naming_the_field(field, value):
    with pytest.raises(ValueError, match=f"ITPISettings.{field} must be"):
        ITPISettings(**{field: value})


def test_the_hour_of_day_option_multiplies_the_features_by_its_harmonics_and_keeps_the_papers_keys():
    from controllers.registry import spec
    s = ITPISettings(hour_of_day=1)
    base = features(3.0, 1.0, ITPISettings())
    phi = features(3.0, 1.0, s, t_d=10.25)                       # 6 h: sin = 1, cos = 0
    assert phi.shape == (27,) and s.n_features == 27
    assert np.allclose(phi[:9], base) and np.allclose(phi[9:18], base) and np.allclose(phi[18:], 0, atol=1e-12)
    t = np.array([0.0, 0.3, 0.75])
    many = features_many(np.full(3, 3.0), np.full(3, 1.0), s, t)
    assert np.allclose(many, [features(3.0, 1.0, s, x) for x in t])
    agent = ITPIAgent(dataclasses.replace(s, epsilon=0.0))
    agent.weights[:, 9:18] = np.outer([1.0, 0.0, -1.0], base / (base @ base))  # dear mornings, cheap evenings
    assert agent.act(_obs(0.25, 3.0, 1.0))[1]["action_index"] == 2
    agent.reset()
    assert agent.act(_obs(0.75, 3.0, 1.0))[1]["action_index"] == 0
    with pytest.raises(ValueError, match="the features need the time t_d"):
        features(3.0, 1.0, s)
    with pytest.raises(ValueError, match="hour_of_day must be None"):
        ITPISettings(hour_of_day=0)
    assert "hour_of_day" not in dict(spec("itpi").settings)  # the paper's agent: the keys of runs made before it
    assert spec("itpi", hour_of_day=2) != spec("itpi")
