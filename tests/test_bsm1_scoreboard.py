"""The BSM1 scoreboard: the default row reproduces the published noisy case (official noise) and a
user controller, a failing row and bad names behave as the study promises; its outputs carry every
field with units and the PDF shows the tables.

The scaled-down scoreboard (``days`` 0.5, two weathers) is made once per module; the published-case
check runs the real protocol (14 d dry + 14 d weather, about 70 s for one weather on this machine;
the three weathers are a slow test)."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from controllers.registry import spec
from experiments.bsm1_scoreboard import cli
from experiments.bsm1_scoreboard.analysis import collect, pareto, published
from experiments.bsm1_scoreboard.report import plot
from experiments.bsm1_scoreboard.run import run
from experiments.bsm1_scoreboard.settings import scoreboard_settings, user_row
from experiments.core.runs import RunSettings
from experiments.core.store import Store, to_jsonable

EXAMPLE = "experiments.bsm1_scoreboard.example:AmmoniumStepDO"


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """A scaled-down scoreboard: the default row, the README's example controller by import path and
    a controller that fails after 0.3 d, over 0.5-d dry and weather runs in dry and rain weather."""
    root = tmp_path_factory.mktemp("scoreboard")
    extra = (user_row("example", spec(EXAMPLE, high_g_m3=2.5)), user_row("failing", spec("tests.failing:FailsLater",
                                                                                          after_d=0.3)))
    settings = scoreboard_settings(("default",), extra=extra, weathers=("dry", "rain"), days=0.5)
    store = Store(root / "store")
    failures = run(settings, store, workers=1, progress=False)
    outputs = plot(settings, store, root / "out", command="test")
    return settings, store, failures, outputs


def test_a_user_controller_by_import_path_is_a_row_of_every_weather(small):
    settings, store, _, outputs = small
    data = json.loads(outputs["json"].read_text())
    for w in ("dry", "rain"):
        row = data["weathers"][w]["rows"]["example"]
        assert row["status"] == "ok" and row["controller"].startswith(EXAMPLE)
        res = store.load(settings.weather_run(settings.row("example"), w))
        assert row["values"]["EQI_kgPU_d"] == res.meta["evaluation"]["EQI_kgPU_d"]
        # its DO set-point is the controller's: only its two levels
        assert set(np.round(res.trace("DO5_setpoint_g_m3"), 9)) <= {1.5, 2.5}
    assert "example" in outputs["docs_table"].read_text()


def test_a_failing_row_is_listed_with_its_time_and_message_and_the_other_rows_complete(small, pdf_text):
    _, _, failures, outputs = small
    assert set(failures) == {"failing/dry/0", "failing/rain/0"}
    data = json.loads(outputs["json"].read_text())
    for w in ("dry", "rain"):
        row = data["weathers"][w]["rows"]["failing"]
        assert row["status"] == "failed" and "deliberate failure in a controller" in row["message"]
        assert row["failed_at_t_d"] == pytest.approx(29 / 96, abs=1e-6)  # the first decision after 0.3 d
        assert {data["weathers"][w]["rows"][n]["status"] for n in ("default", "example")} == {"ok"}
    text = pdf_text(outputs["report"])
    assert "failing in dry: failed at t = 0.302 d: the dry run failed" in text
    assert "deliberate failure in a controller" in text


def test_a_rerun_retries_only_the_failed_row(small):
    settings, store, _, _ = small
    before = {rs: store.path(rs).stat().st_mtime_ns for rs in settings.runs().values() if store.has(rs)}
    failures = run(settings, store, workers=1, progress=False)
    assert set(failures) == {"failing/dry/0", "failing/rain/0"}
    assert {rs: store.path(rs).stat().st_mtime_ns for rs in before} == before


def test_the_csv_and_json_have_every_field_with_its_unit_and_the_settings_hash_of_each_row(small):
    settings, store, _, outputs = small
    data = json.loads(outputs["json"].read_text())
    units = data["fields"]
    assert all(isinstance(u, str) and u for u in units.values())
    assert {"EQI_kgPU_d", "OCI", "AE_kWh_d", "PE_kWh_d", "ME_kWh_d", "SP_kgSS_d", "p95_S_NH_gN_m3",
            "p95_N_tot_gN_m3", "p95_TSS_gSS_m3", "cost_consistent_EUR_d", "cost_authors_fines_div10_EUR_d",
            "violation_S_NH_percent_of_time", "violation_BOD5_events"} <= set(units)
    from experiments.core.store import settings_key
    for w, node in data["weathers"].items():
        for name, row in node["rows"].items():
            assert row["settings_key"] == settings_key(settings.weather_run(settings.row(name), w))
            if row["status"] == "ok":
                assert set(row["values"]) == set(units)
    with open(outputs["csv"]) as f:
        lines = list(csv.reader(f))
    header = lines[0]
    for k, u in units.items():
        assert f"{k} [{u}]" in header
    body = [dict(zip(header, r, strict=True)) for r in lines[1:]]
    ok = [r for r in body if r["status"] == "ok"]
    assert len(ok) == 4 and all(r["EQI_kgPU_d [kg PU/d]"] for r in ok)
    ex = next(r for r in ok if r["row"] == "example" and r["weather"] == "rain")
    assert float(ex["EQI_kgPU_d [kg PU/d]"]) == data["weathers"]["rain"]["rows"]["example"]["values"]["EQI_kgPU_d"]


def test_the_consistent_cost_form_reported_is_the_runs_own_cost(small):
    """The cost forms are charged beside the run's cost: the consistent one is that cost, step by step."""
    settings, store, _, outputs = small
    res = store.load(settings.weather_run(settings.row("default"), "dry"))
    i = settings.cost_forms.index("consistent")
    np.testing.assert_array_equal(res.steps[f"{i}.cost_EUR"], res.steps["cost_EUR"])
    data = json.loads(outputs["json"].read_text())
    half = len(res.steps["cost_EUR"]) // 2
    want = float(np.sum(res.steps["cost_EUR"][half:]) / 0.25)
    assert data["weathers"]["dry"]["rows"]["default"]["values"]["cost_consistent_EUR_d"] == pytest.approx(want,
                                                                                                          rel=1e-12)


def test_the_pdf_pages_show_the_tables_and_the_setup(small, pdf_text):
    _, _, _, outputs = small
    data = json.loads(outputs["json"].read_text())
    text = pdf_text(outputs["report"])
    for needle in ("BSM1 scoreboard: set-up", "the official BSM1 noise file", "dry weather: indices and cost",
                   "rain weather: effluent violations and 95th percentiles", "Scaled down: dry and weather runs of "
                   "0.5 d", "example", "Pareto"):
        assert needle in text, needle
    eqi = data["weathers"]["rain"]["rows"]["example"]["values"]["EQI_kgPU_d"]
    assert f"{eqi:.1f}" in text
    rows = data["weathers"]["rain"]["rows"]
    change = rows["example"]["change_vs_default_percent"]["OCI"]
    assert change == pytest.approx(100 * (rows["example"]["values"]["OCI"] / rows["default"]["values"]["OCI"] - 1),
                                   rel=1e-12)
    assert f"{change:+.1f}%" in text


def test_unknown_rows_weathers_sensor_sets_and_cost_forms_list_the_valid_names(capsys):
    for argv, want in ((["--rows", "default,nope"], "unknown row(s) ['nope']; expected some of open_loop, default"),
                       (["--weathers", "dry,snow"], "unknown weather(s) ['snow']; expected some of dry, rain, storm"),
                       (["--sensors", "perfect"], "unknown sensor set 'perfect'; expected one of bsm1_official, "
                                                  "ideal, bsm1"),
                       (["--cost-forms", "cheap"], "unknown cost form(s) ['cheap']; expected some of consistent"),
                       (["--controller", "nomod:X"], "--controller nomod:X: controller 'nomod:X': cannot import")):
        with pytest.raises(SystemExit) as exc:
            cli.main(["--rows", "default", *argv] if argv[0] != "--rows" else argv)
        assert exc.value.code == 2
        assert want in capsys.readouterr().err


def test_the_pareto_front_is_the_rows_no_other_row_beats_on_both():
    pts = {"a": (1.0, 5.0), "b": (2.0, 2.0), "c": (3.0, 3.0), "d": (2.0, 2.0), "e": (1.0, 6.0)}
    assert pareto(pts) == {"a", "b", "d"}


def test_the_new_run_settings_leave_the_keys_of_existing_runs_unchanged():
    rs = RunSettings(None, None, spec("fixed"))
    j = to_jsonable(rs)
    assert "evaluate_from_d" not in j and "extra_costs" not in j
    assert "evaluate_from_d" in to_jsonable(RunSettings(None, None, spec("fixed"), evaluate_from_d=7.0))


def test_the_nmpc_s_estimator_starts_at_the_protocol_s_start_and_runs_on_from_the_dry_run_into_each_weather():
    from experiments.core.runs import FromRun
    settings = scoreboard_settings(("default", "nmpc_oracle", "nmpc_ekf"))
    ekf, oracle = settings.row("nmpc_ekf"), settings.row("nmpc_oracle")
    assert ekf.estimates and not oracle.estimates and not settings.row("default").estimates
    dry = settings.dry_run(ekf)
    assert dry.estimator_start == dry.start and dry.trained_by is None
    rain = settings.weather_run(ekf, "rain")
    assert rain.start == FromRun(dry) and rain.trained_by == dry  # the filter's state at the dry run's end
    for rs in (settings.dry_run(oracle), settings.weather_run(oracle, "rain")):
        assert rs.estimator_start is None and rs.trained_by is None
    assert any("carry it on from the dry run" in d for d in settings.departures())


def test_the_targets_page_gives_each_verdict_from_the_stored_runs(small, pdf_text):
    settings, store, _, outputs = small
    data = json.loads(outputs["json"].read_text())
    by = {t["target"].split(" ")[1]: t for t in data["targets"]}
    assert by["BSM1"]["met"] is None  # scaled down: no published case to hold it against
    cpu = by["whole"]
    runs = [settings.dry_run(r) for r in settings.rows] + list(settings.runs().values())
    total_min = sum(g.meta["cpu_s"] for g in (store.load(rs) for rs in runs) if g is not None) / 60
    assert cpu["met"] is True and cpu["measured"].startswith(f"{total_min:.1f} min of CPU")
    assert "BSM1 scoreboard: targets" in pdf_text(outputs["report"])
    assert "Targets:" in outputs["docs_table"].read_text()


def test_the_estimating_nmpc_meets_its_target_only_if_it_beats_the_default_on_eqi_and_oci_in_every_weather(tmp_path):
    from experiments.bsm1_scoreboard.analysis import targets
    settings = scoreboard_settings(("default", "nmpc_ekf"))

    def data(nmpc_storm_oci):
        rows = {}
        for w in settings.weathers:
            oci = nmpc_storm_oci if w == "storm" else 15000.0
            rows[w] = {"rows": {"default": {"status": "ok", "values": {"EQI_kgPU_d": 7000.0, "OCI": 16000.0}},
                                "nmpc_ekf": {"status": "ok", "values": {"EQI_kgPU_d": 6500.0, "OCI": oci}}},
                       "published_default": None}
        return {"weathers": rows}

    def verdict(d):
        return next(t for t in targets(settings, d, Store(tmp_path)) if t["target"].startswith("NMPC"))
    assert verdict(data(15900.0))["met"] is True
    missed = verdict(data(16080.0))
    assert missed["met"] is False and "storm: EQI 6500 against 7000 kg PU/d (-7.14 %), OCI 16080 against 16000 " \
                                      "(+0.50 %), missed" in missed["measured"]


def test_a_verdict_names_the_weathers_it_saw_and_says_not_measured_for_the_others(tmp_path):
    """Before: "met ... in every weather" after --weathers dry alone."""
    from experiments.bsm1_scoreboard.analysis import targets
    settings = scoreboard_settings(("default", "nmpc_ekf"), weathers=("dry",))
    d = {"weathers": {"dry": {"rows": {"default": {"status": "ok", "values": {"EQI_kgPU_d": 7000.0, "OCI": 16000.0}},
                                       "nmpc_ekf": {"status": "ok", "values": {"EQI_kgPU_d": 6500.0, "OCI": 15000.0}}},
                              "published_default": None}}}
    verdict = next(t for t in targets(settings, d, Store(tmp_path)) if t["target"].startswith("NMPC"))
    assert verdict["target"].endswith("beats the default on both EQI and OCI in dry weather (rain, storm not measured)")
    assert "every weather" not in verdict["target"]


def _published_check(weathers, sensors, tmp_path):
    settings = scoreboard_settings(("default",), weathers=weathers, sensors=sensors)
    store = Store(tmp_path / "store")
    assert run(settings, store, workers=1, progress=False) == {}
    data = collect(settings, store)
    out = {}
    for w in weathers:
        ours = data["weathers"][w]["rows"]["default"]["values"]
        pub = published(w, sensors)
        assert data["weathers"][w]["published_default"] == pub
        out[w] = {m: abs(ours[m] / pub[m] - 1) for m in ("EQI_kgPU_d", "OCI")}
    return out


@pytest.mark.slow
def test_the_default_row_reproduces_the_published_noisy_case_with_the_official_noise_in_the_storm(tmp_path):
    """EQI and OCI of the BSM1 default with the official noise within 1e-3 of the published
    ``default_with_sensor_noise`` (measured: 7.2e-5 and 4.6e-5). The storm, since its events lie in the
    evaluated days 7-14 (the dry file's two weeks are alike: a wrong window would pass in dry weather)."""
    from tests.compiled_plant import jit_compiled
    with jit_compiled():  # two 14-day runs with the official noise: the compile pays
        rel = _published_check(("storm",), "bsm1_official", tmp_path)
    assert max(rel["storm"].values()) < 1e-3, rel


@pytest.mark.slow
def test_the_default_row_reproduces_the_published_noisy_case_with_the_official_noise_in_every_weather(tmp_path):
    rel = _published_check(("dry", "rain", "storm"), "bsm1_official", tmp_path)
    assert max(max(r.values()) for r in rel.values()) < 1e-3, rel


@pytest.mark.slow
def test_the_default_row_reproduces_the_published_ideal_case_with_ideal_sensors_in_every_weather(tmp_path):
    rel = _published_check(("dry", "rain", "storm"), "ideal", tmp_path)
    assert max(max(r.values()) for r in rel.values()) < 1e-3, rel


def test_a_run_held_by_another_store_is_borrowed_and_checked_like_any_stored_run(small, tmp_path):
    """The ITPI training of the main job's store is copied, not made again (here: a dry run)."""
    from experiments.bsm1_scoreboard.run import borrow
    settings, store, _, _ = small
    rs = settings.dry_run(settings.row("default"))
    mine = Store(tmp_path / "mine")
    assert borrow(mine, rs, source=store.root) and mine.has(rs)
    np.testing.assert_array_equal(mine.load(rs).final_state, store.load(rs).final_state)
    assert not borrow(mine, rs, source=store.root)  # held already
    other = settings.dry_run(settings.row("example"))
    assert not borrow(Store(tmp_path / "empty"), other, source=tmp_path / "nowhere")


def test_seeded_noise_gives_the_mean_and_the_spread_over_the_realisations(tmp_path):
    settings = scoreboard_settings(("default",), weathers=("rain",), sensors="bsm1", noise_seeds=2, days=0.25)
    store = Store(tmp_path / "store")
    assert run(settings, store, workers=1, progress=False) == {}
    row = collect(settings, store)["weathers"]["rain"]["rows"]["default"]
    each = [store.load(settings.weather_run(settings.row("default"), "rain", s)).meta["evaluation"]["EQI_kgPU_d"]
            for s in (0, 1)]
    assert each[0] != each[1]  # two realisations of the noise
    assert row["values"]["EQI_kgPU_d"] == pytest.approx(np.mean(each), rel=1e-12)
    assert row["values"]["EQI_kgPU_d__sd"] == pytest.approx(np.std(each, ddof=1), rel=1e-9)
    # the weather file follows the dry one in time, in one seeded sequence
    assert settings.weather_run(settings.row("default"), "rain", 1).scenario.start_d == 0.25


def test_the_one_command_of_the_readme_adds_a_users_row(tmp_path, capsys):
    out = tmp_path / "out"
    outputs = cli.main(["--rows", "default", "--controller", EXAMPLE, "--set", "high_g_m3=3", "--weathers", "dry",
                        "--days", "0.25", "--store", str(tmp_path / "store"), "--out", str(out), "--workers", "1",
                        "--no-progress"])
    data = json.loads(outputs["json"].read_text())
    row = data["weathers"]["dry"]["rows"]["AmmoniumStepDO"]
    assert row["status"] == "ok" and row["controller"] == f"{EXAMPLE}(high_g_m3=3)"
    assert "AmmoniumStepDO" in outputs["docs_table"].read_text()
    assert "report:" in capsys.readouterr().out


def test_a_tank5_row_s_plant_is_the_one_it_always_had_and_the_rows_on_every_handle_instrument_tanks_3_to_5():
    from experiments.bsm1_scoreboard.settings import rows_named
    from experiments.setups.presets import STUDY_SOLVER
    from plant.bsm1.simulator import PlantSetup
    settings = scoreboard_settings(("default", "default_3", "operator_3"), weathers=("dry",), days=0.5)
    one, three, op3 = rows_named(("default", "default_3", "operator_3"))
    inst = settings.instrumentation
    assert to_jsonable(settings.plant(one)) == to_jsonable(PlantSetup(instrumentation=inst, solver=STUDY_SOLVER))
    for row in (three, op3):
        plant = settings.plant(row)
        do = [s for s in plant.instrumentation.sensors if s.signal.endswith(".S_O")]
        assert sorted(s.signal for s in do) == ["tank3.S_O", "tank4.S_O", "tank5.S_O"]
        assert {(s.sensor_class, s.range_min, s.range_max) for s in do} == {
            (inst.sensor("tank5.S_O").sensor_class, inst.sensor("tank5.S_O").range_min,
             inst.sensor("tank5.S_O").range_max)}
        assert plant.instrumentation.kla_actuator_tanks == (3, 4, 5)
    assert three.controller.build().operation.DO_setpoints_g_m3 == (2.0, 2.0, 2.0)
    assert three.controller.build().handles == ("DO3", "DO4")  # where it departs from the BSM1 default
    assert one.controller.build().operation.DO_setpoints_g_m3 == (None, None, 2.0)


def test_the_abac_rows_on_tanks_3_to_5_need_their_own_tuned_cascade():
    from experiments.bsm1_scoreboard.settings import ScoreboardSettings, rows_named
    with pytest.raises(ValueError, match="cascade_3=tune_abac"):
        ScoreboardSettings(rows_named(("abac_3",)), ("dry",), "bsm1_official", 1, ("consistent",), None, 0.5)


def test_what_the_other_handles_are_worth_is_each_every_handle_row_against_its_tank5_row():
    from experiments.bsm1_scoreboard.analysis import handles_worth

    def row(ae, viol, status="ok"):
        return {"status": status, "label": f"AE {ae}", "values": {
            "AE_kWh_d": ae, "PE_kWh_d": 300.0, "EQI_kgPU_d": 6000.0, "OCI": 16000.0,
            "violation_S_NH_percent_of_time": viol}}
    data = {"weathers": {"dry": {"rows": {"default": row(3700.0, 17.0), "default_3": row(3515.0, 20.5),
                                          "abac": row(3600.0, 10.0), "abac_3": row(3400.0, 9.0, "failed")}},
                         "rain": {"rows": {"default": row(3600.0, 20.0)}}}}
    worth = handles_worth(data)
    assert len(worth) == 1  # a failed every-handle row and a weather without the pair give nothing
    w = worth[0]
    assert (w["pair"], w["weather"]) == (["default", "default_3"], "dry")
    assert w["values"]["AE_kWh_d"] == pytest.approx((3700.0, 3515.0, -5.0))
    assert w["values"]["violation_S_NH_percent_of_time"] == pytest.approx((17.0, 20.5, 3.5))


def test_a_folder_of_trained_multi_handle_policies_adds_a_row_each_on_the_plant_of_its_handles(tmp_path, capsys):
    """``--policies DIR``: one row per exported policy, named by its file, on a plant whose DO loops of
    tanks 3-5 are instrumented (its sidecar's handles); the energy-violation figure is written."""
    pytest.importorskip("stable_baselines3")
    import shutil

    from experiments.rl_training.settings import MULTI_HANDLES, TrainingSettings
    from experiments.rl_training.train import POLICY, train
    ts = TrainingSettings(algo="td3", preset="scoreboard", handles=MULTI_HANDLES, observation="time_of_day",
                          days=1, episode_days=1, n_envs=1, checkpoint_every_d=1, learning_starts=24, batch_size=16,
                          reward="energy_violations", violation_weight_EUR_per_g_m3_d=100.0)
    folder = train(ts, tmp_path / "train", processes=False)
    policies = tmp_path / "policies"
    policies.mkdir()
    for suffix in ("", ".json"):
        shutil.copyfile(folder / f"{POLICY}{suffix}", policies / f"td3_w100{'.pt' if not suffix else '.pt.json'}")
    outputs = cli.main(["--rows", "default", "--policies", str(policies), "--weathers", "dry", "--days", "0.25",
                        "--store", str(tmp_path / "store"), "--out", str(tmp_path / "out"), "--workers", "1",
                        "--no-progress"])
    row = json.loads(outputs["json"].read_text())["weathers"]["dry"]["rows"]["td3_w100"]
    assert row["status"] == "ok"
    assert outputs["bsm1_scoreboard_energy_violations"]
    settings = cli.build_settings(cli.parser().parse_args(["--rows", "default", "--policies", str(policies)]))
    (r,) = [r for r in settings.rows if r.name == "td3_w100"]
    assert r.do_tanks == (3, 4, 5)
    empty = tmp_path / "empty"
    empty.mkdir()
    capsys.readouterr()
    with pytest.raises(SystemExit):
        cli.main(["--rows", "default", "--policies", str(empty), "--store", str(tmp_path / "s2")])
    assert f"--policies {empty}: no policy file (*.pt) there" in capsys.readouterr().err


def test_a_policy_row_is_labelled_from_its_sidecar_as_the_nmpc_rows_are(tmp_path):
    from experiments.bsm1_scoreboard.cli import policy_label
    f = tmp_path / "td3_long_file_name_trained_seed0.pt"
    Path(f"{f}.json").write_text(json.dumps({
        "algo": "td3", "obs_scales": [10.0, 2.0, 1.0, 1.0], "net_arch": [64, 64], "sha256": "0" * 64,
        "interface": {"handles": ["DO3", "DO4", "DO5", "Q_a"], "action_space": "box"},
        "trained": {"violation_weight_EUR_per_g_m3_d": 100.0, "seed": 2.0}}))
    assert policy_label(f) == "TD3 DO 3-5 + Q_a, w 100, seed 2"
    Path(f"{f}.json").write_text("not json")
    assert policy_label(f) == f.stem  # a sidecar that says nothing: the file's name
