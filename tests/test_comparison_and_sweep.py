"""Set-point sweep and controller comparison, scaled down: one scenario, a 1-day window, a few
controllers (one a user's, by import path), a short NMPC; store keys, report text, bad input."""
import dataclasses
import json
import shutil

import numpy as np
import pytest

from controllers.nmpc import ESTIMATED_SIGNALS, NMPCSettings
from controllers.registry import spec
from experiments.controller_comparison import (
    CONTROLLER_KEYS,
    DEFAULT_CONTROLLER_KEYS,
    SCENARIO_KEYS,
    ComparisonSettings,
    MissingRunError,
    PredictionCheck,
    Training,
    comparison_settings,
    load_results,
    missing_runs,
    plot,
    run,
)
from experiments.controller_comparison.analysis import estimator_rows, oracle_twin, summary_rows
from experiments.controller_comparison.cli import build_settings, main, parser
from experiments.controller_comparison.run import check_path, load_prediction_check
from experiments.controller_comparison.settings import STORE, default_out, scenario_windows, week
from experiments.core.paths import REPORTS
from experiments.core.store import Store
from experiments.setups import sweep as sw
from plant.economics.cost import COST_FORMS, CostParameters, Fine, fine_rate
from plant.inputs.influent import STEPS_PER_DAY
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP, Operation
from plant.instrumentation.sensors import BSM1, IDEAL
from plant.simulation.contract import Observation


class Toy:
    """A user's controller: a high DO set-point while NH4 in tank 5 is above a threshold, else a low one."""

    def __init__(self, high_g_m3: float = 2.5, low_g_m3: float = 1.0, nh4_g_m3: float = 3.0):
        self.high, self.low, self.nh4 = high_g_m3, low_g_m3, nh4_g_m3
        self.name = "toy"

    def reset(self, *, seed=None) -> None:
        pass

    def act(self, obs: Observation) -> tuple[Operation, dict]:
        sp = self.high if obs.measured("tank5.S_NH") > self.nh4 else self.low
        return DEFAULT_CLOSED_LOOP.with_do_setpoint(sp), {"DO_setpoint_g_m3": sp}


TOY = f"{__name__}:Toy"  # importable however pytest named this module (also in worker processes)
SMALL_NMPC = NMPCSettings(horizon_d=0.125, decision_d=1 / 24)  # a 3-h horizon, hourly decisions


def small_settings(nmpc: NMPCSettings = SMALL_NMPC, cost: CostParameters | None = None) -> ComparisonSettings:
    """The rain week's day 7-8: fixed, operator, ITPI (trained 3 d), NMPC perfect from the true state and
    from the EKF, and a user controller."""
    cost = cost or CostParameters()
    cs = comparison_settings(scenarios=("rain",), controllers=("fixed_2.0", "operator", "itpi", "nmpc_perfect",
                                                               "nmpc_perfect_ekf"),
                             extra=(("toy", spec(TOY, high_g_m3=2.2)),), nmpc=nmpc, cost=cost, days=1.0,
                             training=Training(spec("itpi", instruction_time_d=1.0), days=3))
    return dataclasses.replace(cs, sweep=sw.sweep_settings(None, ("rain",), setpoints=(1.0, 2.0), cost=cost),
                               prediction=PredictionCheck(week("rain"), (7.25,)))


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The scaled-down comparison, made once into a fresh store (a few seconds)."""
    cs = small_settings()
    store = Store(tmp_path_factory.mktemp("comparison") / "store")
    run(cs, store, workers=1, progress=False)
    return cs, store


# ----------------------------------------------------------------------------- cost and sweep

def test_smoothed_fine_equals_the_exact_one_away_from_the_limit():
    fine = Fine(da=4.0, b0=2.7, db=12.0, limit=4.0)
    c = np.array([1.0, 3.0, 5.0, 8.0])                # 10 widths or more from the limit
    assert fine_rate(c, 20000.0, fine, smooth_width=0.1) == pytest.approx(fine_rate(c, 20000.0, fine), rel=1e-4)
    values = fine_rate(np.linspace(3.5, 4.5, 101), 20000.0, fine, smooth_width=0.1)
    jump = fine.b0 * 20000.0 / 1000.0                 # the exact fine jumps by 54 EUR/d at the limit
    assert np.all(np.diff(values) > 0)                # increasing
    assert max(np.diff(values)) < 0.1 * jump          # spread over more than ten 0.01-g/m3 steps


def test_sweep_terms_add_up_and_missing_runs_name_the_command(small, tmp_path):
    cs, store = small
    data = sw.load(cs.sweep, store)
    assert data["eval_d"] == (7.0, 14.0) and data["forms"] == list(COST_FORMS)
    for row in data["results"]["rain"]:
        for form in sw.FORMS:
            r = row[form]
            assert r["total_EUR_d"] == pytest.approx(r["energy_EUR_d"] + r["sludge_EUR_d"] + r["fines_EUR_d"])
        div10, undivided = row["authors_fines_div10"], row["authors_fines_undivided"]
        assert div10["fines_EUR_d"] == pytest.approx(undivided["fines_EUR_d"] / 10)   # fines / 10 in that form
        assert div10["sludge_EUR_d"] < 1e-2 * row["consistent"]["sludge_EUR_d"]      # concentrations / 1000
    assert set(sw.optimal_setpoints("consistent", data)) == {"rain"}
    with pytest.raises(FileNotFoundError, match="python -m experiments.setpoint_sweep"):
        sw.load(cs.sweep, Store(tmp_path / "empty"))


def test_optimal_setpoints_reads_the_sweep():
    data = {"setpoints_g_m3": [1.0, 2.0], "forms": list(sw.FORMS), "results": {
        w: [{f: {"total_EUR_d": t} for f in sw.FORMS} for t in totals]
        for w, totals in (("dry", (5, 6)), ("rain", (7, 3)), ("storm", (2, 2)))}}
    assert sw.optimal_setpoints("consistent", data) == {"dry": 1.0, "rain": 2.0, "storm": 1.0}
    with pytest.raises(ValueError, match="cost form"):
        sw.optimal_setpoints("cheap", data)


# ----------------------------------------------------------------------------- settings and keys

def test_scenarios_are_windows_of_their_sources():
    scen = dict(scenario_windows())
    assert tuple(scen) == SCENARIO_KEYS
    for key in ("dry", "rain", "storm"):
        inf = scen[key].window().influent()
        assert (scen[key].t0_d, scen[key].t1_d) == (7.0, 14.0) and inf.t_d[0] == 7.0
        assert set(inf.weather) == {key}
    rnd = scen["random"]
    assert (rnd.t0_d, rnd.t1_d) == (400.0, 428.0) and rnd.source.days == 428 and rnd.source.seed == 0
    assert rnd.pre_controller.name == "operator" and rnd.pre_start.do_setpoint_g_m3 == 1.2
    cs = ComparisonSettings()
    assert cs.run_settings("rain", "operator").n_steps(scen["rain"].window().influent()) == 7 * STEPS_PER_DAY
    with pytest.raises(ValueError, match="unknown scenario"):
        scenario_windows(("snow",))


def test_official_weeks_are_other_store_entries(bsm1_data):
    builtin = comparison_settings(scenarios=("rain",), controllers=("operator",), sweep=False)
    official = comparison_settings(data=bsm1_data, scenarios=("rain",), controllers=("operator",), sweep=False)
    src = official.scenario("rain").source
    assert src.data_hash and src.influent().source.startswith("official")
    store = Store(bsm1_data.parent / "unused", check=False)
    for a, b in ((builtin.run_settings("rain", "operator"), official.run_settings("rain", "operator")),
                 (builtin.pre_run("rain"), official.pre_run("rain"))):
        assert store.path(a) != store.path(b)


def test_main_job_settings_are_the_issue_s():
    cs = ComparisonSettings()
    assert cs.controller_keys == DEFAULT_CONTROLLER_KEYS and cs.scenario_keys == SCENARIO_KEYS
    assert set(DEFAULT_CONTROLLER_KEYS) < set(CONTROLLER_KEYS)
    # measured signals by default: the BSM1 sensors, actuator and noise; only the oracle NMPCs see the state
    assert cs.plant.instrumentation == BSM1 and all(rs.plant == cs.plant for rs in cs.runs().values())
    ekf, oracle = cs.controller("nmpc_perfect_ekf"), cs.controller("nmpc_perfect")
    assert ekf.kwargs == dict(oracle.kwargs, state_source="ekf") and oracle.kwargs["state_source"] == "oracle"
    assert [cs.label(c) for c in ("nmpc_perfect", "nmpc_perfect_ekf")] == ["NMPC perfect (oracle)",
                                                                           "NMPC perfect (EKF)"]
    assert cs.controller("fixed_2.0") == spec("fixed", do_setpoint_g_m3=2.0)
    assert cs.controller("itpi") == spec("itpi", instruction_time_d=0.0, epsilon=0.0, learning=False)
    trained = cs.run_settings("rain", "itpi").trained_by
    assert trained.controller == spec("itpi", instruction_time_d=90.0)
    assert (trained.scenario.days, trained.scenario.seed, trained.start.do_setpoint_g_m3) == (365, 0, 1.2)
    assert [cs.controller(f"nmpc_{m}").kwargs["forecast"] for m in ("perfect", "diurnal", "persistence")] == \
        ["perfect", "diurnal", "persistence"]
    pre = cs.run_settings("storm", "nmpc_diurnal").start.run
    assert pre == cs.run_settings("storm", "operator").start.run          # one pre-run per scenario
    assert pre.days == 7.0 and pre.controller == spec("fixed", do_setpoint_g_m3=2.0)
    assert cs.run_settings("random", "itpi").start.run.days == 400.0
    assert default_out(cs, STORE) == REPORTS
    assert default_out(small_settings(), STORE) != REPORTS             # a scaled-down one never overwrites it


def test_keys_change_with_nmpc_settings_and_prices_only_where_they_act():
    a, b = small_settings(), small_settings(nmpc=dataclasses.replace(SMALL_NMPC, horizon_d=0.25))
    c = small_settings(cost=CostParameters(price_energy_EUR_kWh=0.2))
    ra, rb, rc = a.runs(), b.runs(), c.runs()
    for k in ra:
        assert (ra[k] == rb[k]) == (not k[1].startswith("nmpc"))      # the horizon: only the NMPCs' runs
        assert ra[k] != rc[k]                                        # a price: every evaluated run
        assert ra[k].start == rc[k].start                            # ... but not the start state
    assert a.training_run("itpi") != c.training_run("itpi")          # the agent's reward is the cost
    assert small_settings().runs() == ra                             # and back: the same keys


# ----------------------------------------------------------------------------- the scaled-down comparison

def test_runs_are_stored_and_found_again_only_for_the_same_settings(small):
    cs, store = small
    assert missing_runs(cs, store) == []
    results = load_results(cs, store)
    stamps = {k: store.path(rs).stat().st_mtime_ns for k, rs in cs.runs().items()}
    run(cs, store, workers=1, progress=False)                       # nothing to do: nothing rewritten
    assert stamps == {k: store.path(rs).stat().st_mtime_ns for k, rs in cs.runs().items()}
    other_nmpc = small_settings(nmpc=dataclasses.replace(SMALL_NMPC, horizon_d=0.25))
    assert missing_runs(other_nmpc, store) == [("rain", "nmpc_perfect"), ("rain", "nmpc_perfect_ekf")]
    assert load_prediction_check(other_nmpc, store) is None
    other_price = small_settings(cost=CostParameters(price_energy_EUR_kWh=0.2))
    assert set(missing_runs(other_price, store)) == set(cs.runs())
    assert missing_runs(small_settings(), store) == []              # changed back: found again
    assert load_prediction_check(small_settings(), store) is not None
    # every controller starts from the same state, the pre-run's end
    first = {k: r.trace("tank5.S_NH")[0] for k, r in results.items()}
    assert len(set(first.values())) == 1
    rows = {r["controller"]: r for r in summary_rows(cs, results)}
    assert all(r["days"] == 1.0 and r["cost_EUR_d"] > 0 for r in rows.values())
    assert rows["nmpc_perfect"]["decisions"] == 24                     # decision_d = 1 h
    assert rows["toy"]["mean_DO_setpoint_g_m3"] != rows["operator"]["mean_DO_setpoint_g_m3"]


def test_the_estimating_nmpc_is_paired_with_its_oracle_twin(small):
    """The EKF's NMPC differs from its oracle twin only in its state source; its estimates are compared
    with the true values at the same decision times. On the rain day the NH4 estimate of tank 5 is
    within its sensor's noise sd (0.5 g N/m3) in RMS (measured 0.36) and the effluent TSS within 1 g/m3
    (measured 0.41), and the plan from the estimate costs within 0.5 % of the oracle's (measured +0.05 %)."""
    cs, store = small
    results = load_results(cs, store)
    assert oracle_twin(cs, "nmpc_perfect_ekf") == "nmpc_perfect" and oracle_twin(cs, "nmpc_perfect") is None
    ekf_run = results[("rain", "nmpc_perfect_ekf")]
    assert not ekf_run.meta["oracle"] and results[("rain", "nmpc_perfect")].meta["oracle"]
    (row,) = estimator_rows(cs, results, summary_rows(cs, results))
    errs = row["estimation_errors_g_m3"]
    assert set(errs) == set(ESTIMATED_SIGNALS) and row["estimator_rejected"] == 0
    assert errs["tank5.S_NH"][1] < 0.5 and errs["settler.layer1.TSS"][1] < 1.0
    assert abs(row["cost_change_percent"]) < 0.5
    # the error is the estimate against the truth at the decision's own time: a one-step shift is worse
    est = ekf_run.infos["estimate.tank5.S_NH"]
    true = ekf_run.trace("tank5.S_NH")[:ekf_run.n_steps]
    ok = np.flatnonzero(np.isfinite(est))[1:]
    shifted = np.sqrt(np.mean((est[ok] - true[ok - 1]) ** 2))
    assert shifted > errs["tank5.S_NH"][1]
    assert row["median_decision_with_estimator_ms"] > row["median_solve_ms"]   # the filter's update is counted


def test_frozen_itpi_acts_on_the_trained_weights(small):
    cs, store = small
    trained = store.load(cs.training_run("itpi")).meta["controller_state"]
    res = store.load(cs.run_settings("rain", "itpi"))
    assert np.abs(trained["weights_EUR"]).max() > 0
    assert res.meta["controller_state"]["weights_EUR"] == trained["weights_EUR"]   # frozen: not learning


def test_report_says_what_ran(small, tmp_path, pdf_text):
    cs, store = small
    out = plot(cs, store, tmp_path / "out", command="the test's command")
    assert out["report"].exists() and all(p.exists() for p in out["setpoint_sweep"])
    assert json.loads(out["table"].read_text())[0]["scenario"] == "rain"
    flat = pdf_text(out["report"])
    assert "3 h horizon" in flat and "24 h" not in flat                # the NMPC horizon that ran
    assert "a decision every 60 min" in flat
    assert "0.1 EUR/kWh" in flat and "K = 25" in flat                  # prices and tunings that ran
    assert "1 d of instruction" in flat and "3 d: random weather" in flat
    assert f"{TOY}(high_g_m3=2.2)" in flat and "days 7-8 of BSM1 rain week" in flat
    assert "the test's command" in flat
    assert "class A (T90 1 min, 2 lags)" in flat and "with noise" in flat          # the sensors that ran
    assert "NMPC perfect (oracle)" in flat and "an oracle: no real controller has it" in flat
    assert "The NMPC with the true state (oracle) and with the EKF" in flat
    assert "innovation_bound_sd" not in flat and "beyond 8 sd of its prediction" in flat
    from experiments.controller_comparison.report import table_rows
    _, body = table_rows(summary_rows(cs, load_results(cs, store)))
    for row in body:                                                    # every table cell the analysis made
        assert " ".join(row[2:]) in flat, row
    # the same store under other settings: a clear error naming what is missing and how to make it
    with pytest.raises(MissingRunError, match=r"rain/nmpc_perfect.*make them with the command"):
        plot(small_settings(nmpc=dataclasses.replace(SMALL_NMPC, horizon_d=0.25)), store, tmp_path / "o2",
             command="the command")


def test_prediction_check_is_stored_under_its_settings(small):
    cs, store = small
    data = load_prediction_check(cs, store)
    assert check_path(cs, store).exists() and data["horizon_d"] == SMALL_NMPC.horizon_d
    (row,) = data["rows"]
    assert row["t_d"] == 7.25 and 0 <= row["rmse_S_NH_g_m3"] < 2 and abs(row["cost_rel_err"]) < 0.2


# ----------------------------------------------------------------------------- the command line

def test_cli_builds_the_settings_it_is_given():
    args = parser().parse_args(["--scenarios", "rain", "--controllers", "fixed_2.0,nmpc_diurnal", "--days", "1",
                                "--nmpc", "horizon_d=0.5", "decision_d=1/48", "--cost", "price_energy_EUR_kWh=0.2",
                                "fine_N_tot.limit=12", "--controller", TOY, "--set", "low_g_m3=0.8",
                                "--controller", "mine=fixed", "--set", '{"do_setpoint_g_m3": 1.5}'])
    cs = build_settings(args)
    assert cs.scenario_keys == ("rain",) and cs.controller_keys == ("fixed_2.0", "nmpc_diurnal", "Toy", "mine")
    s = cs.controller("nmpc_diurnal").settings_object()
    assert (s.horizon_d, s.decision_d, s.forecast) == (0.5, 1 / 48, "diurnal")
    assert cs.decision_every("nmpc_diurnal") == 2
    assert cs.cost.price_energy_EUR_kWh == 0.2 and cs.cost.fine_N_tot.limit == 12 and cs.cost.fine_N_tot.da == 2.7
    assert cs.controller("Toy").kwargs == {"low_g_m3": 0.8} and cs.label("mine") == "fixed DO 1.5"
    assert cs.scenario("rain").t1_d == 8.0
    assert cs.plant.instrumentation == BSM1                                    # measured signals by default
    ideal = build_settings(parser().parse_args(["--scenarios", "rain", "--sensors", "ideal", "--nmpc",
                                                "ekf.innovation_bound_sd=6"]))
    assert ideal.plant.instrumentation == IDEAL and ideal.runs() != ComparisonSettings().runs()
    assert ideal.controller("nmpc_perfect_ekf").settings_object().ekf.innovation_bound_sd == 6


@pytest.mark.parametrize("argv, message", [
    (["--data", "/nonexistent"], "--data: /nonexistent is not a folder"),
    (["--scenarios", "dry,snow"], "--scenarios: unknown scenario(s) ['snow']; expected some of dry,rain,storm,random"),
    (["--controllers", "pid"], "--controllers: unknown controller(s) ['pid']"),
    (["--nmpc", "horizn_d=1"], "--nmpc: unknown setting(s) ['horizn_d']; valid: decision_d"),
    (["--nmpc", "horizon_d=abc"], "--nmpc horizon_d: expected a number"),
    (["--nmpc", "decision_d=1/100"], "whole number of 15-min steps"),
    (["--nmpc", "forecast=diurnal"], "--nmpc: the forecast is one per NMPC controller"),
    (["--nmpc", "state_source=ekf"], "--nmpc: the state source is one per NMPC controller"),
    (["--nmpc", "ekf.abs_sd=-1"], "EKFSettings.abs_sd must be"),
    (["--sensors", "perfect"], "--sensors: unknown sensor set 'perfect'; expected one of bsm1, bsm1_noise_free, ideal"),
    (["--cost", "price_energy_EUR_kWh=-1"], "--cost: CostParameters.price_energy_EUR_kWh must be"),
    (["--workers", "0"], "--workers: workers must be an integer from 1 to"),
    (["--days", "0"], "--days: days must be at least one 15-min step"),
    (["--days", "100"], "--days: days: 100 d is longer than the evaluated window"),
    (["--controller", "nope.mod:X"], "--controller nope.mod:X: controller 'nope.mod:X': cannot import"),
    (["--controller", TOY, "--set", "gain=2"], "unknown setting(s) ['gain']; it takes"),
    (["--set", "a=1"], "--set: give the controller first"),
])
def test_bad_input_is_one_line_naming_the_option_before_any_work(argv, message, tmp_path, capsys):
    store = tmp_path / "store"
    with pytest.raises(SystemExit) as exc:
        main(argv + ["--store", str(store), "--no-progress"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert message in err and err.startswith("python -m experiments.controller_comparison: error:")
    assert not store.exists()                                         # nothing made, not even the store


def test_missing_official_file_is_named_before_any_work(tmp_path, bsm1_data, capsys):
    data = tmp_path / "data"
    data.mkdir()
    shutil.copy(bsm1_data / "dryinfluent.ascii", data)
    with pytest.raises(SystemExit):
        main(["--data", str(data), "--store", str(tmp_path / "store")])
    assert "raininfluent.ascii not found" in capsys.readouterr().err and not (tmp_path / "store").exists()


def test_plot_only_without_runs_names_the_command(tmp_path, capsys):
    argv = ["--scenarios", "dry", "--controllers", "fixed_2.0,operator", "--days", "0.5", "--store",
            str(tmp_path / "store"), "--plot-only"]
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "dry/fixed_2.0" in err
    assert "make them with python -m experiments.controller_comparison --scenarios dry" in err
    assert "--plot-only" not in err.split("make them with")[1]


@pytest.mark.slow
def test_cli_end_to_end(tmp_path):
    """The command line on a scaled-down comparison (the dry sweep makes this ~1 min)."""
    argv = ["--scenarios", "dry", "--controllers", "fixed_2.0,operator,nmpc_persistence", "--days", "0.5",
            "--nmpc", "horizon_d=0.125", "decision_d=1/24", "--controller", TOY, "--store", str(tmp_path / "store"),
            "--workers", "1", "--no-progress"]
    out = main(argv)
    assert out["report"].exists() and out["report"].parent.parent == tmp_path
    again = main(argv + ["--plot-only"])
    assert again["report"] == out["report"]


def test_no_sweep_leaves_the_set_point_sweep_out_of_the_comparison():
    args = ["--scenarios", "dry", "--days", "2", "--controllers", "fixed_2.0,operator"]
    assert build_settings(parser().parse_args(args)).sweep is not None
    assert build_settings(parser().parse_args([*args, "--no-sweep"])).sweep is None


def test_the_price_week_shows_the_tariff_each_controller_paid_and_nothing_under_a_flat_price(small, tmp_path):
    from experiments.controller_comparison.figures import figure_price_week, price_window
    from experiments.setups.tariffs import TIME_OF_USE

    cs, store = small
    assert figure_price_week(cs, load_results(cs, store), summary_rows(cs, load_results(cs, store))) is None
    cost = dataclasses.replace(CostParameters(), tariff=TIME_OF_USE, price_energy_EUR_kWh=None)
    tou = dataclasses.replace(
        comparison_settings(scenarios=("rain",), controllers=("fixed_2.0", "price_rule"), cost=cost, days=1.0),
        sweep=None, prediction=None)
    tstore = Store(tmp_path / "store")
    run(tou, tstore, workers=1, progress=False)
    results = load_results(tou, tstore)
    fig = figure_price_week(tou, results, summary_rows(tou, results))
    price_ax, sp_ax, energy_ax = fig.axes
    t, price = price_ax.lines[0].get_data()
    _, (a, b) = price_window(tou)
    assert t[0] == pytest.approx(a) and t[-1] == pytest.approx(b)
    np.testing.assert_allclose(price, TIME_OF_USE.price_at(t))           # the tariff that ran, not another
    assert {line.get_label() for line in sp_ax.lines} == {tou.label(c) for c in tou.controller_keys}
    r = results[("rain", "fixed_2.0")]
    kwh_d = np.asarray(r.steps["energy_kWh"])[:4].mean() / r.dt_d       # the first hour's mean [kWh/d]
    assert energy_ax.lines[0].get_data()[1][0] == pytest.approx(kwh_d)


def test_the_hour_of_day_agent_is_trained_and_frozen_like_the_paper_s_with_the_hour_in_its_state():
    cs = comparison_settings(scenarios=("rain",), controllers=("operator", "itpi", "itpi_hour"), days=1.0,
                             prediction=False, sweep=False)
    runs = cs.runs()
    paper, hour = runs[("rain", "itpi")], runs[("rain", "itpi_hour")]
    assert hour.trained_by.controller.kwargs["hour_of_day"] == 1
    assert "hour_of_day" not in paper.trained_by.controller.kwargs                    # the paper's state
    assert hour.controller.kwargs["hour_of_day"] == 1 and not hour.controller.kwargs["learning"]
    same = dataclasses.replace(hour.trained_by, controller=paper.trained_by.controller, label=paper.trained_by.label)
    assert same == paper.trained_by                                   # the same weather, days, cost and start
    assert cs.label("itpi_hour") == "ITPI (90 d, hour of day, frozen)"


def test_the_tariff_study_tables_what_each_controller_pays_under_each_tariff(tmp_path, capsys):
    from experiments.controller_comparison import tariffs

    store = tmp_path / "store"
    argv = ["--scenarios", "rain", "--days", "0.25", "--controllers", "fixed_2.0,price_rule", "--no-sweep",
            "--store", str(store), "--workers", "1", "--no-progress", "--tariffs", "flat,tou"]
    out = tariffs.main(argv)
    data = json.loads(out["tariff data"].read_text())
    rows = {(r["tariff"], r["controller"]): r for r in data["rows"]}
    assert len(rows) == 4 and out["tariff table"] == tmp_path / "tariffs" / "data" / "tariffs" / "table.md"
    assert tariffs.table_folder(STORE) == REPORTS        # the default store's table is the one the docs show
    for (name, key), r in rows.items():
        own = next(x for x in json.loads(out[f"{name} table"].read_text()) if x["controller"] == key)
        assert r["bill_EUR_d"] == own["energy_EUR_d"] and r["EQI_kgPU_d"] == own["EQI_kgPU_d"]
        assert r["energy_kWh_d"] * r["mean_price_paid_EUR_kWh"] == pytest.approx(r["bill_EUR_d"], rel=1e-12)
    assert rows[("flat", "fixed_2.0")]["mean_price_paid_EUR_kWh"] == pytest.approx(0.1, rel=1e-12)
    from experiments.setups.tariffs import TIME_OF_USE
    from plant.economics.tariff import mean_price
    assert rows[("flat", "price_rule")]["time_mean_price_EUR_kWh"] == pytest.approx(0.1, rel=1e-12)
    assert rows[("tou", "price_rule")]["time_mean_price_EUR_kWh"] == mean_price(TIME_OF_USE, 7.0, 7.25)
    # a tariff leaves the energy a fixed set-point uses as it was, and changes its bill
    assert rows[("tou", "fixed_2.0")]["energy_kWh_d"] == pytest.approx(rows[("flat", "fixed_2.0")]["energy_kWh_d"],
                                                                       rel=1e-12)
    assert rows[("tou", "fixed_2.0")]["bill_EUR_d"] != rows[("flat", "fixed_2.0")]["bill_EUR_d"]
    text = out["tariff table"].read_text()
    assert "--tariffs flat,tou" in text and "CPU time of the runs under tou" in text
    with pytest.raises(SystemExit):
        tariffs.main([*argv[:-2], "--tariffs", "flat,hourly"])
    assert "unknown tariff(s) ['hourly']" in capsys.readouterr().err


def test_the_tariff_verdict_compares_the_nmpc_s_mean_price_and_violations_with_the_price_rule_s():
    from experiments.controller_comparison.tariffs import verdicts

    def row(tariff, key, price, s_nh, n_tot):
        return {"tariff": tariff, "scenario": "dry", "scenario_title": "dry week", "controller": key,
                "label": key, "mean_price_paid_EUR_kWh": price, "cost_EUR_d": 2800.0,
                "S_NH_violation_percent": s_nh, "N_tot_violation_percent": n_tot}

    rows = [row("tou", "price_rule", 0.1073, 16.4, 18.3), row("tou", "nmpc_perfect", 0.1075, 15.6, 14.1),
            row("day_ahead", "price_rule", 0.0822, 16.7, 18.3), row("day_ahead", "nmpc_perfect", 0.0800, 16.8, 14.7),
            row("flat", "price_rule", 0.1, 1.0, 1.0), row("flat", "nmpc_perfect", 0.1, 1.0, 1.0),
            row("tou", "operator", 0.1, 1.0, 1.0)]
    tou, day_ahead = verdicts(rows)                                       # none under the flat price
    assert tou.startswith("tou, dry week") and "not a lower mean price" in tou and "(no more)" in tou
    assert "so a lower mean price" in day_ahead and "(more in S_NH)" in day_ahead


def test_the_estimator_starts_each_window_where_the_plant_s_noise_free_model_ran_alongside_it(small, pdf_text,
                                                                                            tmp_path):
    from experiments.core.runs import FromRun
    from experiments.core.store import settings_key

    cs, store = small
    rs = cs.runs()[("rain", "nmpc_perfect_ekf")]
    twin = rs.estimator_start.run
    assert rs.estimator_start == FromRun(cs.scenario("rain").twin_pre_run(cs.plant))
    assert twin.plant.instrumentation.noise is False and cs.plant.instrumentation.noise is True
    assert dataclasses.replace(twin, plant=cs.plant, label="") == dataclasses.replace(cs.pre_run("rain"), label="")
    assert store.has(twin) and twin in cs.prerequisites()
    assert cs.runs()[("rain", "nmpc_perfect")].estimator_start is None             # the oracle has no estimator
    nominal = dataclasses.replace(cs, estimator_start="nominal").runs()[("rain", "nmpc_perfect_ekf")]
    assert nominal.estimator_start is None and settings_key(nominal) != settings_key(rs)
    flat = pdf_text(plot(cs, store, tmp_path / "out", command="c")["report"])
    assert "model run alongside the plant over the window's pre-run" in flat   # the start that ran
    with pytest.raises(ValueError, match="estimator_start must be one of"):
        dataclasses.replace(cs, estimator_start="true")


def test_the_nmpc_on_every_handle_runs_on_its_own_instrumented_plant_and_leaves_the_other_runs_as_they_were(
        tmp_path):
    from experiments.controller_comparison.figures import figure_price_week
    from experiments.setups.tariffs import TIME_OF_USE
    cost = dataclasses.replace(CostParameters(), tariff=TIME_OF_USE, price_energy_EUR_kWh=None)

    def settings(controllers):
        return comparison_settings(scenarios=("rain",), controllers=controllers, cost=cost, days=0.25,
                                   nmpc=SMALL_NMPC, prediction=False, sweep=False)
    base, both = settings(("fixed_2.0", "price_rule")), settings(("fixed_2.0", "price_rule", "nmpc_multi"))
    for key in ("fixed_2.0", "price_rule"):                          # the same runs, the same store entries
        assert both.run_settings("rain", key) == base.run_settings("rain", key)
    rs = both.run_settings("rain", "nmpc_multi")
    assert {"tank3.S_O", "tank4.S_O"} <= set(rs.plant.instrumentation.signals) - set(both.plant.instrumentation.signals)
    assert rs.start.run.plant == rs.plant and rs.start.run != both.pre_run("rain")   # a pre-run on its own plant
    store = Store(tmp_path / "store")
    run(both, store, workers=1, progress=False)
    res = store.load(rs)
    assert tuple(res.meta["handles"]) == ("DO3", "DO4", "DO5", "Q_a")
    for tank in (3, 4, 5):
        sp = res.trace(f"DO{tank}_setpoint_g_m3")[:res.n_steps]
        assert np.all((sp >= SMALL_NMPC.setpoint_min_g_m3 - 1e-6) & (sp <= SMALL_NMPC.setpoint_max_g_m3 + 1e-6))
    results = load_results(both, store)
    fig = figure_price_week(both, results, summary_rows(both, results))
    labels = {line.get_label() for line in fig.axes[1].lines}
    assert {"NMPC DO 3-5 + Q_a (oracle), tank 3", "NMPC DO 3-5 + Q_a (oracle), tank 4"} <= labels


def test_the_price_information_is_the_same_nmpc_planning_flat_and_the_target_asks_it_cheaper_in_every_window():
    """What the prices are worth is measured against the same NMPC planning with the time-mean price, both
    evaluated on the tariff (the time-mean price paid is no baseline: an NMPC whose energy follows the load
    pays above it where the load peaks in dear hours)."""
    from experiments.controller_comparison.tariffs import price_information, price_target

    def row(tariff, scenario, key, cost, s_nh=10.0, price=0.10):
        return {"tariff": tariff, "scenario": scenario, "scenario_title": scenario, "controller": key, "label": key,
                "cost_EUR_d": cost, "mean_price_paid_EUR_kWh": price, "S_NH_violation_percent": s_nh,
                "N_tot_violation_percent": 5.0}
    rows = [row("tou", w, k, c) for w, k, c in (("dry", "nmpc_multi", 2690.0), ("dry", "nmpc_multi_flatplan", 2700.0),
                                                 ("rain", "nmpc_multi", 4270.0),
                                                 ("rain", "nmpc_multi_flatplan", 4275.5))]
    rows += [row("flat", "dry", "nmpc_multi", 2600.0), row("flat", "dry", "nmpc_multi_flatplan", 2600.0)]
    info = price_information(rows)
    assert [(r["scenario"], r["worth_EUR_d"]) for r in info] == [("dry", 10.0), ("rain", 5.5)]  # no flat tariff
    assert price_target(info)["met"] is True
    cheaper_flat = [dict(r, cost_EUR_d=4280.0) if r["scenario"] == "rain" and r["controller"] == "nmpc_multi" else r
                    for r in rows]
    assert price_target(price_information(cheaper_flat))["met"] is False
    more_violation = [dict(r, S_NH_violation_percent=10.5) if r["controller"] == "nmpc_multi" else r for r in rows]
    t = price_target(price_information(more_violation))
    assert t["met"] is False and "S_NH 10.5 / N_tot 5.0 against 10.0 / 5.0 % (missed)" in t["measured"]
    assert price_target(price_information([r for r in rows if "flatplan" not in r["controller"]])) is None


def test_the_flat_price_plan_is_the_tariff_s_time_mean_over_the_run_and_the_run_is_priced_on_the_tariff():
    from controllers.nmpc import NMPCSettings
    from controllers.registry import ControllerContext, planning_cost
    from experiments.setups.tariffs import tariff
    from plant.economics.cost import CostParameters
    from plant.economics.tariff import mean_price
    from plant.inputs.builtin_influent import builtin_influent
    tou = tariff("tou")
    cost = CostParameters(tariff=tou, price_energy_EUR_kWh=None)
    inf = builtin_influent(["dry", "dry"])
    ctx = ControllerContext(model=None, influent=inf, cost=cost)
    flat = planning_cost(NMPCSettings(plan_price="flat"), ctx)
    assert flat.flat_price_EUR_kWh == pytest.approx(mean_price(tou, inf.t_d[0], inf.t_d[-1]))
    assert planning_cost(NMPCSettings(), ctx) is cost
