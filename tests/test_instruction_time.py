"""The ITPI study, scaled down to a few simulated days: store, resume, corruption, bad input, report."""
import dataclasses

import numpy as np
import pytest

from controllers.itpi import ITPISettings
from experiments.core.paths import REPORTS
from experiments.core.store import Store
from experiments.instruction_time import analysis as an
from experiments.instruction_time import cli
from experiments.instruction_time.figures import FIGURES, weather_change_day
from experiments.instruction_time.report import plot, setup_sections, table_rows
from experiments.instruction_time.run import MissingRunError, load_study, run
from experiments.setups.itpi import ITPIStudySettings, arm_specs
from experiments.setups.presets import AUTHORS_SENSORS, PRESETS, preset
from plant.inputs.influent import STEPS_PER_DAY
from plant.instrumentation.sensors import BSM1, IDEAL


def _settings(days=2, arms=("itpi_1d", "operator"), **kw) -> ITPIStudySettings:
    return ITPIStudySettings(days=days, seeds=1, arms=arm_specs(arms, **kw))


def test_runs_store_resume_and_recompute_corrupted(tmp_path):
    settings = _settings()
    store = Store(tmp_path)
    run(settings, store, workers=1, progress=False)
    study = load_study(settings, store)
    for arm in ("itpi_1d", "operator"):
        assert study[arm]["cost_EUR"].shape == (1, 2 * STEPS_PER_DAY) and np.all(study[arm]["cost_EUR"] > 0)
        assert study[arm]["summary"][0]["EQI_kgPU_d"] > 0
    # during its 1-day instruction the agent applied exactly the operator's set-points, at the same cost
    a, o = study["itpi_1d"], study["operator"]
    assert np.array_equal(a["DO_setpoint"][0, :96], o["DO_setpoint"][0, :96])
    assert np.allclose(a["cost_EUR"][0, :96], o["cost_EUR"][0, :96], rtol=1e-12)
    # after it the agent acts itself: its set-points are its actions, no longer the operator's
    assert not np.array_equal(a["DO_setpoint"][0, 96:], o["DO_setpoint"][0, 96:])

    op_path = store.path(settings.run_settings("operator", 0))
    agent_path = store.path(settings.run_settings("itpi_1d", 0))
    stamp = agent_path.stat().st_mtime_ns
    op_path.write_bytes(op_path.read_bytes()[:200])                      # truncated
    with pytest.warns(RuntimeWarning, match=str(op_path.name)):
        run(settings, store, workers=1, progress=False)
    assert agent_path.stat().st_mtime_ns == stamp                        # finished work kept
    again = load_study(settings, store)["operator"]                      # the truncated run recomputed
    assert np.array_equal(again["cost_EUR"], o["cost_EUR"])
    # other settings (3 days instead of 2) are another key: not taken from the store
    assert store.load(_settings(days=3).run_settings("operator", 0)) is None


@pytest.mark.parametrize("make, message", [
    (lambda: _settings(days=10, arms=("itpi_30d", "operator")), "longer than the run"),
    (lambda: _settings(days=10, arms=("itpi_-1d", "operator")), "instruction_time_d must be"),
    (lambda: ITPIStudySettings(days=0), "days must be"),
    (lambda: ITPIStudySettings(days=10, seeds=0), "seeds must be"),
    (lambda: _settings(arms=("pid",)), "unknown arm 'pid'"),
    (lambda: ITPIStudySettings(arms=arm_specs(("itpi_0d",))), "must include 'operator'"),
])
def test_invalid_settings_are_rejected(make, message):
    with pytest.raises(ValueError, match=message):
        make()


@pytest.mark.parametrize("argv, message", [
    (["--settings", "operator", "--workers", "0"], "workers must be an integer from 1 to"),
    (["--settings", "operator", "--workers", "1000"], "workers must be an integer from 1 to"),
    (["--settings", "operator", "--itpi", "stepsize=0.1"], "unknown setting"),
    (["--settings", "operator,pid"], "unknown arm"),
    (["--preset", "authors"], "unknown preset 'authors'; expected one of ['paper', 'daily', 'scoreboard']"),
    (["--settings", "operator", "--cost", "authors"],
     "cost form 'authors' unknown; expected one of ['consistent', 'authors_fines_div10'"),
    (["--settings", "operator", "--itpi", "state=tank7"], "ITPISettings.state must be one of ['tank1'"),
    (["--settings", "operator", "--preset", "paper"], "--days 2 must be longer than the warm-up (112 d)"),
    (["--settings", "operator", "--warmup", "1,0"], "official_dir"),
    (["--settings", ""], "--settings '' names no arm"),
    (["--settings", "operator", "--cost", ""], "cost form '' unknown"),   # the daily preset has no official files
    (["--settings", "operator", "--sensors", "bsm1"],
     "--sensors: unknown sensor set 'bsm1'; expected one of authors, authors_noisy, ideal"),
    (["--settings", "operator,itpi_0d", "--itpi", "state=tank3"],
     "arm 'itpi_0d' reads ['tank3.S_NH', 'tank3.S_O'], which no sensor of the plant measures"),
])
def test_cli_rejects_bad_input_before_any_work(tmp_path, capsys, argv, message):
    with pytest.raises(SystemExit):
        cli.main(["--preset", "daily", "--days", "2", "--seeds", "1", "--store", str(tmp_path / "s")] + argv)
    assert message in capsys.readouterr().err
    assert not list((tmp_path / "s").glob("*.npz"))


def test_cli_refuses_an_unwritable_store_before_any_work(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(SystemExit):
        cli.main(["--preset", "daily", "--days", "2", "--seeds", "1", "--settings", "operator",
                  "--store", str(blocker)])
    assert "is not a folder" in capsys.readouterr().err


def test_scaled_down_runs_do_not_overwrite_the_main_report(tmp_path):
    small = _settings()
    paper = preset("paper")
    assert cli.default_out(paper, cli.DEFAULT_STORE) == REPORTS
    assert cli.default_out(small, cli.DEFAULT_STORE) != REPORTS
    assert cli.default_out(preset("daily"), cli.DEFAULT_STORE) != REPORTS
    assert cli.default_out(paper, tmp_path / "s") != REPORTS


# ---------------------------------------------------------------- analysis rules on synthetic studies

def _fake_study(costs_per_day: dict, days: int, seeds: int = 2) -> dict:
    """A study whose arms cost the given EUR/d (a constant or a function of the day index)."""
    study = {}
    weather = np.zeros((seeds, days * STEPS_PER_DAY), dtype=np.int8)
    weather[:, 3 * STEPS_PER_DAY:4 * STEPS_PER_DAY] = 1
    for s, c in costs_per_day.items():
        per_day = np.array([c(k) if callable(c) else c for k in range(days)], float)
        cost = np.repeat(per_day / STEPS_PER_DAY, STEPS_PER_DAY)[None].repeat(seeds, axis=0)
        study[s] = dict(cost_EUR=cost, energy_EUR=0.2 * cost, sludge_EUR=0.5 * cost, fines_EUR=0.3 * cost,
                        DO_setpoint=np.full_like(cost, 1.2), S_NH5=np.ones_like(cost), S_O5=np.ones_like(cost),
                        weather=weather,
                        summary=[{"EQI_kgPU_d": 1.0, "violations_percent": {"S_NH": 1.0, "N_tot": 2.0}}] * seeds)
    return study


def test_yearly_moving_average_is_the_trailing_mean():
    x = np.arange(1.0, 801.0)
    avg = an.yearly_moving_average(x)
    assert avg[0] == 1.0 and avg[9] == pytest.approx(5.5)              # fewer than 365 days: all so far
    assert avg[364] == pytest.approx(183.0)                              # mean of 1..365
    assert avg[799] == pytest.approx(np.mean(x[800 - 365:]))             # last 365 days only


def test_findings_follow_the_numbers():
    days = 730
    paper_like = {"itpi_0d": lambda k: 95 if k < 365 else 100.5, "operator": 100, "itpi_30d": 97,
                  "itpi_90d": 96.8, "itpi_180d": 96, "itpi_270d": 96.2, "itpi_365d": 96.1}
    fnd = an.findings(_fake_study(paper_like, days), days)
    status = [f["status"] for f in fnd]
    assert status[:3] == ["reproduced"] * 3
    assert status[4] == "reproduced"                                     # every agent saves
    assert status[3] == "not reproduced"                                 # nobody worse after instruction

    bumped = dict(paper_like)
    for s, base in (("itpi_180d", 96), ("itpi_270d", 96.2), ("itpi_365d", 96.1)):
        end = int(s[5:-1])
        bumped[s] = lambda k, end=end, base=base: 110 if end <= k < end + 14 else base
    fnd = an.findings(_fake_study(bumped, days), days)
    assert [f["status"] for f in fnd] == ["reproduced"] * 5               # a brief transient after instruction

    opposite = {s: 100 for s in paper_like}
    opposite.update(itpi_0d=103, itpi_365d=lambda k: 100 if k < 365 else 101)
    fnd = an.findings(_fake_study(opposite, days), days)
    assert [f["status"] for f in fnd] == ["reproduced", "not reproduced", "not reproduced", "partly",
                                          "not reproduced"]
    assert "no savings to lose" in fnd[2]["ours"]


def test_summary_table_csv_and_report_cells(tmp_path):
    study = _fake_study({"operator": 100, "itpi_0d": 90, "fixed_1.20": 110}, days=10)
    rows = {r["setting"]: r for r in an.summary_table(study)}
    assert rows["itpi_0d"]["saving_kEUR"][0] == pytest.approx(0.1)       # 10 EUR/d over 10 d
    assert rows["itpi_0d"]["saving_percent"][0] == pytest.approx(10.0)
    assert rows["fixed_1.20"]["energy_kEUR"][0] == pytest.approx(0.22)   # 20 % of 110 EUR/d over 10 d
    assert rows["fixed_1.20"]["sludge_kEUR"][0] == pytest.approx(0.55)
    assert rows["fixed_1.20"]["fines_kEUR"][0] == pytest.approx(0.33)
    an.write_table_csv(list(rows.values()), tmp_path / "t.csv")
    lines = (tmp_path / "t.csv").read_text().splitlines()
    assert lines[0].startswith("setting,n_seeds,total_cost_kEUR_mean") and len(lines) == 4
    columns, body = table_rows(list(rows.values()))
    fixed_row = body[[r[0] for r in body].index("fixed DO 1.20")]
    cell = {c.replace("\n", " "): v for c, v in zip(columns, fixed_row, strict=True)}
    assert (cell["energy [kEUR]"], cell["sludge [kEUR]"], cell["fines [kEUR]"]) == ("0.2", "0.6", "0.3")
    assert cell["total cost [kEUR]"] == "1.1" and cell["saving [kEUR]"] == "-0.1" and cell["saving [%]"] == "-10.00"


def test_weather_change_day():
    w = np.array([0, 0, 1, 0, 0, 0, 2, 2, 0])
    assert weather_change_day(w, after_d=3) == 6
    assert weather_change_day(np.array([1, 1, 0, 0]), after_d=1) == 2   # no dry-to-wet: any change


def test_plot_writes_figures_table_and_report_from_the_settings_that_ran(tmp_path, pdf_text):
    """A scaled-down study end to end with a non-default agent and price: the report says so."""
    agent = dataclasses.replace(ITPISettings(), step=0.07)
    settings = dataclasses.replace(_settings(days=4, arms=("itpi_0d", "itpi_2d", "operator", "fixed_1.85"),
                                             agent=agent), cost=dataclasses.replace(ITPIStudySettings().cost,
                                                                                    price_energy_EUR_kWh=0.13))
    store = Store(tmp_path / "store")
    run(settings, store, workers=1, progress=False)
    out = plot(settings, store, tmp_path / "out")
    for name in FIGURES:
        png, pdf = out[name]
        assert png.stat().st_size > 10_000 and pdf.read_bytes().startswith(b"%PDF")
    report = out["report"].read_bytes()
    assert report.startswith(b"%PDF") and report.count(b"/Type /Page\n") + report.count(b"/Type /Page ") >= 7
    rows = {line.split(",")[0]: line.split(",") for line in out["table"].read_text().splitlines()[1:]}
    stored = store.load(settings.run_settings("fixed_1.85", 0))
    assert float(rows["fixed_1.85"][2]) == pytest.approx(stored.steps["cost_EUR"].sum() / 1e3, rel=1e-5)
    text = " ".join(" ".join(b if isinstance(b, list) else [b]) for _, b in setup_sections(settings, [0], store))
    assert "LMS step 0.07" in text and "at 0.13 EUR/kWh" in text and "4 d: random weather" in text
    assert "19.5-h" not in text
    pages = pdf_text(out["report"])                                      # what the reader sees
    assert "LMS step 0.07" in pages and "at 0.13 EUR/kWh" in pages
    study = load_study(settings, store)
    _, body = table_rows(an.summary_table(study))
    for row in body:                                                     # every table cell, in row order
        assert " ".join(row) in pages, row
    for k, f in enumerate(an.findings(study, settings.days)):
        assert f"{k + 1}. {f['status'].upper()}" in pages


def test_plot_names_the_missing_runs(tmp_path):
    with pytest.raises(MissingRunError, match=r"lacks 2 of the 2 runs .*\(itpi_0d seed 0, operator seed 0\)"):
        plot(_settings(days=4, arms=("itpi_0d", "operator")), Store(tmp_path), tmp_path)


def test_plot_only_with_a_damaged_seed_names_it_writes_no_table_and_exits_non_zero(tmp_path, capsys):
    """Before: the seeds stopped at the first damaged file, the table said "over 3 seed(s)" over the main
    report, exit 0, and the warning promised a recomputation --plot-only does not make. Now every run the
    settings ask for is read; the damaged one is named and nothing is written."""
    store_dir, out = tmp_path / "store", tmp_path / "out"
    argv = ["--preset", "daily", "--days", "2", "--seeds", "2", "--settings", "operator", "--store", str(store_dir),
            "--out", str(out), "--no-progress", "--workers", "1"]
    cli.main(argv)
    table = out / "data" / "instruction_time" / "table.md"
    before = table.read_text()
    settings = cli.build_settings(cli.parser().parse_args(argv))
    damaged = Store(store_dir).path(settings.run_settings("operator", 1))
    damaged.write_bytes(damaged.read_bytes()[:300])
    with pytest.warns(RuntimeWarning, match=r"it is not used \(the study's run, without --plot-only, makes it again"):
        with pytest.raises(SystemExit) as exc:
            cli.main([*argv, "--plot-only"])
    assert exc.value.code == 2
    assert "operator seed 1" in capsys.readouterr().err
    assert table.read_text() == before


# ---------------------------------------------------------------- presets

def test_presets_are_settings_data_and_the_store_keeps_them_apart(tmp_path):
    paper, daily = preset("paper"), preset("daily")
    rp, rd = paper.run_settings("operator", 0), daily.run_settings("operator", 0)
    store = Store(tmp_path)
    assert store.path(rp) != store.path(rd)
    assert paper.cost.form == "authors_fines_div10" and daily.cost.form == "consistent"
    assert paper.weather.block_days == 14 and paper.official_influent and paper.warmup_d == 112
    assert paper.agent_settings().signals == ("tank5.S_NH", "tank5.S_O")
    # the authors' sensors: class-A DO (the loop's and the agent's O2), class-B nitrate (the loop's and the
    # authors' 'nh' wiring) and NH4, the KLa5 actuator; no noise
    inst = paper.plant.instrumentation
    assert inst == AUTHORS_SENSORS == daily.plant.instrumentation and not inst.noise
    assert {s.signal: s.sensor_class for s in inst.sensors} == {
        "tank5.S_O": "A", "tank2.S_NO": "B0", "tank5.S_NH": "B0", "settler.layer1.S_NH": "B0"}
    assert inst.kla_actuator_tanks == (5,)
    ideal = cli.build_settings(cli.parser().parse_args(["--sensors", "ideal"]))
    noisy = cli.build_settings(cli.parser().parse_args(["--sensors", "authors_noisy"]))
    assert ideal.plant.instrumentation == IDEAL and noisy.plant.instrumentation.noisy
    assert len({store.path(x.run_settings("operator", 0)) for x in (paper, ideal, noisy)}) == 3
    assert rp.decision_every == 1                                         # every 15 min
    assert set(PRESETS) == {"paper", "daily", "scoreboard"}
    board = preset("scoreboard")  # the BSM1 scoreboard's plant in the paper preset's weather
    assert board.weather == paper.weather and board.warmup_d == paper.warmup_d and board.official_influent
    assert board.plant.instrumentation == BSM1 and board.plant.instrumentation.noise
    assert board.cost.form == "consistent"
    assert store.path(board.run_settings("operator", 0)) != store.path(rp)
    with pytest.raises(ValueError, match="unknown preset 'x'; expected one of"):
        preset("x")


def test_the_paper_preset_weather_is_whole_official_files_after_the_warm_up():
    from plant.inputs.influent import OFFICIAL_DATA_DIR, read_influent
    paper = preset("paper")
    inf = paper.scenario(3).influent()
    assert len(inf) == 730 * STEPS_PER_DAY
    const = read_influent(OFFICIAL_DATA_DIR / "constinfluent.ascii").data[0]
    assert np.array_equal(inf.data[:84 * STEPS_PER_DAY], np.tile(const, (84 * STEPS_PER_DAY, 1)))
    dry = read_influent(OFFICIAL_DATA_DIR / "dryinfluent.ascii").data
    assert np.array_equal(inf.data[84 * STEPS_PER_DAY:112 * STEPS_PER_DAY], np.vstack([dry, dry]))
    assert set(inf.weather[:112 * STEPS_PER_DAY]) == {"dry"}
    files = {w: read_influent(OFFICIAL_DATA_DIR / f"{w}influent.ascii").data for w in ("dry", "rain", "storm")}
    blocks = inf.meta["weather_blocks"]
    for b, w in enumerate(blocks[:10]):                                  # each block one whole file
        a = (112 + 14 * b) * STEPS_PER_DAY
        assert np.array_equal(inf.data[a:a + 14 * STEPS_PER_DAY], files[w]), b
        assert set(inf.weather[a:a + 14 * STEPS_PER_DAY]) == {w}
    assert {"rain", "storm"} <= set(blocks)
    assert inf.t_d[-1] == pytest.approx((730 * STEPS_PER_DAY - 1) / STEPS_PER_DAY, abs=1e-9)


def test_the_paper_preset_runs_end_to_end_and_its_report_names_the_departures(tmp_path, pdf_text):
    """The paper preset scaled down (5 days, a 1+1-day warm-up, one seed) through the CLI."""
    argv = ["--preset", "paper", "--days", "5", "--warmup", "1,1", "--seeds", "1", "--settings",
            "operator,itpi_0d,itpi_1d", "--store", str(tmp_path / "store"), "--out", str(tmp_path / "out"),
            "--no-progress", "--workers", "1"]
    out = cli.main(argv)
    pages = pdf_text(out["report"])
    for text in ("Environment preset: paper", "authors_fines_div10", "Departures from the authors' public model",
                 "KLa5 limited to 360 1/d", "a 2-d warm-up (1 d constant influent, 1 d dry files)",
                 "tank5.S_O: class A (T90 1 min, 2 lags), range 0-10", "KLa actuator (T90 4 min) on tank(s) 5",
                 "The authors' sensors with the BSM1 dynamics", "without noise",
                 "Does the agent act on NH4?", "shares",
                 "integrated with RK4, 90 fixed steps per 15-min interval"):   # the method its runs used
        assert text in pages, text
    settings = dataclasses.replace(preset("paper"), days=5, seeds=1, warmup_constant_d=1, warmup_dry_d=1,
                                   arms=arm_specs(("operator", "itpi_0d", "itpi_1d")))
    study = load_study(settings, Store(tmp_path / "store"))
    rows = {r["setting"]: r for r in an.summary_table(study)}
    for r in rows.values():
        shares = [r[f"{k}_share_percent"][0] for k in ("energy", "sludge", "fines")]
        assert sum(shares) == pytest.approx(100.0)
        assert shares[0] > 50 and shares[1] < 1                          # energy dominates, sludge is tiny
    snaps = study["itpi_0d"]["snapshots"][0]
    assert list(snaps) == ["5"] and np.shape(snaps["5"]["weights_EUR"]) == (3, 9)
    summary = an.policy_summary(study, settings)
    assert {r["setting"] for r in summary} == {"itpi_0d", "itpi_1d"}
    for r in summary:
        assert r["q_spread_EUR"] > 0 and r["td_sd_EUR"] > 0 and sum(r["actions_percent"]) == pytest.approx(100)


def test_greedy_map_is_the_argmin_of_q_over_the_grid():
    agent = ITPISettings()
    w = np.zeros((3, 9))
    w[0, 3] = 1.0                 # Q0 = NH4/10: cheapest below 5 g N/m3 ...
    w[1, 0] = 0.5                 # ... against Q1 = 0.5 (Q2 = 0 is cheapest everywhere but is raised here)
    w[2, 0] = 1.0
    nh4, o2 = np.meshgrid([1.0, 4.0, 6.0, 9.0], [1.0, 2.0])
    assert an.greedy_map(w, agent, nh4, o2).tolist() == [[0, 0, 1, 1], [0, 0, 1, 1]]


def test_an_instructed_arm_replays_the_operator_s_run_with_the_numbers_of_simulating_it(tmp_path):
    from experiments.core.runs import execute
    from experiments.core.store import settings_key

    settings = _settings(days=2, arms=("itpi_1d", "operator", "fixed_1.20"))
    agent, op = settings.run_settings("itpi_1d", 0), settings.run_settings("operator", 0)
    assert op.tape_days == 1.0 and agent.replay_from is not None                # the longest instruction
    assert settings.run_settings("fixed_1.20", 0).replay_from is None             # no instruction, no replay
    plain_agent = dataclasses.replace(agent, replay_from=None)
    assert settings_key(agent) == settings_key(plain_agent)                     # saves work, same key
    store = Store(tmp_path / "store")
    run(settings, store, workers=1, progress=False)                               # the operator first, then the agent
    replayed = store.load(agent)
    assert replayed.meta["replayed_steps"] == STEPS_PER_DAY                       # its whole instruction
    simulated = execute(plain_agent)
    assert "replayed_steps" not in simulated.meta
    for group in ("steps", "traces", "infos"):
        a, b = getattr(replayed, group), getattr(simulated, group)
        assert sorted(a) == sorted(b), group
        for k in set(b) - {"decision_time_s"}:
            np.testing.assert_array_equal(a[k], b[k], err_msg=f"{group} {k}")
    np.testing.assert_array_equal(replayed.final_state, simulated.final_state)
    assert replayed.meta["evaluation"] == simulated.meta["evaluation"]
    assert replayed.meta["controller_state"] == simulated.meta["controller_state"]


def test_an_unusable_tape_is_named_and_the_run_simulates_instead(tmp_path):
    from experiments.core.runs import execute, tape_key, tape_of

    settings = _settings(days=2, arms=("itpi_1d", "operator"))
    store = Store(tmp_path / "store")
    run(settings, store, workers=1, progress=False)
    op = settings.run_settings("operator", 0)
    data, arrays = store.load_artifact(tape_key(op))
    store.save_artifact(tape_key(op), data, {**arrays, "states": arrays["states"][:-1]})   # one state short
    with pytest.warns(RuntimeWarning, match="unusable"):
        assert tape_of(op, store) is None
    agent = settings.run_settings("itpi_1d", 0)
    with pytest.warns(RuntimeWarning, match="unusable"):
        again = execute(agent, store=store)
    assert "replayed_steps" not in again.meta
    np.testing.assert_array_equal(again.steps["cost_EUR"], store.load(agent).steps["cost_EUR"])
