"""Behaviour of the ITPI agent: update, greedy choice, instruction, convergence, divergence guard."""
import numpy as np
import pytest

from controllers.base import Observation
from controllers.itpi import ITPIAgent, ITPISettings, QDivergenceError, features
from plant.components import reactor_index


def _obs(t, nh4, o2, weather="dry", cost=None):
    x = np.zeros(149)
    x[reactor_index(5, "S_NH")] = nh4
    x[reactor_index(5, "S_O")] = o2
    return Observation(t, x, np.zeros(14), weather, None if cost is None else {"cost_EUR": cost})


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
    from plant.cost import StepCost
    from plant.simulate import simulate
    from plant.weather import weather_influent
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
