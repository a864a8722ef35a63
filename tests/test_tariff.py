"""Electricity tariffs in the operation cost: flat numbers unchanged, the energy integral of a step
under a price change, the price file's checks, the store keys."""
import hashlib
import json
import shutil
import warnings

import numpy as np
import pytest

from plant.bsm1.layout import N_PLANT_STATES
from plant.bsm1.system import SYSTEM_STATE_INDEX
from plant.economics.cost import (
    CostParameters,
    StepCost,
    cost_rate_function,
    cost_rates,
    cost_terms,
    mean_price_paid_EUR_kWh,
    step_cost_function,
)
from plant.economics.tariff import (
    PRICES_DIR,
    SHIPPED_PRICE_FILES,
    Band,
    Flat,
    PriceFileError,
    PriceSeries,
    TimeOfUse,
    day_ahead_2023,
    mean_price,
    read_prices,
    step_weights,
)
from plant.inputs.influent import read_influent
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
from plant.units.components import N_COMP

DT = 1 / 96

NIGHT_DAY = TimeOfUse((Band("off-peak", 22, 6.1, 0.06), Band("shoulder", 6.1, 17, 0.12),
                       Band("peak", 17, 22, 0.30)))
"""A tariff whose morning change, 6.1 h, falls inside the 15-min step from 6.0 h."""


@pytest.fixture(scope="module")
def ends(sim, closed_loop_ss, bsm1_data):
    """Two system states and influent samples a step apart, with different energy rates."""
    d0 = read_influent(bsm1_data / "constinfluent.ascii").data[0]
    d1 = d0.copy()
    d1[N_COMP] *= 1.5
    x1 = closed_loop_ss.copy()
    x1[SYSTEM_STATE_INDEX["settler.layer1.S_NH"]] += 6.0
    x1[SYSTEM_STATE_INDEX["loop.I_DO5"]] += 60.0             # KLa5 60 1/d higher: more aeration energy
    return closed_loop_ss, x1, DEFAULT_CLOSED_LOOP.vector(), d0, d1


def _numpy_terms(sim, x, op, d, cost, t_d=None):
    u = sim.applied_inputs(x, op, d)[0]
    eff, und, _, _ = sim.model.streams(x[:N_PLANT_STATES], u, d)
    eff, und = np.asarray(eff).ravel(), np.asarray(und).ravel()
    r = cost_rates(eff[None, :N_COMP], eff[N_COMP], und[None, :N_COMP], u[2], u[0], u[1], u[None, 3:8], cost,
                   t_d=t_d)
    return {k: float(np.ravel(v)[0]) for k, v in r.items()}


@pytest.mark.parametrize("price", [0.1, 0.0952])  # 0.0952: where price x (trapezoid of kWh) rounds otherwise
@pytest.mark.parametrize("form", ["consistent", "authors_fines_div10"])
def test_a_flat_tariff_gives_the_step_cost_of_the_flat_price_to_the_last_bit(sim, ends, form, price):
    import dataclasses
    x0, x1, op, d0, d1 = ends
    cost = dataclasses.replace(CostParameters.of_form(form), price_energy_EUR_kWh=price)
    today = np.asarray(step_cost_function(cost_rate_function(sim, cost))(x0, x1, op, d0, d1, DT)).ravel()
    flat = dataclasses.replace(cost, price_energy_EUR_kWh=None, tariff=Flat(price))
    for c in (cost, flat):
        out = StepCost(c)(sim, x0, x1, op, d0, d1, DT, t_d=0.3)
        assert [out[k] for k in StepCost.TERMS] == today.tolist()     # bit for bit
    assert flat.price_energy_EUR_kWh is None and flat.flat_price_EUR_kWh == price


def test_a_price_step_inside_an_interval_is_charged_exactly(sim, ends):
    x0, x1, op, d0, d1 = ends
    cost = CostParameters(tariff=NIGHT_DAY)
    t0 = 6.0 / 24                                             # the step 6:00-6:15; the price changes at 6:06
    flat = CostParameters()
    e0 = _numpy_terms(sim, x0, op, d0, flat)
    e1 = _numpy_terms(sim, x1, op, d1, flat)
    E0, E1 = e0["energy_kWh_d"], e1["energy_kWh_d"]
    assert abs(E1 - E0) > 0.05 * E0
    # by hand: the power is linear in s = (t - t0)/dt, P(s) = E0 + (E1 - E0) s; its integral is
    # F(s) = E0 s + (E1 - E0) s^2/2; 0.06 EUR/kWh up to s* = 0.4 (6:06), then 0.12 EUR/kWh
    s_star = (6.1 - 6.0) / 0.25

    def F(s):
        return E0 * s + (E1 - E0) * s ** 2 / 2

    hand = DT * (0.06 * (F(s_star) - F(0)) + 0.12 * (F(1) - F(s_star)))
    out = StepCost(cost)(sim, x0, x1, op, d0, d1, DT, t_d=t0)
    assert out["energy_EUR"] == pytest.approx(hand, rel=1e-12)
    trapezoid = 0.5 * DT * np.array([[e0[k], e1[k]] for k in ("sludge_EUR_d", "fines_EUR_d")]).sum(axis=1)
    assert [out["sludge_EUR"], out["fines_EUR"]] == pytest.approx(trapezoid.tolist(), rel=1e-12)
    assert out["cost_EUR"] == pytest.approx(out["energy_EUR"] + out["sludge_EUR"] + out["fines_EUR"], rel=1e-15)
    assert out["energy_kWh"] == pytest.approx(0.5 * DT * (E0 + E1), rel=1e-12)
    # the rate at an instant charges the price then; a step within one band is the trapezoid at its price
    assert StepCost(cost).rates(sim, x1, op, d1, t_d=t0 + 0.5 / 24)[0] == pytest.approx(0.12 * E1, rel=1e-12)
    inside = StepCost(cost)(sim, x0, x1, op, d0, d1, DT, t_d=18 / 24)
    assert inside["energy_EUR"] == pytest.approx(0.30 * 0.5 * DT * (E0 + E1), rel=1e-12)


def test_step_weights_halve_one_price_and_split_at_a_change():
    assert step_weights(Flat(0.2), 3.0, DT) == (0.1, 0.1)
    w0, w1 = step_weights(NIGHT_DAY, 6.0 / 24, DT)             # 0.06 over s in [0, 0.4], 0.12 after
    assert w0 == pytest.approx(0.06 * (0.4 - 0.08) + 0.12 * (0.6 - 0.42), rel=1e-12)
    assert w1 == pytest.approx(0.06 * 0.08 + 0.12 * 0.42, rel=1e-12)
    assert step_weights(NIGHT_DAY, 17 / 24, DT) == pytest.approx((0.15, 0.15), rel=1e-12)   # starts on a change
    assert mean_price(NIGHT_DAY, 0.0, 1.0) == pytest.approx((8.1 * 0.06 + 10.9 * 0.12 + 5 * 0.30) / 24, rel=1e-12)


def test_time_of_use_bands_that_overlap_or_leave_hours_uncovered_are_refused_by_name():
    with pytest.raises(ValueError, match="band 'day' .* overlaps band 'night'"):
        TimeOfUse((Band("night", 0, 7, 0.1), Band("day", 6, 24, 0.2)))
    with pytest.raises(ValueError, match=r"no band covers the hours 7-8 h \(after band 'night', before band 'day'\)"):
        TimeOfUse((Band("night", 0, 7, 0.1), Band("day", 8, 24, 0.2)))
    with pytest.raises(ValueError, match=r"no band covers the hours 20-24 h \(after band 'day'\)"):
        TimeOfUse((Band("night", 0, 7, 0.1), Band("day", 7, 20, 0.2)))
    with pytest.raises(ValueError, match="Band 'x': end_h must be an hour of the day"):
        Band("x", 0, 25, 0.1)
    assert NIGHT_DAY.band_at(23.5 / 24).name == "off-peak" and NIGHT_DAY.band_at(5 + 1 / 24).name == "off-peak"
    assert NIGHT_DAY.price_at(np.array([0.0, 0.5, 0.75, 0.95])).tolist() == [0.06, 0.12, 0.30, 0.06]


def test_a_tariff_and_a_flat_price_together_are_refused():
    with pytest.raises(ValueError, match="price_energy_EUR_kWh=0.2 and tariff=Flat.* give one"):
        CostParameters(price_energy_EUR_kWh=0.2, tariff=Flat(0.1))
    with pytest.raises(ValueError, match="tariff must be None, Flat, TimeOfUse or PriceSeries"):
        CostParameters(tariff=0.1)
    assert "time-of-use tariff (off-peak 22-6.1 h 0.06" in CostParameters(tariff=NIGHT_DAY).describe()
    assert "energy 0.1 EUR/kWh" in CostParameters().describe()


def test_cost_terms_under_a_varying_tariff_need_a_price():
    z = np.zeros(13)
    with pytest.raises(ValueError, match="time-varying tariff .* give price_EUR_kWh"):
        cost_terms(z, 1.0, z, 1.0, 1.0, 1.0, np.zeros(5), CostParameters(tariff=NIGHT_DAY), None, None)


def test_the_default_cost_keeps_its_store_key_and_a_tariff_changes_it(tmp_path):
    from experiments.core.store import canonical_json, settings_key
    assert set(json.loads(canonical_json(CostParameters()))) == {
        "__type__", "price_energy_EUR_kWh", "price_sludge_EUR_kg", "fine_S_NH", "fine_N_tot", "form"}
    keys = {settings_key(c) for c in (CostParameters(), CostParameters(tariff=Flat(0.1)),
                                      CostParameters(tariff=NIGHT_DAY), CostParameters(tariff=day_ahead_2023()))}
    assert len(keys) == 4
    # a price file enters a key by its content, not by where it lies
    copy = tmp_path / "elsewhere.csv"
    shutil.copy(PRICES_DIR / "electricity_prices_2023.csv", copy)
    assert settings_key(CostParameters(tariff=PriceSeries(str(copy)))) == settings_key(
        CostParameters(tariff=day_ahead_2023()))
    copy.write_bytes(copy.read_bytes().replace(b"0,-5.17\r\n", b"0,-5.18\r\n", 1))
    assert settings_key(CostParameters(tariff=PriceSeries(str(copy)))) != settings_key(
        CostParameters(tariff=day_ahead_2023()))


def test_the_shipped_price_file_is_the_recorded_one_and_another_content_warns_naming_it(tmp_path, monkeypatch):
    shipped = PRICES_DIR / "electricity_prices_2023.csv"
    assert hashlib.sha256(shipped.read_bytes()).hexdigest() == SHIPPED_PRICE_FILES[shipped.name]
    tab = day_ahead_2023().table()
    assert (tab.prices_EUR_kWh.size, tab.dt_d, tab.end_d, tab.whole_days) == (35028, 1 / 96, 364.875, 364)
    assert tab.prices_EUR_kWh.min() == -0.5 and tab.prices_EUR_kWh.max() == pytest.approx(0.52427, rel=1e-15)
    assert tab.prices_EUR_kWh.mean() == pytest.approx(0.0952, abs=5e-5)           # the README's 95.2 EUR/MWh
    import plant.economics.tariff
    monkeypatch.setattr(plant.economics.tariff, "PRICES_DIR", tmp_path)
    edited = tmp_path / shipped.name
    edited.write_bytes(shipped.read_bytes().replace(b"0,-5.17\r\n", b"0,-5.18\r\n", 1))
    with pytest.warns(RuntimeWarning, match=f"price file {edited} differs from the file shipped"):
        PriceSeries(str(edited))


def _write(path, rows, bom=False, crlf=False):
    text = ("\r\n" if crlf else "\n").join(rows) + "\n"
    path.write_bytes(("\ufeff" if bom else "").encode() + text.encode())
    return path


def _hourly_rows(days=1, dt=1 / 96):
    n = int(round(days / dt))
    return [f"{k * dt:.7f},{10.0 * (1 + (k * dt * 24) // 1):g}" for k in range(n)]   # 10, 20, ... EUR/MWh by hour


@pytest.mark.parametrize("rows, line, message", [
    (["0,1", "0.0104166667,2", "0.03125,3"], 3, r"a gap: 0.0208333333 d after the previous row .*1 row\(s\) missing"),
    (["0,1", "0.0104166667,2", "0.0104166667,3"], 3, "does not increase"),
    (["0,1", "0.0104166667,abc"], 2, r"field 2 \(price\) is not a number: 'abc'"),
    (["0,1", "0.0104166667,nan"], 2, r"field 2 \(price\) is not finite"),
    (["0,1", "x,2"], 2, r"field 1 \(time\) is not a number"),
    (["0,1", "0.0104166667;2"], 2, "expected 2 comma-separated fields"),
    (["0,1", "0.3,2", "0.6,3"], 2, "does not divide a day"),
])
def test_a_broken_price_file_is_named_with_its_line(tmp_path, rows, line, message):
    path = _write(tmp_path / "prices.csv", ["# a comment"] + rows)
    with pytest.raises(PriceFileError, match=f"{path}:{line + 1}: .*{message}"):
        read_prices(path)
    with pytest.raises(PriceFileError, match="prices.csv"):
        PriceSeries(str(path))                                 # the settings refuse it, before any run
    with pytest.raises(PriceFileError, match="1 price row"):
        read_prices(_write(tmp_path / "one.csv", ["0,1"]))


def test_a_price_file_with_bom_and_crlf_is_read_on_its_grid_and_a_run_past_its_end_refused_or_wrapped(tmp_path):
    path = _write(tmp_path / "day.csv", _hourly_rows(), bom=True, crlf=True)
    tab = read_prices(path)
    assert (tab.t0_d, tab.dt_d, tab.end_d) == (0.0, 1 / 96, 1.0)
    series = PriceSeries(str(path))
    assert series.price_at(np.array([0.0, 1 / 96, 5.5 / 24, 23.99 / 24])).tolist() == [0.01, 0.01, 0.06, 0.24]
    series.check_span(0.0, 1.0)
    with pytest.raises(ValueError, match=r"day.csv has 96 rows, t = 0 to 1 d; the run needs prices up to t = 2 d: "
                                         r".*beyond_end='wrap'"):
        series.check_span(0.0, 2.0)
    with pytest.raises(ValueError, match="no price at t = 1.5 d"):
        series.price_at(1.5)
    wrapped = PriceSeries(str(path), beyond_end="wrap")
    with pytest.warns(RuntimeWarning, match=r"day.csv ends at t = 1 d; the run to t = 2 d repeats it every 1 whole"):
        wrapped.check_span(0.0, 2.0)
    assert wrapped.price_at(1 + 5.5 / 24) == 0.06
    # a day and a half: its own prices up to its end, then back by whole days (hours 0-35 cost 10-360 EUR/MWh)
    longer = PriceSeries(str(_write(tmp_path / "36h.csv", _hourly_rows(days=1.5))), beyond_end="wrap")
    assert longer.price_at(np.array([1.2, 1.6, 2.7, 1.5])).tolist() == pytest.approx([0.29, 0.15, 0.17, 0.13])
    assert [longer.price_at(t) for t in (1.2, 1.6, 2.7)] == pytest.approx([0.29, 0.15, 0.17])
    with pytest.raises(ValueError, match="less than the whole day that beyond_end='wrap' repeats"):
        PriceSeries(str(_write(tmp_path / "half.csv", _hourly_rows(days=0.5))), beyond_end="wrap")
    with pytest.raises(ValueError, match="beyond_end must be one of"):
        PriceSeries(str(path), beyond_end="hold")


def test_a_run_longer_than_its_price_series_is_refused_before_the_first_step(sim, closed_loop_ss, tmp_path):
    from plant.simulation.contract import FixedOperation
    from plant.simulation.loop import simulate
    path = _write(tmp_path / "half_day.csv", _hourly_rows(days=0.5))
    inf = read_influent(PRICES_DIR.parent / "bsm1" / "dryinfluent.ascii")
    steps = []
    with pytest.raises(ValueError, match=r"half_day.csv has 48 rows, t = 0 to 0.5 d; the run needs prices up to "
                                         r"t = 0.520833 d"):
        simulate(sim, FixedOperation(DEFAULT_CLOSED_LOOP), inf, closed_loop_ss, n_steps=50,
                 step_summary=StepCost(CostParameters(tariff=PriceSeries(str(path)))),
                 on_step=lambda k, n: steps.append(k))
    assert steps == []


@pytest.fixture(scope="module")
def tou_day(sim, closed_loop_ss):
    """One dry day under the fixed default control with the night/day tariff, and under the flat price."""
    from plant.inputs.builtin_influent import builtin_influent
    from plant.simulation.contract import FixedOperation
    from plant.simulation.loop import simulate
    inf = builtin_influent(["dry"])
    return {name: simulate(sim, FixedOperation(DEFAULT_CLOSED_LOOP), inf, closed_loop_ss, n_steps=96,
                           step_summary=StepCost(cost))
            for name, cost in (("tou", CostParameters(tariff=NIGHT_DAY)), ("flat", CostParameters()))}


def test_the_mean_price_paid_is_the_bill_over_the_energy_and_weighs_the_dear_hours(tou_day):
    flat, tou = tou_day["flat"].steps, tou_day["tou"].steps
    assert mean_price_paid_EUR_kWh(flat) == pytest.approx(0.1, rel=1e-12)
    assert np.array_equal(flat["energy_kWh"], tou["energy_kWh"])           # the same plant, the same energy
    paid = mean_price_paid_EUR_kWh(tou)
    assert paid == pytest.approx(np.sum(tou["energy_EUR"]) / np.sum(tou["energy_kWh"]), rel=1e-15)
    assert 0.06 < paid < 0.30
    # the dry day's load peaks in the day: more energy in the dear hours than the time-mean price gives
    assert paid > mean_price(NIGHT_DAY, 0.0, 1.0)
    assert np.array_equal(flat["sludge_EUR"], tou["sludge_EUR"])
    with pytest.raises(ValueError, match="need 'energy_EUR' and 'energy_kWh'"):
        mean_price_paid_EUR_kWh({"energy_EUR": np.ones(3)})


def test_a_step_summary_without_t_d_still_runs(sim, closed_loop_ss):
    from plant.inputs.builtin_influent import builtin_influent
    from plant.simulation.contract import FixedOperation
    from plant.simulation.loop import simulate
    calls = []

    def summary(sim, x0, x1, op, d0, d1, dt):
        calls.append(dt)
        return {"dt_d": dt}

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = simulate(sim, FixedOperation(DEFAULT_CLOSED_LOOP), builtin_influent(["dry"]), closed_loop_ss,
                       n_steps=3, step_summary=summary)
    assert len(calls) == 3 and res.steps["dt_d"].tolist() == calls and calls[0] == pytest.approx(DT, rel=1e-12)


def test_a_run_past_the_end_of_its_price_series_is_refused_before_any_work(tmp_path, monkeypatch):
    from controllers.registry import spec
    from experiments.core import runs
    from plant.bsm1.simulator import PlantSetup
    from plant.inputs.scenarios import WeatherWeek
    path = _write(tmp_path / "day.csv", _hourly_rows(days=1))
    rs = runs.RunSettings(PlantSetup(), WeatherWeek("dry"), spec("fixed"),
                          CostParameters(tariff=PriceSeries(str(path))), days=2.0)
    monkeypatch.setattr(PlantSetup, "simulator", lambda self: pytest.fail("a simulator was built"))
    with pytest.raises(ValueError, match="day.csv has 96 rows, t = 0 to 1 d; the run needs prices up to t = 2 d"):
        runs.execute(rs)


def test_tariffs_survive_pickling_to_a_worker_with_their_key_and_prices(tmp_path):
    import pickle

    import plant.economics.tariff
    from experiments.core.store import settings_key
    for cost in (CostParameters(tariff=NIGHT_DAY), CostParameters(tariff=day_ahead_2023(beyond_end="wrap"))):
        back = pickle.loads(pickle.dumps(cost))
        plant.economics.tariff._TABLES.clear()  # a fresh process reads the file again
        assert back == cost and settings_key(back) == settings_key(cost)
        t = np.array([0.1, 0.77, 364.95])
        assert back.energy_tariff.price_at(t).tolist() == cost.energy_tariff.price_at(t).tolist()
