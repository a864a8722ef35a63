"""What is loaded runs nothing: a policy file or checkpoint crafted to run code runs none, a file that
no longer matches the hash its sidecar records is refused, and what shapes a number is in the key."""
import dataclasses
import hashlib
import json
import os
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest

from controllers.deep_rl import DeepRLAgent, DeepRLSettings
from controllers.policy_files import SB3PolicySettings, read_weights
from controllers.registry import make, spec
from experiments.core import signing
from experiments.core.store import SIGNATURE, signed_content


class _Payload:
    """Unpickling this creates the file ``marker``: what a malicious pickle would do, harmlessly."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.makedirs, (self.marker,))


def _sidecar_for(path: Path, like: Path) -> None:
    """The sidecar of ``like`` beside ``path``, with ``path``'s SHA-256 (a file whose sidecar matches it)."""
    side = json.loads(Path(f"{like}.json").read_text())
    side["sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    Path(f"{path}.json").write_text(json.dumps(side))


@pytest.fixture
def saved(tmp_path) -> Path:
    return DeepRLAgent(DeepRLSettings(algo="sac")).save(tmp_path / "good.pt")


def test_a_stable_baselines3_zip_whose_data_runs_code_runs_nothing(saved, tmp_path):
    """An SB3 zip: its ``data`` entry a pickle payload (SB3 itself would unpickle it), its ``policy.pth``
    real weights. Only the weights are read, as tensors: the payload never runs."""
    marker = tmp_path / "ran"
    evil = tmp_path / "evil.zip"
    with zipfile.ZipFile(evil, "w") as zf:
        zf.writestr("data", pickle.dumps(_Payload(marker)))
        zf.writestr("policy.pth", saved.read_bytes())
    _sidecar_for(evil, saved)
    policy = make("sb3", path=str(evil))
    assert not marker.exists() and policy.name.startswith("SAC policy")


@pytest.mark.parametrize("where", ["file", "zip"])
def test_weights_that_are_a_pickle_payload_are_refused_and_run_nothing(tmp_path, saved, where):
    marker = tmp_path / "ran"
    blob = pickle.dumps({"actor.mu.weight": _Payload(marker)})
    path = tmp_path / ("evil.pt" if where == "file" else "evil.zip")
    if where == "file":
        path.write_bytes(blob)
    else:
        with zipfile.ZipFile(path, "w") as zf:
            zf.writestr("policy.pth", blob)
    _sidecar_for(path, saved)
    with pytest.raises(ValueError, match=r"is not a readable policy file: torch's weights-only loader, which takes "
                                         r"tensors alone, refused it \(Unsupported .*\); it is never loaded "
                                         r"another way, since unpickling a file runs its code") as exc:
        make("sb3", path=str(path))
    assert not marker.exists()
    assert "weights_only" not in str(exc.value) and "will likely succeed" not in str(exc.value)  # no advice to load it


@pytest.mark.parametrize("scales, message", [([0.0, 1.0], "obs_scales"), ([float("nan"), 1.0], "obs_scales"),
                                             (["a", 1.0], "obs_scales")])
def test_a_sidecar_with_bad_obs_scales_is_refused_when_the_policy_is_named(saved, scales, message):
    """Before: obs_scales of 0 or NaN loaded and failed at the first decision with torch's message."""
    side = json.loads(Path(f"{saved}.json").read_text())
    side["obs_scales"] = scales
    Path(f"{saved}.json").write_text(json.dumps(side))
    with pytest.raises(ValueError, match=rf"good\.pt\.json: {message} .* must be finite numbers > 0"):
        spec("sb3", path=str(saved))


def test_a_sidecar_that_names_an_algorithm_of_another_action_space_is_refused_naming_both(saved):
    """Before: 'sac' for a discrete interface gave Stable-Baselines3's bare AssertionError."""
    side = json.loads(Path(f"{saved}.json").read_text())
    side["interface"]["action_space"], side["interface"]["setpoints_g_m3"] = "discrete", [1.2, 1.5]
    side["interface"]["setpoint_bounds_g_m3"] = None
    Path(f"{saved}.json").write_text(json.dumps(side))
    with pytest.raises(ValueError, match=r"algo 'sac' acts on a box action space, but its interface's is 'discrete'"):
        spec("sb3", path=str(saved))


def test_a_file_that_no_longer_matches_its_sidecar_is_refused_before_any_work(saved):
    data = bytearray(saved.read_bytes())
    data[-10] ^= 1
    saved.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="not the .* its sidecar records: the file was replaced or edited"):
        spec("sb3", path=str(saved))


@pytest.mark.parametrize("damage, message", [
    (lambda p: p.write_bytes(p.read_bytes()[:300]), "is not a readable policy file"),
    (lambda p: p.write_bytes(b"not a policy"), "is not a readable policy file"),
])
def test_a_truncated_or_foreign_policy_file_is_one_line_naming_it(saved, damage, message):
    damage(saved)
    _sidecar_for(saved, saved)
    with pytest.raises(ValueError, match=message) as err:
        make("sb3", path=str(saved))
    assert str(saved) in str(err.value) and "\n" not in str(err.value)


def test_weights_of_another_algorithm_than_the_sidecar_says_are_named(tmp_path):
    sac = DeepRLAgent(DeepRLSettings(algo="sac")).save(tmp_path / "sac.pt")
    dqn = DeepRLAgent(DeepRLSettings(algo="dqn")).save(tmp_path / "dqn.pt")
    side = json.loads(Path(f"{dqn}.json").read_text())
    side["sha256"] = hashlib.sha256(sac.read_bytes()).hexdigest()
    Path(f"{sac}.json").write_text(json.dumps(side))          # a DQN sidecar beside SAC weights
    with pytest.raises(ValueError, match=r"its weights do not fit a DQN policy"):
        make("sb3", path=str(sac))
    side["algo"] = "ppo"
    Path(f"{sac}.json").write_text(json.dumps(side))          # a sidecar naming PPO
    with pytest.raises(ValueError, match=r"its weights do not fit a PPO policy"):
        make("sb3", path=str(sac))


def test_the_sidecar_is_in_the_key_and_an_edited_one_is_refused_for_old_settings(saved):
    first = spec("sb3", path=str(saved))
    side = json.loads(Path(f"{saved}.json").read_text())
    side["obs_scales"] = [5.0, 2.0]
    Path(f"{saved}.json").write_text(json.dumps(side))
    second = spec("sb3", path=str(saved))
    assert first != second and dict(first.kwargs)["sidecar_sha256"] != dict(second.kwargs)["sidecar_sha256"]
    with pytest.raises(ValueError, match="changed since these settings were made"):
        first.build()


def test_the_same_weights_are_the_same_bytes(tmp_path):
    """So a trained policy saved twice gives one key (an SB3 zip holds timestamps and pickles)."""
    agent = DeepRLAgent(DeepRLSettings(algo="td3"))
    a, b = agent.save(tmp_path / "a.pt"), agent.save(tmp_path / "b.pt")
    assert a.read_bytes() == b.read_bytes()
    assert set(read_weights(a)) == set(agent.model.policy.state_dict())


def test_read_weights_reads_a_bytes_object_only_through_torch_s_weights_only_loader(saved, monkeypatch):
    """The loader is torch's restricted one: a torch.load without weights_only is a failure here."""
    import torch
    calls = []
    real = torch.load

    def spy(f, *args, **kwargs):
        calls.append(kwargs.get("weights_only"))
        return real(f, *args, **kwargs)

    monkeypatch.setattr(torch, "load", spy)
    read_weights(saved)
    assert calls == [True]
    assert SB3PolicySettings(path=str(saved)).sha256 == hashlib.sha256(saved.read_bytes()).hexdigest()


# ----------------------------------------------------------------------------- stored runs verified

def _stored_run(tmp_path):
    from controllers.registry import spec as cspec
    from experiments.core.runs import RunSettings, SteadyStart, execute
    from experiments.core.store import Store
    from plant.bsm1.simulator import PlantSetup
    from plant.inputs.scenarios import WeatherWeek
    store = Store(tmp_path / "store")
    rs = RunSettings(PlantSetup(), WeatherWeek("dry"), cspec("fixed", do_setpoint_g_m3=1.5), start=SteadyStart(1.5),
                     days=0.5, label="probe")
    path = store.save(rs, execute(rs))
    return store, rs, path


def _rewrite(path, edit):
    """The stored file with ``edit(result)`` applied, written back as an editor would (its meta unchanged)."""
    from plant.simulation.result import SimulationResult
    res = SimulationResult.load(path)
    edit(res)
    res.save(path)


def test_an_edited_stored_run_is_not_trusted_but_named_and_recomputed(tmp_path):
    """The defect: step costs multiplied by 1.1 and re-plotted gave a 9 % saving without a word."""
    store, rs, path = _stored_run(tmp_path)
    assert store.load(rs) is not None
    _rewrite(path, lambda r: r.steps.update({k: v * 1.1 for k, v in r.steps.items()}))
    with pytest.warns(RuntimeWarning, match=r"was edited or damaged after it was stored"):
        assert store.load(rs) is None


@pytest.mark.parametrize("edit", ["evaluation", "controller_state", "array_with_its_plain_hash", "settings_label"])
def test_any_stored_number_edited_is_refused_even_with_a_plain_hash_recomputed(tmp_path, edit):
    """The defect: meta['evaluation'] (EQI, OCI, the violations of the tables) and meta['controller_state'] were
    outside the hash, and a plain SHA-256 stored beside the data could be recomputed. Everything is now under
    the machine's keyed signature."""
    import hashlib
    store, rs, path = _stored_run(tmp_path)

    def change(r):
        if edit == "evaluation":
            r.meta["evaluation"] = {"EQI_kgPU_d": 5089.0}
        elif edit == "controller_state":
            r.meta["controller_state"] = {"q": [0.0, 1.0]}
        elif edit == "array_with_its_plain_hash":
            r.steps["energy_EUR"] = r.steps["energy_EUR"] * 0.9
            r.steps["cost_EUR"] = r.steps["energy_EUR"] + r.steps["sludge_EUR"] + r.steps["fines_EUR"]
            r.meta["content_sha256"] = r.content_sha256()
            r.meta[SIGNATURE] = hashlib.sha256(signed_content(r)).hexdigest()
        else:
            r.meta["label"] = "another"

    _rewrite(path, change)
    with pytest.warns(RuntimeWarning, match=r"do not give its signature"):
        assert store.load(rs) is None


def test_a_run_signed_under_another_machine_s_key_is_refused(tmp_path, monkeypatch):
    store, rs, path = _stored_run(tmp_path)
    monkeypatch.setenv(signing.KEY_ENV, str(tmp_path / "another.key"))
    with pytest.warns(RuntimeWarning, match=r"stored under another machine's key"):
        assert store.load(rs) is None


def test_a_step_cost_that_is_not_the_sum_of_its_terms_is_not_trusted(tmp_path):
    """Even with a content hash that matches (a bug that stored inconsistent numbers), the accounting
    identity cost = energy + sludge + fines is checked on loading."""
    store, rs, path = _stored_run(tmp_path)

    def edit(r):
        r.steps["cost_EUR"] = r.steps["cost_EUR"] * 1.1
        r.meta[SIGNATURE] = signing.mac_of(signed_content(r))

    _rewrite(path, edit)
    with pytest.warns(RuntimeWarning, match=r"step cost that is not the sum of its terms"):
        assert store.load(rs) is None


def test_an_edited_artifact_is_not_trusted(tmp_path):
    from experiments.core.store import Store
    store = Store(tmp_path)
    store.save_artifact({"what": 1}, {"total": 3.0}, {"curve": np.arange(4.0)})
    jpath, npath = store.artifact_paths({"what": 1})
    doc = json.loads(jpath.read_text())
    doc["data"]["total"] = 3.3
    jpath.write_text(json.dumps(doc))
    with pytest.warns(RuntimeWarning, match="was edited after it was stored"):
        assert store.load_artifact({"what": 1}) is None


# ----------------------------------------------------------------------------- prices: units and content

def _price_file(path, per_kWh: float = 0.0952, rows: int = 96 * 2):
    path.write_text("".join(f"{k / 96:.7f},{per_kWh}\n" for k in range(rows)))
    return path


def test_a_price_file_in_eur_per_kwh_read_as_eur_per_mwh_is_refused_naming_the_file(tmp_path):
    from plant.economics.tariff import PriceFileError, PriceSeries
    path = _price_file(tmp_path / "kwh.csv")
    with pytest.raises(PriceFileError, match=r"kwh\.csv \(read in EUR/MWh\) averages 9\.52e-05 EUR/kWh, not a "
                                             r"plausible electricity price.*Give unit='EUR/kWh'"):
        PriceSeries(str(path))
    assert PriceSeries(str(path), unit="EUR/kWh").price_at(0.5) == pytest.approx(0.0952)
    assert PriceSeries(str(path), check_unit=False).price_at(0.5) == pytest.approx(0.0952e-3)


def test_a_flat_price_in_eur_per_mwh_is_refused_with_the_likely_meaning():
    from plant.economics.cost import CostParameters
    with pytest.raises(ValueError, match=r"averages 95\.2 EUR/kWh.*did you mean 0\.0952 EUR/kWh"):
        CostParameters(price_energy_EUR_kWh=95.2)
    assert CostParameters(price_energy_EUR_kWh=0.0).price_energy_EUR_kWh == 0.0   # free energy is a study
    assert CostParameters(price_energy_EUR_kWh=95.2, check_price=False).price_energy_EUR_kWh == 95.2


def test_a_price_file_edited_after_its_settings_were_made_is_refused_where_it_is_read_again(tmp_path):
    """As a Dask worker receives it: the pickled settings read the file afresh, hashing its bytes."""
    from plant.economics import tariff
    path = _price_file(tmp_path / "p.csv", per_kWh=95.2)
    series = tariff.PriceSeries(str(path))
    _price_file(path, per_kWh=190.4)
    tariff._TABLES.clear()  # another process: no table read yet
    again = pickle.loads(pickle.dumps(series))
    with pytest.raises(tariff.PriceFileError, match=r"p\.csv: the file's content .* is not the one these settings "
                                                    r"were made with"):
        again.price_at(0.5)


# ----------------------------------------------------------------------------- the protocol's window, the replay

def test_a_run_is_evaluated_over_exactly_its_evaluation_window():
    """``evaluate_from_d``: the BSM1 evaluation of the stored run is that of the samples from that time to
    the end (computed here independently), not of the whole run: the scoreboard's days 7-14."""
    from experiments.core.runs import RunSettings, SteadyStart, execute
    from plant.bsm1.evaluation import evaluate
    from plant.bsm1.simulator import PlantSetup
    from plant.bsm1.steady_state import steady_state
    from plant.inputs.scenarios import WeatherWeek
    from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
    from plant.simulation.contract import FixedOperation
    from plant.simulation.loop import simulate
    rs = RunSettings(PlantSetup(), WeatherWeek("storm"), spec("fixed", do_setpoint_g_m3=2.0), start=SteadyStart(2.0),
                     days=1.0, evaluate_from_d=0.5, label="window")
    windowed = execute(rs).meta["evaluation"]
    whole = execute(dataclasses.replace(rs, evaluate_from_d=None)).meta["evaluation"]
    sim = rs.plant.simulator()
    inf = rs.scenario.influent()
    x0 = steady_state(sim, DEFAULT_CLOSED_LOOP, inf.data[:7 * 96].mean(axis=0))
    res = simulate(sim, FixedOperation(DEFAULT_CLOSED_LOOP), inf, x0, n_steps=96)
    own = evaluate(sim, res, res.t_d[0] + 0.5, res.t_d[-1])
    assert windowed["EQI_kgPU_d"] == pytest.approx(own["EQI_kgPU_d"], rel=1e-12)
    assert abs(windowed["EQI_kgPU_d"] - whole["EQI_kgPU_d"]) > 1e-3 * whole["EQI_kgPU_d"]


def test_the_scoreboard_evaluates_the_second_half_of_each_weather_run():
    from experiments.bsm1_scoreboard.settings import ScoreboardSettings, rows_named
    for days in (14.0, 2.0):
        sb = ScoreboardSettings(rows_named(("default",)), days=days)
        for rs in sb.runs().values():
            assert rs.days == days and rs.evaluate_from_d == days / 2


def test_a_replay_ends_at_an_operation_that_differs_from_the_taped_one_by_a_bit():
    """Bitwise: an operation 1e-12 away from the taped one is another operation, simulated, not replayed."""
    from plant.bsm1.simulator import Simulator
    from plant.bsm1.steady_state import steady_state
    from plant.inputs.weather import weather_influent
    from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
    from plant.simulation.contract import FixedOperation
    from plant.simulation.loop import Tape, simulate
    sim = Simulator()
    inf = weather_influent(1, seed=1).slice(0, 13)
    x0 = steady_state(sim, DEFAULT_CLOSED_LOOP, inf.data.mean(axis=0))
    tape = Tape.of(simulate(sim, FixedOperation(DEFAULT_CLOSED_LOOP), inf, x0), 12)
    same = simulate(sim, FixedOperation(DEFAULT_CLOSED_LOOP), inf, x0, tape=tape)
    near = DEFAULT_CLOSED_LOOP.with_do_setpoint(2.0 + 1e-12)
    other = simulate(sim, FixedOperation(near), inf, x0, tape=tape)
    assert same.meta["replayed_steps"] == 12 and other.meta["replayed_steps"] == 0


# ----------------------------------------------------------------------------- the deep agent's reward

def test_the_training_environment_s_reward_is_minus_the_interval_cost_over_its_scale():
    from experiments.rl_training.settings import TrainingSettings
    from experiments.rl_training.train import make_env
    ts = TrainingSettings(algo="sac", preset="daily", days=1, episode_days=1, n_envs=1, reward_scale_EUR=7.0)
    env = make_env(ts)()
    env.reset(seed=0)
    _, reward, _, _, info = env.step(env.action_space.sample())
    assert reward == pytest.approx(-info["cost_EUR"] / 7.0, rel=1e-12) and info["cost_EUR"] > 0
    env.close()
    centred = make_env(dataclasses.replace(ts, reward_offset_EUR=5.0))()   # centring: -(cost - offset) / scale
    centred.reset(seed=0)
    _, reward, _, _, info = centred.step(centred.action_space.sample())
    assert reward == pytest.approx(-(info["cost_EUR"] - 5.0) / 7.0, rel=1e-12)
    centred.close()


# ----------------------------------------------------------------------------- rows canonical, the ETA

def test_the_scoreboard_refuses_the_same_controller_twice_and_a_taken_name():
    from experiments.bsm1_scoreboard import cli
    base = ["--rows", "default", "--weathers", "dry", "--days", "1", "--plot-only"]
    for extra, message in (
            (["--controller", "a=fixed", "--set", "do_setpoint_g_m3=2.5", "--controller", "b=fixed", "--set",
              "do_setpoint_g_m3=2.50"], "rows 'a' and 'b' are the same controller with the same settings"),
            (["--controller", "default=fixed", "--set", "do_setpoint_g_m3=1.5"], "the name 'default' is taken")):
        args = cli.parser().parse_args(base + extra)
        with pytest.raises(ValueError, match=message):
            cli.build_settings(args)


def test_the_eta_counts_a_slow_run_at_its_own_pace():
    """Two runs of equal steps: the fast one done in 10 s, the slow one half-way after 50 s: 50 s remain,
    not the 10 s one rate for both would promise."""
    from experiments.core.progress import Progress
    clock = [0.0]
    bar = Progress(200.0, "eta", enabled=False, totals={0: 100.0, 1: 100.0}, workers=2, clock=lambda: clock[0])
    bar.report(0, 0.0)
    bar.report(1, 0.0)
    clock[0] = 10.0
    bar.report(0, 100.0)
    clock[0] = 50.0
    bar.report(1, 50.0)
    assert bar.eta_s() == pytest.approx(50.0)


def test_a_single_job_bar_shows_an_eta_from_its_start_and_an_unknown_job_is_refused():
    """The trainings and searches report one job (None) in coarse steps (a trial's end): its pace counts
    from the bar's start, so the ETA shows after the first report; a job the bar does not have (the
    trainings reported job 0 to a bar of one job None, and it showed 'ETA ?' throughout) is refused."""
    from experiments.core.progress import Progress
    clock = [100.0]
    bar = Progress(20.0, "trials", enabled=False, clock=lambda: clock[0])
    clock[0] = 160.0
    bar.report(None, 1.0)
    assert bar.eta_s() == pytest.approx(19 * 60.0)
    clock[0] = 280.0
    bar.report(None, 3.0)
    assert bar.eta_s() == pytest.approx(17 * 60.0)
    with pytest.raises(KeyError, match="job 0 is not one of its jobs"):
        bar.report(0, 4.0)


def _simulated_pool(durations_s: list, workers: int, steps=None, report_every_s: float = 2.0):
    """A pool of ``workers`` taking jobs in order, job k taking ``durations_s[k]`` for its ``steps[k]``
    weighted steps (default 100 each); returns (the makespan [s], [(time, fraction done, the ETA the bar
    showed) after every round of reports])."""
    from experiments.core.progress import Progress
    clock = [0.0]
    steps = [100.0] * len(durations_s) if steps is None else list(steps)
    totals = dict(enumerate(steps))
    bar = Progress(sum(steps), "eta", enabled=False, totals=totals, workers=workers, clock=lambda: clock[0])
    free_at, running, queue, log = [0.0] * workers, {}, list(range(len(durations_s))), []
    t = 0.0
    while queue or running:
        for w in range(workers):  # a free worker takes the next job
            if w not in running and queue and free_at[w] <= t:
                job = queue.pop(0)
                running[w] = (job, t)
                clock[0] = t
                bar.report(job, 0.0)
        t += report_every_s
        for w, (job, t0) in list(running.items()):
            clock[0] = min(t, t0 + durations_s[job])
            bar.report(job, steps[job] * min(1.0, (clock[0] - t0) / durations_s[job]))
            if t >= t0 + durations_s[job]:
                free_at[w] = t0 + durations_s[job]
                del running[w]
        clock[0] = t
        done = sum(bar.done.values()) / sum(steps)
        log.append((t, done, bar.eta_s()))
    return max(free_at), log


@pytest.mark.parametrize("layout", ["main_job", "weighted", "two_speeds"])
def test_the_eta_is_within_25_percent_of_the_end_from_20_percent_done(layout):
    """The main job showed ETA 1:14:20 at 60 % after 8:46 and ended at 14:17: a finished run's rate kept
    falling after it ended and the slowest rate was applied to every run not started. A pool of 2 workers on
    a fake clock: the main job's 45 runs as the study submits them (seed by seed, the operator's first: the
    ITPI runs replay its instruction), six learning agents 40 % slower than the three fixed policies; runs
    of unequal length at one weighted pace (an NMPC step weighs hundreds of plant steps); fast and slow runs
    alternating. From 20 % done the end the ETA promises is within 25 % of the true end; where the runs'
    weighted pace tells their length (the first two) the time left is too, until its last tenth (when the
    next run's own pace is not known yet, a few seconds decide it)."""
    if layout == "main_job":
        arms = [50.0] + [70.0] * 6 + [50.0] * 2               # operator, six ITPI agents, two fixed set-points
        durations = [50.0] * 5 + [d for _ in range(5) for d in arms[1:]]
        steps = None
    elif layout == "weighted":
        durations = [30.0, 120.0, 60.0, 240.0] * 6
        steps = [d * 10.0 for d in durations]
    else:
        durations, steps = [40.0, 100.0] * 12, None
    end, log = _simulated_pool(durations, workers=2, steps=steps)
    checked = [(t, eta) for t, done, eta in log if done >= 0.2]
    assert len(checked) > 100
    for t, eta in checked:
        assert abs(t + eta - end) <= 0.25 * end, (t, eta, end)
        if layout != "two_speeds" and end - t > 0.1 * end:
            assert abs(eta - (end - t)) <= 0.25 * (end - t), (t, eta, end)


def _key_in_a_fresh_process(args):
    path, start = args
    import os
    import time

    from experiments.core import signing
    os.environ[signing.KEY_ENV] = path
    while time.time() < start:  # every process asks at the same moment
        pass
    try:
        return signing.mac_of(b"x")
    except Exception as exc:  # noqa: BLE001 -- what a race makes a process raise is the finding
        return f"error: {type(exc).__name__}: {exc}"


def test_processes_that_make_the_signing_key_at_once_all_read_the_same_whole_key(tmp_path):
    """Before: one process read the key file before another had written it (114 failures in 200 races).
    The key is now linked into place whole: in 10 races of 8 processes each, every process gets the same
    key."""
    import multiprocessing
    import time
    ctx = multiprocessing.get_context("fork")
    with ctx.Pool(8) as pool:
        for race in range(10):
            path = str(tmp_path / f"race{race}" / "signing.key")
            start = time.time() + 0.2
            macs = pool.map(_key_in_a_fresh_process, [(path, start)] * 8)
            assert len(set(macs)) == 1 and not macs[0].startswith("error"), macs


def test_a_user_controller_is_keyed_by_every_module_of_the_user_s_it_imports(tmp_path, monkeypatch):
    """Before: only the file defining the class was hashed, so a set-point kept in a second module of the
    user's came back from the store unchanged after that module changed."""
    pkg = tmp_path / "userpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "setpoints.py").write_text("SETPOINT_G_M3 = 1.5\n")
    (pkg / "ctrl.py").write_text(
        "from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP\n"
        "from .setpoints import SETPOINT_G_M3\n\n\n"
        "class Fixed:\n"
        "    name = 'user fixed'\n\n"
        "    def reset(self, *, seed=None):\n"
        "        pass\n\n"
        "    def act(self, obs):\n"
        "        return DEFAULT_CLOSED_LOOP.with_do_setpoint(SETPOINT_G_M3), {}\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    from experiments.core.store import settings_key
    first = spec("userpkg.ctrl:Fixed")
    (pkg / "setpoints.py").write_text("SETPOINT_G_M3 = 2.5\n")           # the second module changes
    second = spec("userpkg.ctrl:Fixed")
    assert first.code != second.code and settings_key(first) != settings_key(second)
    (pkg / "setpoints.py").write_text('"""The set-point."""\nSETPOINT_G_M3 = 2.5  # a comment\n')
    assert spec("userpkg.ctrl:Fixed").code == second.code                # a docstring or comment: the same code


def test_a_price_file_whose_time_column_is_in_hours_is_refused_naming_the_likely_unit(tmp_path):
    """Before: times 0, 1, 2, ... (hours) were read as a daily grid, a year of hourly prices as 8760 days."""
    from plant.economics.tariff import PriceFileError, PriceSeries
    path = tmp_path / "hours.csv"
    path.write_text("".join(f"{h},{80 + h % 24}\n" for h in range(72)))
    with pytest.raises(PriceFileError, match=r"hours\.csv:2: time step 1 d: the prices must change within a day .* "
                                             r"look like hours: give the time column in days \(hours / 24\)"):
        PriceSeries(str(path))
    path.write_text("".join(f"{h / 24:.9f},{80 + h % 24}\n" for h in range(72)))
    assert PriceSeries(str(path)).price_at(1.5 / 24) == pytest.approx(0.081)


def test_an_influent_of_an_implausible_flow_is_refused_naming_it_not_as_a_missing_steady_state():
    """Before: Q = 1e12 m3/d failed as "steady state not found" without naming the input."""
    from plant.bsm1.simulator import PlantSetup
    from plant.bsm1.steady_state import steady_state
    from plant.inputs.influent import OFFICIAL_DATA_DIR, read_influent
    from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
    row = read_influent(OFFICIAL_DATA_DIR / "constinfluent.ascii").data[0].copy()
    row[-1] = 1e12
    with pytest.raises(ValueError, match=r"the influent: Q = 1e\+12 m3/d is not a plausible influent .*a unit error"):
        steady_state(PlantSetup().simulator(), DEFAULT_CLOSED_LOOP, row)
