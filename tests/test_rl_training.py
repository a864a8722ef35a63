"""The deep-RL training (``experiments.rl_training``): a tiny training through the Gymnasium environment
that an interruption does not change, a stored policy that joins the studies, and bad options named."""
import numpy as np
import pytest

from controllers import check_controller, make
from experiments.rl_training.settings import TrainingSettings
from experiments.rl_training.train import CURVE, POLICY, train

# 2 days of one environment in episodes of 1 d, a checkpoint after each day: a few hundred steps
TINY = dict(preset="daily", days=2, episode_days=1, n_envs=1, checkpoint_every_d=1, learning_starts=24,
            batch_size=16, n_steps=96)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """{algo: folder} of uninterrupted tiny trainings."""
    root = tmp_path_factory.mktemp("train")
    return {algo: train(TrainingSettings(algo=algo, **TINY), root, processes=False) for algo in ("sac", "dqn")}


def _params(folder):
    policy = make("sb3", path=str(folder / POLICY))
    return {k: v.numpy().copy() for k, v in policy.model.policy.state_dict().items()}


@pytest.mark.parametrize("algo", ["sac", "dqn"])
def test_an_interrupted_training_resumes_to_the_same_numbers(trained, tmp_path, algo):
    ts = TrainingSettings(algo=algo, **TINY)
    folder = train(ts, tmp_path, processes=False, stop_after_chunks=1)   # interrupted after day 1
    assert (folder / "checkpoint" / "state.pkl").exists() and not (folder / POLICY).exists()
    folder = train(ts, tmp_path, processes=False)                        # the same command again
    assert not (folder / "checkpoint").exists()
    a, b = _params(trained[algo]), _params(folder)
    assert set(a) == set(b) and all(np.array_equal(a[k], b[k]) for k in a)
    with np.load(trained[algo] / CURVE) as x, np.load(folder / CURVE) as y:
        assert x["cost_EUR"].shape == (1, 192) and np.array_equal(x["cost_EUR"], y["cost_EUR"])


def test_a_resumed_training_runs_torch_on_one_thread_as_a_fresh_one_does(tmp_path):
    import torch
    ts = TrainingSettings(algo="td3", **TINY)
    train(ts, tmp_path, processes=False, stop_after_chunks=1)
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)  # as a new process starts, on a machine of two cores
        train(ts, tmp_path, processes=False)  # resumed from the checkpoint
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


def test_a_training_learns_and_another_seed_trains_another_policy(trained, tmp_path):
    other = train(TrainingSettings(algo="sac", seed=1, **TINY), tmp_path, processes=False)
    a, b = _params(trained["sac"]), _params(other)
    assert any(not np.array_equal(a[k], b[k]) for k in a)
    untrained = train(TrainingSettings(algo="sac", **{**TINY, "days": 1, "learning_starts": 96}), tmp_path,
                      processes=False)  # no gradient step: the policy is the initial one
    c = _params(untrained)
    assert any(not np.array_equal(a[k], c[k]) for k in a if "actor" in k)


def test_a_trained_policy_passes_the_controller_contract(trained):
    done = check_controller("sb3", settings={"path": str(trained["dqn"] / POLICY)}, steps=8)
    assert {"decisions", "reproducible"} <= set(done)


def test_training_settings_name_the_bad_field():
    with pytest.raises(ValueError, match=r"algo must be one of \['dqn', 'sac', 'td3', 'ppo'\]"):
        TrainingSettings(algo="a2c")
    with pytest.raises(ValueError, match="days must be an integer >= 1"):
        TrainingSettings(days=0)
    with pytest.raises(ValueError, match="whole number of PPO rollouts"):
        TrainingSettings(algo="ppo", checkpoint_every_d=1, n_steps=100)
    with pytest.raises(ValueError, match="DeepRLSettings: gamma must be in"):
        TrainingSettings(gamma=1.5)


@pytest.mark.parametrize("args, message", [
    (["--algo", "sac,a2c"], "--algo: unknown algorithm(s) ['a2c']"),
    (["--set", "learnig_rate=0.1"], "--set: unknown setting(s) ['learnig_rate']"),
    (["--episode-days", "2000"], "--episode-days 2000 is longer than the preset's run (730 d less its 112 d"),
    (["--multi", "dqn", "--algo", "dqn"], "--multi: ['dqn'] are not continuous algorithms"),
    (["--sanity", "td3"], "--sanity: ['td3'] are not among --algo"),
    (["--observations", "paper,eyes"], "--observations: unknown variant(s) ['eyes']"),
    (["--eval-seeds", "0"], "--eval-seeds must be 1..5000"),
    (["--algo", "none"], "--algo none needs --startup ARMS"),
    (["--startup", "sac_0d,fixed_1.20"], "['fixed_1.20'] are not deep-RL arms"),
    (["--seeds", "0"], "--seeds: '0' is not a count"),
    (["--seeds", "sac=3,td3=5"], "--seeds: 'td3' is not among --algo ('sac',)"),
    (["--algo", "sac,td3", "--seeds", "sac=3"], "--seeds: no count for ['td3']"),
])
def test_bad_options_are_one_line_before_any_work(tmp_path, capsys, args, message):
    from experiments.rl_training.cli import main
    with pytest.raises(SystemExit) as exc:
        main([*args, "--store", str(tmp_path / "s"), "--eval-store", str(tmp_path / "e")])
    assert exc.value.code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "s").exists()  # refused before the store is made


def test_each_algorithm_trains_its_own_number_of_seeds_on_every_variant():
    from experiments.rl_training.cli import build_trainings, parser
    args = parser().parse_args(["--algo", "sac,td3", "--seeds", "sac=2,td3=3", "--multi", "td3",
                                "--multi-weights", "30,100"])
    count = {}
    for ts in build_trainings(args):
        count[ts.algo, ts.observation, ts.handles] = count.get((ts.algo, ts.observation, ts.handles), 0) + 1
    assert {k: v for k, v in count.items() if k[2] == ("DO5",)} == {
        ("sac", "paper", ("DO5",)): 2, ("sac", "blind", ("DO5",)): 2,
        ("td3", "paper", ("DO5",)): 3, ("td3", "blind", ("DO5",)): 3}
    assert sum(v for k, v in count.items() if k[2] != ("DO5",)) == 2  # one seed per multi-handle weight


def test_the_start_up_arms_share_the_itpi_studys_runs_and_stand_beside_itpi_of_their_instruction():
    from experiments.core.store import settings_key
    from experiments.rl_training.startup import check_arms, startup_study
    from experiments.setups.presets import preset
    study = startup_study("paper", ("sac_0d", "dqn_90d"), seeds=3)
    assert study.arm_names == ("operator", "itpi_0d", "fixed_1.20", "itpi_90d", "sac_0d", "dqn_90d")
    main = preset("paper")
    for arm in ("operator", "itpi_0d", "itpi_90d", "fixed_1.20"):      # the main job's stored runs, reused
        assert settings_key(study.run_settings(arm, 2)) == settings_key(main.run_settings(arm, 2))
    deep = study.run_settings("dqn_90d", 0).controller.settings_object()
    assert deep.algo == "dqn" and deep.instruction_time_d == 90 and deep.signals == main.agent_settings().signals
    with pytest.raises(ValueError, match="are not deep-RL arms"):
        check_arms(("sac_0d", "itpi_0d"))


def test_the_policy_a_start_up_run_ended_with_is_exported_and_acts_as_the_agent_did(tmp_path, sim):
    from types import SimpleNamespace

    from controllers import spec
    from experiments.rl_training.startup import export_policies
    from plant.bsm1.steady_state import steady_state
    from plant.economics.cost import StepCost
    from plant.inputs.builtin_influent import builtin_influent
    from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
    from plant.simulation.loop import simulate
    day = builtin_influent(["dry"])
    x0 = steady_state(sim, DEFAULT_CLOSED_LOOP, day.data.mean(axis=0))
    s = spec("deep_rl", algo="sac", learning_starts=24, batch_size=16)
    agent = s.build()
    simulate(sim, agent, day, x0, seed=0, step_summary=StepCost())
    untrained = spec("deep_rl", algo="dqn")
    results = {"sac_0d": SimpleNamespace(meta={"controller_state": agent.get_state()}),
               "dqn_0d": SimpleNamespace(meta={"controller_state": untrained.build().get_state()})}
    study = SimpleNamespace(arm_names=("operator", "sac_0d", "dqn_0d"), seeds=1,
                            run_settings=lambda arm, seed: SimpleNamespace(arm=arm, controller={"sac_0d": s}.get(
                                arm, untrained)))
    store = SimpleNamespace(load=lambda rs: results.get(rs.arm))
    paths = export_policies(study, store, tmp_path)
    assert [p.name for p in paths] == ["sac_0d_seed0.pt"]               # the untrained DQN is not exported
    a = simulate(sim, agent.frozen(), day, x0, seed=4, n_steps=48, step_summary=StepCost())
    b = simulate(sim, make("sb3", path=str(paths[0])), day, x0, seed=4, n_steps=48, step_summary=StepCost())
    assert np.array_equal(a.infos["DO_setpoint_g_m3"], b.infos["DO_setpoint_g_m3"])


def test_a_trained_policy_is_exported_as_the_same_bytes_with_its_sidecar(trained, tmp_path):
    from controllers.registry import spec
    from experiments.rl_training.report import export_trained

    ts = TrainingSettings(algo="dqn", **TINY)
    (path,) = export_trained([ts], trained["dqn"].parent, tmp_path / "policies")
    assert path.name == "dqn_trained_seed0.pt" and path.read_bytes() == (trained["dqn"] / POLICY).read_bytes()
    here, there = spec("sb3", path=str(path)), spec("sb3", path=str(trained["dqn"] / POLICY))
    assert dict(here.kwargs)["sha256"] == dict(there.kwargs)["sha256"]     # the same policy, read from its copy
    copies = [make("sb3", path=str(p)) for p in (path, trained["dqn"] / POLICY)]
    assert copies[0].interface.options() == copies[1].interface.options()   # the sidecar came along
    assert np.array_equal(copies[0].scales, copies[1].scales)


def test_a_crafted_checkpoint_runs_nothing_and_the_training_restarts_from_zero_saying_so(trained, tmp_path):
    """A checkpoint's state.pkl replaced by a pickle payload: it does not verify, so it is never
    unpickled; the resume says so and restarts, to the numbers of an uninterrupted training."""
    import os
    import pickle

    class Payload:
        def __reduce__(self):
            return (os.makedirs, (str(tmp_path / "ran"),))

    ts = TrainingSettings(algo="dqn", **TINY)
    folder = train(ts, tmp_path, processes=False, stop_after_chunks=1)
    (folder / "checkpoint" / "state.pkl").write_bytes(pickle.dumps(Payload()))
    with pytest.warns(RuntimeWarning, match=r"state\.pkl does not match its signature.*nothing was unpickled, the "
                                            r"training restarts from zero"):
        folder = train(ts, tmp_path, processes=False)
    assert not (tmp_path / "ran").exists()
    a, b = _params(trained["dqn"]), _params(folder)
    assert all(np.array_equal(a[k], b[k]) for k in a)


class _Payload:
    """A pickle that makes a folder when it is unpickled: proof that a file's code ran."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        import os
        return (os.makedirs, (self.marker,))


def _plant(folder, name, marker):
    import pickle
    (folder / name).write_bytes(pickle.dumps(_Payload(marker)))


@pytest.mark.parametrize("algo, name", [("dqn", "model.zip"), ("dqn", "state.pkl"), ("dqn", "replay_buffer.pkl"),
                                        ("dqn", "manifest.json"), ("dqn", "extra.pkl"), ("ppo", "replay_buffer.pkl")])
def test_a_checkpoint_with_any_of_its_files_planted_runs_nothing_on_resume(tmp_path, algo, name):
    """Each file of a checkpoint folder replaced (or one added: an extra pickle, a replay buffer where the
    algorithm has none) by a pickle payload: the folder does not verify, nothing is unpickled, the
    training restarts from zero, saying so."""
    ts = TrainingSettings(algo=algo, **TINY)
    folder = train(ts, tmp_path, processes=False, stop_after_chunks=1)
    marker = tmp_path / "ran"
    _plant(folder / "checkpoint", name, marker)
    with pytest.warns(RuntimeWarning, match="nothing was unpickled, the training restarts from zero"):
        train(ts, tmp_path, processes=False, stop_after_chunks=1)
    assert not marker.exists()


def test_a_replay_buffer_struck_from_the_manifest_and_planted_runs_nothing(tmp_path):
    """The attack that ran code before: the replay buffer's entry deleted from the manifest and a pickle
    planted in its place. The manifest is signed, so its edited list does not verify."""
    import json
    ts = TrainingSettings(algo="sac", **TINY)
    folder = train(ts, tmp_path, processes=False, stop_after_chunks=1)
    manifest = folder / "checkpoint" / "manifest.json"
    doc = json.loads(manifest.read_text())
    del doc["files"]["replay_buffer.pkl"]
    manifest.write_text(json.dumps(doc))
    _plant(folder / "checkpoint", "replay_buffer.pkl", tmp_path / "ran")
    with pytest.warns(RuntimeWarning, match=r"manifest\.json does not match its signature"):
        train(ts, tmp_path, processes=False, stop_after_chunks=1)
    assert not (tmp_path / "ran").exists()


def test_an_off_policy_checkpoint_without_its_replay_buffer_is_not_resumed(tmp_path):
    """A checkpoint signed without the replay buffer its algorithm has (a foreign or older writer): the buffer
    is required, so the checkpoint is passed over rather than resumed with an empty buffer."""
    from experiments.core import signing
    ts = TrainingSettings(algo="dqn", **TINY)
    folder = train(ts, tmp_path, processes=False, stop_after_chunks=1)
    ck = folder / "checkpoint"
    (ck / "replay_buffer.pkl").unlink()
    signing.sign(ck, ["model.zip", "state.pkl"])
    with pytest.warns(RuntimeWarning, match=r"replay_buffer\.pkl is not in the manifest"):
        train(ts, tmp_path, processes=False, stop_after_chunks=1)


def test_a_checkpoint_interrupted_while_moved_into_place_is_not_lost(trained, tmp_path):
    """Killed after the old checkpoint was moved aside, before the new one took its place: the previous one
    is resumed from (said so), the partial write discarded, and the numbers are the uninterrupted ones."""
    from experiments.rl_training.train import PARTIAL, PREVIOUS
    ts = TrainingSettings(algo="sac", **TINY)
    folder = train(ts, tmp_path, processes=False, stop_after_chunks=1)
    (folder / "checkpoint").rename(folder / PREVIOUS)
    (folder / PARTIAL).mkdir()
    with pytest.warns(RuntimeWarning, match=r"checkpoint\.partial \(an interrupted write\) is discarded; resuming "
                                            r"from .*checkpoint\.previous"):
        folder = train(ts, tmp_path, processes=False)
    a, b = _params(trained["sac"]), _params(folder)
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert not (folder / PREVIOUS).exists() and not (folder / PARTIAL).exists()
