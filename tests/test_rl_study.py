"""The deep-RL study as an RL researcher would run it: the blind sanity floor, model selection on
validation seeds, the statistics (IQM with bootstrap intervals), the best constant and the verdicts,
the hyperparameter search and its files, and episodes past the warm-up."""
import json

import numpy as np
import pytest

from controllers import make
from experiments.rl_training.analysis import best_constant, frozen_records, iqm, iqm_ci, sanity_floor, verdict
from experiments.rl_training.settings import TrainingSettings
from experiments.rl_training.train import BEST, CURVE, LAST, POLICY, train
from experiments.rl_training.tune import TuningSettings, load_hyperparams, tune, write_hyperparams

TINY = dict(preset="daily", days=2, episode_days=1, n_envs=1, checkpoint_every_d=1, learning_starts=24,
            batch_size=16, n_steps=96)


def test_a_blind_interface_observes_the_same_constant_whatever_the_plant_does():
    from controllers.rl_interface import Interface
    from plant.simulation.contract import Observation
    blind = Interface(blind=True, action_space="box")
    assert blind.observation_names == ("constant",) and blind.options()["blind"] is True
    obs = [Observation(t, None, np.zeros(14), "dry", None, {"tank5.S_NH": t, "tank5.S_O": 2 * t}) for t in (0.1, 3.0)]
    assert all(np.array_equal(blind.observe(o), [1.0]) for o in obs)
    assert Interface(**blind.options(), owner="again").blind          # the sidecar rebuilds it
    with pytest.raises(ValueError, match="blind: observes nothing"):
        Interface(blind=True, observe_time_of_day=True)


def test_the_statistics_are_the_interquartile_mean_with_a_bootstrap_interval():
    x = [1.0, 2.0, 3.0, 4.0, 100.0]
    assert iqm(x) == pytest.approx(3.0)                                # the middle half: 2, 3, 4
    point, lo, hi = iqm_ci(x)
    assert lo < point < hi and hi < 100                                 # the outlier does not carry the interval
    assert iqm_ci(x) == iqm_ci(x)                                       # seeded
    assert np.isnan(iqm_ci([1.0])[1])                                   # one seed: no interval


def test_the_best_constant_is_the_vertex_between_the_cheapest_grid_points():
    sp = [0.8, 1.0, 1.2, 1.4]
    cost = [(s - 1.07) ** 2 + 5 for s in sp]
    best, c = best_constant(sp, cost)
    assert best == pytest.approx(1.07) and c == min(cost)
    assert best_constant(sp, [1, 2, 3, 4])[0] == 0.8                    # at the edge: the edge


def test_a_policy_worse_than_the_best_constant_beyond_its_interval_is_a_failed_training():
    assert verdict(-2.0, -0.1) == "failed training"
    assert verdict(-0.05, 0.08) == "as good as the best constant (within +-0.1 %)"
    assert verdict(-0.5, 0.3).startswith("neither better nor within")      # an interval too wide to say
    assert verdict(0.1, 0.4) == "better than the best constant"
    assert verdict(-0.3, 0.05, margin=0.5) == "as good as the best constant (within +-0.5 %)"


def test_out_of_distribution_losing_to_that_influents_best_constant_is_no_transfer_not_a_failed_training():
    no_transfer = "worse than this influent's best constant: does not transfer"
    assert verdict(-2.0, -0.1, out_of_distribution=True) == no_transfer
    assert verdict(0.1, 0.4, out_of_distribution=True) == "better than this influent's best constant"


def _study(costs: dict, sp: dict):
    """A stand-in of load_study's dict: per arm, cost per (seed, step) [EUR] and the DO set-point."""
    out = {}
    for arm, c in costs.items():
        c = np.asarray(c, float)
        out[arm] = {"cost_EUR": c[:, None] * np.ones((1, 4)) / 4,
                    "DO_setpoint": np.full((c.size, 4), sp.get(arm, 1.2)),
                    "summary": [{"EQI_kgPU_d": 6000.0, "violations_percent": {"S_NH": 10.0}}] * c.size}
    return out


def test_the_records_compare_each_training_seed_with_the_best_constant_on_the_same_seeds():
    tss = [TrainingSettings(seed=k, observation="blind") for k in range(3)]
    costs = {"operator": [110, 120], "fixed_1.00": [104, 114], "fixed_1.10": [100, 110], "fixed_1.20": [103, 113],
             **{f"user_{ts.label()}": [100 + 2 * k, 110 + 2 * k] for k, ts in enumerate(tss)}}
    sps = {f"user_{ts.label()}": 1.10 + 0.1 * k for k, ts in enumerate(tss)}
    study = _study(costs, sps)
    records, constant = frozen_records(study, tss, lambda ts: f"user_{ts.label()}", constants=(1.0, 1.1, 1.2))
    (rec,) = records
    assert constant["grid_best_arm"] == "fixed_1.10" and 1.0 < constant["setpoint_g_m3"] < 1.2
    assert rec["training_seeds"] == 3 and rec["eval_seeds"] == 2
    assert rec["vs_best_constant_percent"] < 0 and rec["vs_operator_percent"] > 0
    floor = sanity_floor(records, constant, tss, lambda ts: sps[f"user_{ts.label()}"])
    assert floor[0]["learned_setpoints_g_m3"] == pytest.approx([1.10, 1.20, 1.30])
    assert floor[0]["gap_percent"] == pytest.approx([0.0, 100 * 2 / 105, 100 * 4 / 105])   # same seeds, cost gap
    assert floor[0]["max_gap_percent"] == pytest.approx(100 * 4 / 105)
    assert floor[0]["passed"] is False


def test_a_validated_training_keeps_the_policy_its_validation_found_cheapest(tmp_path):
    ts = TrainingSettings(algo="td3", validation_seeds=1, validation_days=1, **TINY)
    folder = train(ts, tmp_path, processes=False)
    with np.load(folder / CURVE) as z:
        costs = z["validation_cost_EUR_d"]
    assert costs.size == 2                                                # one validation per checkpoint interval
    best = json.loads((folder / f"{BEST}.json").read_text())
    assert best["validation_cost_EUR_d"] == pytest.approx(costs.min())
    assert (folder / POLICY).read_bytes() == (folder / BEST).read_bytes()
    side = json.loads((folder / f"{POLICY}.json").read_text())
    assert side["validation_cost_EUR_d"] == pytest.approx(costs.min())
    make("sb3", path=str(folder / POLICY))                               # its sidecar is its own (the hash holds)
    if costs.argmin() != costs.size - 1:
        assert (folder / POLICY).read_bytes() != (folder / LAST).read_bytes()


def test_an_interrupted_validated_training_resumes_to_the_same_numbers(tmp_path):
    ts = TrainingSettings(algo="sac", validation_seeds=1, validation_days=1, **TINY)
    whole = train(ts, tmp_path / "a", processes=False)
    train(ts, tmp_path / "b", processes=False, stop_after_chunks=1)
    resumed = train(ts, tmp_path / "b", processes=False)
    with np.load(whole / CURVE) as a, np.load(resumed / CURVE) as b:
        assert np.array_equal(a["validation_cost_EUR_d"], b["validation_cost_EUR_d"])
        assert np.array_equal(a["cost_EUR"], b["cost_EUR"])
    assert (whole / POLICY).read_bytes() == (resumed / POLICY).read_bytes()


def test_a_blind_policy_acts_as_a_constant_in_a_study(tmp_path):
    ts = TrainingSettings(algo="td3", observation="blind", **TINY)
    policy = make("sb3", path=str(train(ts, tmp_path, processes=False) / POLICY))
    from plant.simulation.contract import Observation
    acts = {policy.act(Observation(t, None, np.zeros(14), "dry", None, {"tank5.S_NH": t, "tank5.S_O": t}))[1][
        "DO_setpoint_g_m3"] for t in (0.1, 1.0, 7.0)}
    assert len(acts) == 1


def test_a_search_is_seeded_and_its_file_is_what_the_trainings_read(tmp_path):
    search = TuningSettings(algo="td3", trials=2, days=2, n_envs=1, validate_every_d=1, validation_seeds=1,
                            validation_days=1, preset="daily")
    a = tune(search, tmp_path / "a")
    b = tune(search, tmp_path / "b")
    assert [t["params"] for t in a["trials"]] == [t["params"] for t in b["trials"]]   # the same seed, the same trials
    assert [t["value_EUR_d"] for t in a["trials"]] == [t["value_EUR_d"] for t in b["trials"]]
    path = write_hyperparams(a, tmp_path / "hp")
    tuned = load_hyperparams("td3", tmp_path / "hp")
    assert tuned and set(tuned) == set(a["best"]["settings"]) and path.name == "td3.json"
    assert tune(search, tmp_path / "a")["trials"] == a["trials"]          # stored: nothing runs again


def test_a_bad_hyperparameter_file_is_named_with_its_field(tmp_path):
    (tmp_path / "sac.json").write_text(json.dumps({"algo": "sac", "settings": {"gama": 0.99}}))
    with pytest.raises(ValueError, match=r"sac.json: field\(s\) \['gama'\] are not tuned settings"):
        load_hyperparams("sac", tmp_path)
    (tmp_path / "sac.json").write_text(json.dumps({"algo": "sac", "settings": {"gamma": 1.5}}))
    with pytest.raises(ValueError, match="sac.json: .*gamma must be in"):
        load_hyperparams("sac", tmp_path)
    (tmp_path / "sac.json").write_text("{not json")
    with pytest.raises(ValueError, match="sac.json: not a hyperparameter file"):
        load_hyperparams("sac", tmp_path)
    assert load_hyperparams("td3", tmp_path) == {}                       # no file: the defaults


def test_the_shipped_hyperparameter_files_are_valid_training_settings():
    from experiments.rl_training.tune import HYPERPARAMS
    files = sorted(HYPERPARAMS.glob("*.json"))
    for f in files:
        algo = f.stem
        TrainingSettings(algo=algo, **load_hyperparams(algo))
        doc = json.loads(f.read_text())
        assert doc["complete"] >= 1 and doc["best_validation_cost_EUR_d"] == min(
            t["value_EUR_d"] for t in doc["top_trials"])


def test_an_episode_past_the_warm_up_starts_there_in_random_weather():
    import gymnasium

    import experiments.gym  # noqa: F401  (registers the environment)
    env = gymnasium.make("wwtp_bench/BSM1-v0", days=1, skip_days=112, disable_env_checker=True)
    _, info = env.reset(seed=3)
    assert info["t_d"] == pytest.approx(112.0)
    with pytest.raises(ValueError, match="skip_days: expected whole days"):
        gymnasium.make("wwtp_bench/BSM1-v0", skip_days=-1, disable_env_checker=True)
    with pytest.raises(ValueError, match="from day 700 does not fit"):
        gymnasium.make("wwtp_bench/BSM1-v0", days=60, skip_days=700, disable_env_checker=True)


def test_the_scoreboard_puts_a_multi_handle_policy_s_energy_and_effluent_beside_the_published_td3():
    from types import SimpleNamespace

    from experiments.bsm1_scoreboard.analysis import literature_targets
    from experiments.bsm1_scoreboard.settings import DEFAULT_ROW
    from experiments.setups.literature import CROLL_2023_TD3_AE_PE_PERCENT
    rows = [SimpleNamespace(name="td3_multi", label="td3_multi", controller=SimpleNamespace(name="sb3"),
                            do_tanks=(3, 4, 5)),
            SimpleNamespace(name="sac", label="sac", controller=SimpleNamespace(name="sb3"), do_tanks=(5,))]
    def row(ae, nh):
        return {"AE_kWh_d": ae, "PE_kWh_d": 300.0, "violation_S_NH_percent_of_time": nh, "EQI_kgPU_d": 6000.0}
    values = {DEFAULT_ROW: row(3700.0, 17.0), "td3_multi": row(3100.0, 17.0), "sac": row(3000.0, 17.0)}
    data = {"weathers": {"dry": {"rows": {k: {"status": "ok", "values": v} for k, v in values.items()}}}}
    (t,) = literature_targets(SimpleNamespace(rows=rows, weathers=("dry",)), data, True)  # not the tank-5 policy
    assert "AE + PE 3400 against 4000 kWh/d (-15.0 %)" in t["measured"]
    assert t["met"] is (-15.0 <= CROLL_2023_TD3_AE_PE_PERCENT)
    # the saving made by not nitrifying is not the published one
    values["td3_multi"] = row(2500.0, 95.0)
    data = {"weathers": {"dry": {"rows": {k: {"status": "ok", "values": v} for k, v in values.items()}}}}
    (t,) = literature_targets(SimpleNamespace(rows=rows, weathers=("dry",)), data, True)
    assert t["met"] is False and "S_NH violated 95.0 against 17.0 % of the time" in t["measured"]
