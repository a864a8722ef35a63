"""The ITPI study runner, scaled down to two simulated days: cache, resume, corruption, bad input."""
import numpy as np
import pytest

from experiments import instruction_time as it


def test_runs_cache_resume_and_recompute_corrupted(tmp_path):
    settings = ("itpi_1d", "operator")
    done = it.run(days=2, seeds=1, settings=settings, cache_dir=tmp_path, workers=1, progress=False)
    assert set(done) == {("itpi_1d", 0), ("operator", 0)}
    runs = {s: it.load_run(it.cache_path(tmp_path, s, 0), s, 0, 2) for s in settings}
    for s, r in runs.items():
        assert r["cost_EUR"].shape == (192,) and np.all(r["cost_EUR"] > 0), s
        assert r["meta"]["summary"]["EQI_kgPU_d"] > 0
    # during its 1-day instruction the agent applied exactly the operator's set-points
    assert np.array_equal(runs["itpi_1d"]["DO_setpoint"][:96], runs["operator"]["DO_setpoint"][:96])
    assert np.allclose(runs["itpi_1d"]["cost_EUR"][:96], runs["operator"]["cost_EUR"][:96])

    op_path = it.cache_path(tmp_path, "operator", 0)
    agent_path = it.cache_path(tmp_path, "itpi_1d", 0)
    stamp = agent_path.stat().st_mtime_ns
    op_path.write_bytes(b"corrupted")
    it.run(days=2, seeds=1, settings=settings, cache_dir=tmp_path, workers=1, progress=False)
    assert agent_path.stat().st_mtime_ns == stamp          # finished work kept
    again = it.load_run(op_path, "operator", 0, 2)          # corrupted cache recomputed
    assert again is not None and np.allclose(again["cost_EUR"], runs["operator"]["cost_EUR"])
    assert it.load_run(op_path, "operator", 0, 3) is None   # other settings: not trusted


@pytest.mark.parametrize("kwargs, message", [
    (dict(days=10, settings=("itpi_30d",)), "longer than the run"),
    (dict(days=10, settings=("itpi_-1d",)), "negative"),
    (dict(days=0), "days must be"),
    (dict(days=10, seeds=0), "seeds must be"),
])
def test_invalid_settings_are_rejected(tmp_path, kwargs, message):
    with pytest.raises(ValueError, match=message):
        it.run(cache_dir=tmp_path, progress=False, **kwargs)


def test_unknown_setting_is_rejected():
    with pytest.raises(ValueError, match="unknown setting"):
        it.make_controller("pid")


# ---------------------------------------------------------------- analysis rules on synthetic studies

def _fake_study(costs_per_day: dict, days: int, seeds: int = 2) -> dict:
    """A study whose settings cost the given EUR/d (a constant or a function of the day index)."""
    study = {}
    weather = np.zeros((seeds, days * it.STEPS_PER_DAY), dtype=np.int8)
    weather[:, 3 * it.STEPS_PER_DAY:4 * it.STEPS_PER_DAY] = 1
    for s, c in costs_per_day.items():
        per_day = np.array([c(k) if callable(c) else c for k in range(days)], float)
        cost = np.repeat(per_day / it.STEPS_PER_DAY, it.STEPS_PER_DAY)[None].repeat(seeds, axis=0)
        study[s] = dict(cost_EUR=cost, energy_EUR=0.2 * cost, sludge_EUR=0.5 * cost, fines_EUR=0.3 * cost,
                        DO_setpoint=np.full_like(cost, 1.2), S_NH5=np.ones_like(cost), S_O5=np.ones_like(cost),
                        weather=weather,
                        summary=[{"EQI_kgPU_d": 1.0, "violations_percent": {"S_NH": 1.0, "N_tot": 2.0}}] * seeds)
    return study


def test_yearly_moving_average_is_the_trailing_mean():
    x = np.arange(1.0, 801.0)
    avg = it.yearly_moving_average(x)
    assert avg[0] == 1.0 and avg[9] == pytest.approx(5.5)              # fewer than 365 days: all so far
    assert avg[364] == pytest.approx(183.0)                              # mean of 1..365
    assert avg[799] == pytest.approx(np.mean(x[800 - 365:]))             # last 365 days only


def test_findings_follow_the_numbers():
    days = 730
    paper_like = {"itpi_0d": lambda k: 95 if k < 365 else 100.5, "operator": 100, "itpi_30d": 97,
                  "itpi_90d": 96.8, "itpi_180d": 96, "itpi_270d": 96.2, "itpi_365d": 96.1}
    fnd = it.findings(_fake_study(paper_like, days), days)
    status = [f["status"] for f in fnd]
    assert status[:3] == ["reproduced"] * 3
    assert status[4] == "reproduced"                                     # every agent saves
    assert status[3] == "not reproduced"                                 # nobody worse after instruction

    bumped = dict(paper_like)
    for s, base in (("itpi_180d", 96), ("itpi_270d", 96.2), ("itpi_365d", 96.1)):
        end = int(s[5:-1])
        bumped[s] = lambda k, end=end, base=base: 110 if end <= k < end + 14 else base
    fnd = it.findings(_fake_study(bumped, days), days)
    assert [f["status"] for f in fnd] == ["reproduced"] * 5               # a brief transient after instruction

    opposite = {s: 100 for s in paper_like}
    opposite.update(itpi_0d=103, itpi_365d=lambda k: 100 if k < 365 else 101)
    fnd = it.findings(_fake_study(opposite, days), days)
    assert [f["status"] for f in fnd] == ["reproduced", "not reproduced", "not reproduced", "partly",
                                          "not reproduced"]
    assert "no savings to lose" in fnd[2]["ours"]


def test_summary_table_and_csv(tmp_path):
    study = _fake_study({"operator": 100, "itpi_0d": 90, "fixed_1.20": 110}, days=10)
    rows = {r["setting"]: r for r in it.summary_table(study)}
    assert rows["itpi_0d"]["saving_kEUR"][0] == pytest.approx(0.1)       # 10 EUR/d over 10 d
    assert rows["itpi_0d"]["saving_percent"][0] == pytest.approx(10.0)
    assert rows["fixed_1.20"]["fines_kEUR"][0] == pytest.approx(0.33)
    it.write_table_csv(list(rows.values()), tmp_path / "t.csv")
    lines = (tmp_path / "t.csv").read_text().splitlines()
    assert lines[0].startswith("setting,n_seeds,total_cost_kEUR_mean") and len(lines) == 4


def test_weather_change_day():
    w = np.array([0, 0, 1, 0, 0, 0, 2, 2, 0])
    assert it.weather_change_day(w, after_d=3) == 6
    assert it.weather_change_day(np.array([1, 1, 0, 0]), after_d=1) == 2   # no dry-to-wet: any change


def test_plot_writes_figures_table_and_report(tmp_path):
    """A scaled-down study end to end: runs, then plot() reads only the cache."""
    settings = ("itpi_0d", "itpi_2d", "operator", "fixed_1.85")
    it.run(days=4, seeds=1, settings=settings, cache_dir=tmp_path, workers=1, progress=False)
    out = it.plot(days=4, seeds=None, settings=settings, cache_dir=tmp_path, fig_dir=tmp_path / "fig",
                  report_path=tmp_path / "r.pdf")
    for name in it.FIGURES:
        png, pdf = out[name]
        assert png.stat().st_size > 10_000 and pdf.read_bytes().startswith(b"%PDF")
    report = out["report"].read_bytes()
    assert report.startswith(b"%PDF") and report.count(b"/Type /Page\n") + report.count(b"/Type /Page ") >= 7
    rows = {line.split(",")[0]: line.split(",") for line in out["table"].read_text().splitlines()[1:]}
    cached = it.load_run(it.cache_path(tmp_path, "fixed_1.85", 0), "fixed_1.85", 0, 4)
    assert float(rows["fixed_1.85"][2]) == pytest.approx(cached["cost_EUR"].sum() / 1e3, rel=1e-5)


def test_plot_names_the_missing_runs(tmp_path):
    with pytest.raises(FileNotFoundError, match="no valid cached run for setting 'itpi_0d'"):
        it.plot(days=4, settings=("itpi_0d", "operator"), cache_dir=tmp_path, fig_dir=tmp_path)
