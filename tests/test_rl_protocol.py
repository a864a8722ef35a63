"""The deep-RL study's protocol (issue: a protocol that can tell policies apart): training, validation
and evaluation episodes that differ and never share a seed, validation weather that covers storm, rain
and dry, actions every algorithm can express with an initial policy inside its range, a reward baseline
that leaves only what the actions change, the constrained reward of an agent on every handle, and the
statistics of the report (a bootstrap over both seed axes, the probability of improvement)."""
import dataclasses

import gymnasium
import numpy as np
import pytest

from experiments.gym import ENV_ID
from experiments.rl_training import episodes
from experiments.rl_training.analysis import crossed_bootstrap, iqm_ci, performance_profile, probability_of_improvement
from experiments.rl_training.settings import DQN_SETPOINTS_G_M3, TrainingSettings
from experiments.rl_training.train import CURVE, build, train, vec_env
from experiments.setups.itpi import ITPIStudySettings, arm_specs
from plant.instrumentation.operation import DO_SETPOINT_RANGE_G_M3

TINY = dict(preset="daily", days=2, episode_days=1, n_envs=1, checkpoint_every_d=1, learning_starts=24,
            batch_size=16, n_steps=96)
STUDY = ITPIStudySettings(days=2, seeds=1, arms=arm_specs(("operator", "itpi_0d")))


def make(**options):
    return gymnasium.make(ENV_ID, **{"preset": STUDY, "days": 1, **options})


# -- the three sets of episodes ---------------------------------------------------------------------
@pytest.mark.parametrize("training, validation, evaluation, shared", [
    ([10_001, 10_002], [5_000], range(0, 5), None),
    ([10_001, 5_000], [5_000], range(0, 5), "training and validation"),
    ([10_001], [3], range(0, 5), "validation and evaluation"),
    (episodes.TRAINING_SEEDS, [5_001], [12_345], "training and evaluation"),
])
def test_sets_of_episodes_that_share_a_seed_are_refused_naming_both(training, validation, evaluation, shared):
    if shared is None:
        episodes.check_disjoint(training, validation, evaluation)
        return
    with pytest.raises(ValueError, match=f"the {shared} episodes share seed"):
        episodes.check_disjoint(training, validation, evaluation)


def test_the_three_seed_ranges_are_apart():
    episodes.check_disjoint(episodes.TRAINING_SEEDS, episodes.VALIDATION_SEEDS, episodes.EVALUATION_SEEDS)


def test_the_validation_episodes_hold_storm_rain_and_dry_weather_and_differ():
    """The paper preset after its 112-day warm-up, three windows of 28 days: one with a storm block, one
    with rain and no storm, one dry only, three different seeds of the validation range."""
    seeds = episodes.validation_episodes("paper", 112, 28, 3)
    assert len(set(seeds)) == 3 and all(s in episodes.VALIDATION_SEEDS for s in seeds)
    weathers = [episodes.window_weather("paper", s, 112, 28) for s in seeds]
    assert "storm" in weathers[0]
    assert "rain" in weathers[1] and "storm" not in weathers[1]
    assert weathers[2] == {"dry"}


def test_a_validation_seed_among_the_training_seeds_stops_the_training_before_any_work(tmp_path, monkeypatch):
    """The probe of the issue: the validation episodes set to a training episode's seed."""
    from experiments.rl_training import train as train_module
    monkeypatch.setattr(train_module, "validation_episodes", lambda *a: (10_000 + 7,))
    with pytest.raises(ValueError, match="the training and validation episodes share seed"):
        train(TrainingSettings(algo="sac", validation_seeds=1, validation_days=1, **TINY), tmp_path, processes=False)
    assert not any(tmp_path.iterdir())                                     # nothing written


def test_a_training_stores_the_seeds_of_its_episodes_all_apart_from_validation_and_evaluation(tmp_path):
    folder = train(TrainingSettings(algo="td3", validation_seeds=1, validation_days=1, **TINY), tmp_path,
                   processes=False)
    with np.load(folder / CURVE) as z:
        training, validation = z["training_episode_seeds"], z["validation_episode_seeds"]
    # two 1-day episodes and the vectorised environment's reset after the last: each its own weather
    assert training.size == 3 and len(set(training.tolist())) == 3
    assert all(s in episodes.TRAINING_SEEDS for s in training.tolist())
    assert validation.tolist() == list(episodes.validation_episodes("daily", 0, 1, 1))


# -- actions ----------------------------------------------------------------------------------------
def test_dqns_actions_are_the_whole_setpoint_range_on_a_tenth_grid():
    lo, hi = DO_SETPOINT_RANGE_G_M3
    assert DQN_SETPOINTS_G_M3[0] == lo and DQN_SETPOINTS_G_M3[-1] == hi
    assert np.allclose(np.diff(DQN_SETPOINTS_G_M3), 0.1)
    assert 0.8 in DQN_SETPOINTS_G_M3                                       # the two-year best constant


@pytest.mark.parametrize("algo", ["sac", "td3", "ppo", "dqn"])
def test_each_algorithms_initial_policy_is_inside_the_setpoint_range_not_at_a_bound(algo):
    lo, hi = DO_SETPOINT_RANGE_G_M3
    for seed in range(3):
        ts = TrainingSettings(algo=algo, seed=seed, **TINY)
        env = vec_env(ts, processes=False)
        model = build(ts, env)
        action, _ = model.predict(env.reset(), deterministic=True)
        interface = env.envs[0].unwrapped.interface
        sp = (interface.setpoints_g_m3[int(action[0])] if algo == "dqn"
              else float(interface.physical(np.asarray(action[0], float))[0]))
        assert lo + 0.1 < sp < hi - 0.1, (algo, seed, sp)


def test_a_normalised_action_maps_onto_the_range_and_back():
    env = make(action_space="box", normalized_actions=True).unwrapped
    lo, hi = env.interface.low[0], env.interface.high[0]
    assert env.action_space.low.tolist() == [-1.0] and env.action_space.high.tolist() == [1.0]
    assert env.interface.physical(np.array([-1.0]))[0] == lo
    assert env.interface.physical(np.array([0.0]))[0] == pytest.approx((lo + hi) / 2)
    assert env.interface.physical(np.array([5.0]))[0] == hi                # clipped
    env.reset(seed=0)
    info = env.step(np.array([0.5]))[4]
    assert info["DO_setpoint_g_m3"] == pytest.approx(lo + 0.75 * (hi - lo))
    assert env.interface.normalized_of(np.array([info["DO_setpoint_g_m3"]]))[0] == pytest.approx(0.5)


# -- the reward -------------------------------------------------------------------------------------
def test_the_reward_baseline_does_not_depend_on_the_action_and_is_zero_at_its_own_constant():
    """The shadow plant runs the same episode under the baseline's constant: the same baseline whatever
    the agent does, and a reward of exactly 0 where the agent does what the baseline does."""
    same, other = (make(action_space="box", reward_baseline_g_m3=2.0) for _ in range(2))
    plain = make(action_space="box")
    for env in (same, other, plain):
        env.reset(seed=4)
    for _ in range(8):
        r_same, i_same = same.step(np.array([2.0]))[1::3]
        r_other, i_other = other.step(np.array([0.9]))[1::3]
        r_plain = plain.step(np.array([0.9]))[1]
        assert r_same == 0.0 and i_same["objective_EUR"] == i_same["baseline_objective_EUR"]
        assert i_other["baseline_objective_EUR"] == i_same["baseline_objective_EUR"]
        assert r_other == pytest.approx(r_plain + i_same["baseline_objective_EUR"], rel=1e-12, abs=1e-12)


def test_the_energy_and_violations_reward_weighs_the_excess_over_the_limits():
    """At a DO of 0.5 g/m3 the effluent NH4 breaks its 4 g/m3 limit: the reward is minus the energy cost
    and the weight times the excess integrated over the interval, which adds up over shorter intervals."""
    w = 10.0
    hourly = make(action_space="box", reward="energy_violations", violation_weight_EUR_per_g_m3_d=w,
                  decision_interval_min=60)
    quarter = make(action_space="box", reward="energy_violations", violation_weight_EUR_per_g_m3_d=w)
    hourly.reset(seed=3)
    quarter.reset(seed=3)
    excess, peak = 0.0, 0.0
    for _ in range(24):
        _, r, _, _, info = hourly.step(np.array([0.5]))
        quarters = [quarter.step(np.array([0.5]))[4] for _ in range(4)]
        over = info["excess_S_NH_g_m3_d"] + info["excess_N_tot_g_m3_d"]
        assert r == pytest.approx(-(info["energy_EUR"] + w * over), rel=1e-12)
        assert info["excess_S_NH_g_m3_d"] == pytest.approx(sum(q["excess_S_NH_g_m3_d"] for q in quarters), rel=1e-9,
                                                           abs=1e-12)
        excess += info["excess_S_NH_g_m3_d"]
        peak = max([peak, *(q["effluent_S_NH_g_m3"] for q in quarters)])
    assert peak > 4.0 and excess > 0


@pytest.mark.parametrize("options, named", [
    ({"reward": "profit"}, "reward"),
    ({"violation_weight_EUR_per_g_m3_d": -1.0}, "violation_weight_EUR_per_g_m3_d"),
    ({"reward_baseline_g_m3": 0.0}, "reward_baseline_g_m3"),
    ({"action_space": "discrete", "normalized_actions": True}, "normalized_actions"),
])
def test_bad_reward_and_action_options_are_named(options, named):
    with pytest.raises(ValueError, match=named):
        make(**options)


# -- the statistics ---------------------------------------------------------------------------------
def test_the_crossed_bootstrap_carries_the_spread_of_the_evaluation_seeds_too():
    """Training seeds that agree and evaluation seeds that differ: an interval over the training seeds
    alone is nil, the crossed one is not; the point is the IQM of the per-training-seed means."""
    rng = np.random.default_rng(0)
    weather = rng.normal(0, 1.0, 10)                                       # per evaluation seed
    scores = np.array([weather + 0.01 * k for k in range(5)])             # 5 training seeds x 10 evaluation seeds
    point, lo, hi = crossed_bootstrap(scores)
    _, lo1, hi1 = iqm_ci(scores.mean(axis=1))
    assert point == pytest.approx(iqm_ci(scores.mean(axis=1))[0])
    assert hi1 - lo1 < 0.05 < hi - lo
    assert crossed_bootstrap(scores) == (point, lo, hi)                    # seeded
    assert np.isnan(crossed_bootstrap(scores[:1])[1])


def test_the_probability_of_improvement_is_one_for_a_cheaper_policy_and_a_half_for_the_same():
    rng = np.random.default_rng(1)
    y = rng.normal(100, 5, (5, 8))
    assert probability_of_improvement(y - 50, y)[0] == 1.0
    assert probability_of_improvement(y + 50, y)[0] == 0.0
    p, lo, hi = probability_of_improvement(y, y)
    assert p == pytest.approx(0.5, abs=0.15) and lo < 0.5 < hi
    const = y.mean(axis=0, keepdims=True)                                  # one row: a constant
    assert 0 <= probability_of_improvement(y, const)[0] <= 1


def test_the_performance_profile_is_the_share_of_runs_at_least_each_saving():
    prof = performance_profile([[-1.0, 0.0], [0.5, 2.0]], taus=(-2.0, 0.0, 0.5, 3.0))
    assert prof.tolist() == [1.0, 0.75, 0.5, 0.0]


# -- the search -------------------------------------------------------------------------------------
@pytest.mark.parametrize("algo", ["sac", "td3", "ppo", "dqn"])
def test_every_sampled_trial_is_a_valid_training_and_the_off_policy_ones_make_a_gradient_step_per_transition(algo):
    optuna = pytest.importorskip("optuna")
    from experiments.rl_training.tune import TuningSettings, space
    search = TuningSettings(algo=algo)
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    intervals = set()
    for _ in range(30):
        sampled = space(study.ask(), algo, search.n_envs, search.validate_every_d)
        ts = dataclasses.replace(search.base(), **sampled)                 # refused if invalid
        intervals.add(ts.decision_interval_min)
        if algo in ("sac", "td3"):
            assert ts.gradient_steps == ts.train_every * ts.n_envs
        # the reward's scale follows the decision interval: the same scale per 15 min
        assert ts.reward_scale_EUR / ts.steps_per_decision in (0.02, 0.05, 0.2, 1.0)
    assert intervals == {15.0, 60.0}
