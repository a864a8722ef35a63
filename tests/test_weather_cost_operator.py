"""Weather process, operation cost in EUR, and the rule-based operator."""
import numpy as np
import pytest

from controllers.base import Observation
from controllers.operator import Operator, with_setpoints
from plant.cost import CostParameters, Fine, StepCost, cost_rates, fine_rate
from plant.weather import WeatherSettings, daily_weather, weather_blocks, weather_influent


def test_weather_is_seeded_and_has_the_right_frequencies():
    a = weather_blocks(5000, seed=3)
    assert a == weather_blocks(5000, seed=3)
    assert a != weather_blocks(5000, seed=4)
    freq = {w: a.count(w) / len(a) for w in ("dry", "rain", "storm")}
    assert freq["dry"] == pytest.approx(0.7, abs=0.03)
    assert freq["rain"] == pytest.approx(0.2, abs=0.03)
    assert freq["storm"] == pytest.approx(0.1, abs=0.02)


def test_weather_blocks_of_14_days():
    days = daily_weather(60, WeatherSettings(block_days=14), seed=1)
    assert len(days) == 60
    for start in range(0, 56, 14):
        assert len(set(days[start:start + 14])) == 1


@pytest.mark.parametrize("kwargs, field", [
    (dict(p_dry=0.5), "sum to 1"), (dict(p_rain=-0.1, p_dry=0.9, p_storm=0.2), "p_rain"),
    (dict(block_days=0), "block_days"), (dict(block_days=1.5), "block_days"),
])
def test_bad_weather_settings_are_rejected(kwargs, field):
    with pytest.raises(ValueError, match=field):
        WeatherSettings(**kwargs)


def test_weather_influent_labels_every_sample():
    inf = weather_influent(10, seed=2)
    days = daily_weather(10, seed=2)
    assert len(inf) == 960
    assert [inf.weather[96 * d] for d in range(10)] == days
    rainy = [d for d, w in enumerate(days) if w == "rain"]
    dry = [d for d, w in enumerate(days) if w == "dry"]
    if rainy and dry:
        assert inf.Q[96 * rainy[0]:96 * rainy[0] + 96].mean() > inf.Q[96 * dry[0]:96 * dry[0] + 96].mean()


def test_weather_influent_from_official_files(bsm1_data):
    inf = weather_influent(28, WeatherSettings(block_days=14), seed=5, official_dir=bsm1_data)
    assert len(inf) == 28 * 96
    with pytest.raises(ValueError, match="block_days = 14"):
        weather_influent(28, WeatherSettings(block_days=1), official_dir=bsm1_data)


def test_fine_on_both_sides_of_the_limit():
    f = Fine(da=4.0, b0=2.7, db=12.0, limit=4.0)
    Q = 1000.0  # m3/d, so the factor Q/1000 is 1
    assert fine_rate(3.0, Q, f) == pytest.approx(12.0)                # 4 * 3
    assert fine_rate(4.0, Q, f) == pytest.approx(16.0)                # at the limit: no jump yet
    assert fine_rate(4.5, Q, f) == pytest.approx(16.0 + 2.7 + 6.0)    # 4*4 + 2.7 + 12*0.5
    assert fine_rate(3.0, 2 * Q, f) == pytest.approx(24.0)


def _sample(S_NH=2.0, S_NO=10.0, TSS_factor=1.0):
    eff = np.zeros((1, 13))
    eff[0, 9] = S_NH
    eff[0, 8] = S_NO
    eff[0, 2] = 10.0 * TSS_factor     # X_I -> TSS 7.5 g/m3
    und = np.zeros((1, 13))
    und[0, 2] = 8000.0                 # X_I -> TSS 6000 g/m3
    return eff, und


def test_cost_terms_against_hand_computation():
    eff, und = _sample()
    KLa = np.array([[0, 0, 240, 240, 84.0]])
    r = cost_rates(eff, 18000.0, und, 385.0, 55338.0, 18446.0, KLa)
    energy_kWh = 8 / 1800 * 1333 * 564 + (0.004 * 55338 + 0.008 * 18446 + 0.05 * 385) + 24 * 0.005 * 2000
    assert r["energy_EUR_d"][0] == pytest.approx(0.1 * energy_kWh)
    assert r["sludge_EUR_d"][0] == pytest.approx(0.5 * (6000 * 385 + 7.5 * 18000) / 1000)
    # S_NH 2 and N_tot = 2 + 10 + 0.06*10 = 12.6 both below their limits (4, 18)
    assert r["fines_EUR_d"][0] == pytest.approx(18.0 * (4 * 2.0 + 2.7 * 12.6))
    assert r["total_EUR_d"][0] == pytest.approx(r["energy_EUR_d"][0] + r["sludge_EUR_d"][0] + r["fines_EUR_d"][0])


def test_authors_form_differs_where_documented():
    eff, und = _sample()
    KLa = np.array([[0, 0, 240, 240, 84.0]])
    a = cost_rates(eff, 18000.0, und, 385.0, 55338.0, 18446.0, KLa, CostParameters.authors())
    assert a["sludge_kg_d"][0] == pytest.approx(6000 + 7.5)   # concentrations, not mass flows
    # N_tot 12.6 is above the authors' 12 g N/m3 limit: jump and steeper slope, all / 10
    n_tot = 2.7 * 12 + 1.4 + 8.1 * 0.6
    assert a["fines_EUR_d"][0] == pytest.approx(18.0 * (4 * 2.0 + n_tot) / 10)
    with pytest.raises(ValueError, match="form"):
        CostParameters(form="other")
    with pytest.raises(ValueError, match="price_energy_EUR_kWh"):
        CostParameters(price_energy_EUR_kWh=-0.1)


def test_step_cost_of_a_plant_step(sim, closed_loop_ss, bsm1_data):
    from plant.influent import read_influent
    from plant.system import DEFAULT_CLOSED_LOOP
    d = read_influent(bsm1_data / "constinfluent.ascii").data[0]
    sc = StepCost()
    op = DEFAULT_CLOSED_LOOP.vector()
    out = sc(sim, closed_loop_ss, closed_loop_ss, op, d, d, 1 / 96)
    rate = sc.rates(sim, closed_loop_ss, op, d)
    assert out["cost_EUR"] == pytest.approx(rate[3] / 96)
    assert out["energy_EUR"] > 0 and out["fines_EUR"] > 0 and out["sludge_EUR"] > 0
    # the symbolic rates equal the numpy terms of cost_rates on the same samples
    from plant.components import N_COMP, N_PLANT_STATES
    for form in (CostParameters(), CostParameters.authors()):
        u = sim.applied_inputs(closed_loop_ss, op, d)[0]
        eff, und, _, _ = sim.model.streams(closed_loop_ss[:N_PLANT_STATES], u, d)
        eff, und = np.asarray(eff).ravel(), np.asarray(und).ravel()
        ref = cost_rates(eff[None, :N_COMP], eff[N_COMP], und[None, :N_COMP], u[2], u[0], u[1],
                         u[None, 3:8], form)
        sym = StepCost(form).rates(sim, closed_loop_ss, op, d)
        for i, key in enumerate(("energy_EUR_d", "sludge_EUR_d", "fines_EUR_d", "total_EUR_d")):
            assert sym[i] == pytest.approx(ref[key][0], rel=1e-12), key


def _obs(weather):
    return Observation(0.0, np.zeros(149), np.zeros(14), weather)


@pytest.mark.parametrize("weather, sp", [("dry", 1.20), ("rain", 1.85), ("storm", 1.50)])
def test_operator_rule_on_every_weather(weather, sp):
    op, info = Operator().act(_obs(weather))
    assert op.DO_setpoints_g_m3 == (None, None, sp)
    assert op.NO_setpoint_g_m3 == 1.0
    assert info["DO_setpoint_g_m3"] == sp


def test_operator_rejects_missing_or_unknown_weather():
    with pytest.raises(ValueError, match="no weather"):
        Operator().act(_obs(None))
    with pytest.raises(ValueError, match="unknown weather 'snow'"):
        Operator().act(_obs("snow"))
    with pytest.raises(ValueError, match="missing"):
        Operator({"dry": 1.0})
    assert with_setpoints(Operator(), dry=1.0).setpoints["dry"] == 1.0


def test_operator_switches_as_the_weather_changes(sim, closed_loop_ss):
    from plant.simulate import simulate
    inf = weather_influent(3, seed=1)  # dry, storm, dry
    assert len(set(inf.weather)) == 2
    res = simulate(sim, Operator(), inf, closed_loop_ss)
    sp = res.operations[:-1, 10]  # DO set-point of tank 5
    expected = np.array([dict(dry=1.2, rain=1.85, storm=1.5)[w] for w in res.weather[:-1]])
    assert np.array_equal(sp, expected)
