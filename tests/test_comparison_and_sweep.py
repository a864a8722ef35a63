"""Set-point sweep and controller comparison: the pieces that do not need hours of NMPC."""
import json

import casadi as ca
import numpy as np
import pytest

from experiments import controller_comparison as cc
from experiments import setpoint_sweep as sw
from plant.cost import Fine, _fine_expr, fine_rate


def test_smoothed_fine_equals_the_exact_one_away_from_the_limit():
    fine = Fine(da=4.0, b0=2.7, db=12.0, limit=4.0)
    C = ca.SX.sym("C")
    smooth = ca.Function("f", [C], [_fine_expr(C, 20000.0, fine, smooth_width=0.1)])
    for c in (1.0, 3.0, 5.0, 8.0):                   # 10 widths or more from the limit
        exact = float(fine_rate(np.array([c]), np.array([20000.0]), fine)[0])
        assert float(smooth(c)) == pytest.approx(exact, rel=1e-4)
    values = [float(smooth(c)) for c in np.linspace(3.5, 4.5, 101)]
    jump = fine.b0 * 20000.0 / 1000.0                 # the exact fine jumps by 54 EUR/d at the limit
    assert np.all(np.diff(values) > 0)                # increasing
    assert max(np.diff(values)) < 0.1 * jump          # spread over more than ten 0.01-g/m3 steps


def test_sweep_one_gives_consistent_terms(sim):
    res = sw.sweep_one(sim, "dry", 1.5)
    for form in sw.FORMS:
        r = res[form]
        assert r["total_EUR_d"] == pytest.approx(r["energy_EUR_d"] + r["sludge_EUR_d"] + r["fines_EUR_d"])
    assert res["authors"]["fines_EUR_d"] < res["consistent"]["fines_EUR_d"]   # fines / 10 in that form


def test_optimal_setpoints_reads_the_sweep(tmp_path):
    data = {"setpoints_g_m3": [1.0, 2.0], "results": {
        w: [{f: {"total_EUR_d": t} for f in sw.FORMS} for t in totals]
        for w, totals in (("dry", (5, 6)), ("rain", (7, 3)), ("storm", (2, 2)))}}
    path = tmp_path / "s.json"
    path.write_text(json.dumps(data))
    assert sw.optimal_setpoints("consistent", path) == {"dry": 1.0, "rain": 2.0, "storm": 1.0}
    with pytest.raises(ValueError, match="cost form"):
        sw.optimal_setpoints("cheap", path)
    with pytest.raises(FileNotFoundError, match="setpoint_sweep"):
        sw.load(tmp_path / "none.json")


def test_scenarios_have_the_evaluation_window():
    for s in ("dry", "storm", "random"):
        inf, t0, t1 = cc.scenario_influent(s, None)
        assert inf.t_d[0] == 0.0 and inf.t_d[-1] > t1 - 1.5 / 96 and t1 > t0
    assert set(cc.scenario_influent("rain", None)[0].weather[7 * 96:]) == {"rain"}
    with pytest.raises(ValueError, match="unknown scenario"):
        cc.scenario_influent("snow", None)


def test_official_weeks_are_read_when_given(bsm1_data):
    inf, t0, t1 = cc.scenario_influent("storm", bsm1_data)
    assert len(inf) >= 14 * 96 and inf.source.startswith("official")
    assert set(inf.weather[7 * 96:]) == {"storm"} and set(inf.weather[:7 * 96]) == {"dry"}


def test_comparison_rejects_unknown_names_and_missing_runs(tmp_path, sim):
    with pytest.raises(ValueError, match="unknown controller"):
        cc.run(controllers=("pid",), cache=tmp_path, progress=False)
    with pytest.raises(ValueError, match="unknown controller"):
        cc.make_controller("pid", sim, None, tmp_path)
    with pytest.raises(FileNotFoundError, match="no valid cached run"):
        cc.load_all(tmp_path)
