"""Weather process, operation cost in EUR, and the rule-based operator."""
import numpy as np
import pytest

from controllers.operator import Operator, with_setpoints
from plant.bsm1.layout import N_PLANT_STATES
from plant.bsm1.system import SYSTEM_STATE_INDEX
from plant.economics.cost import COST_FORMS, CostParameters, Fine, StepCost, cost_rates, cost_shares, fine_rate
from plant.inputs.builtin_influent import builtin_influent
from plant.inputs.influent import OFFICIAL_DATA_DIR, read_influent
from plant.inputs.weather import WeatherSettings, daily_weather, weather_blocks, weather_influent
from plant.units.components import IDX, N_COMP
from tests.helpers import observation

WEATHERS = ("dry", "rain", "storm")


def _within_binomial(count, n, p, z=4.5):
    """count of n draws is within z standard deviations of n p (a 4.5-sigma miss: about 1 in 150000)."""
    return abs(count / n - p) <= z * np.sqrt(p * (1 - p) / n) + 1e-12


def test_default_weather_is_70_20_10_and_the_seed_fixes_the_sequence():
    a = weather_blocks(5000, seed=3)
    assert a == weather_blocks(5000, seed=3)
    assert a != weather_blocks(5000, seed=4)
    for w, p in zip(WEATHERS, (0.7, 0.2, 0.1), strict=True):
        assert _within_binomial(a.count(w), len(a), p), w


@pytest.mark.parametrize("block_days", [1, 3])
def test_block_frequencies_follow_non_default_probabilities(block_days):
    settings = WeatherSettings(p_dry=0.2, p_rain=0.5, p_storm=0.3, block_days=block_days)
    n_days = 20000 * block_days - (block_days - 1)  # the last block only partly covered
    blocks = weather_blocks(n_days, settings, seed=5)
    assert len(blocks) == 20000  # ceil(n_days / block_days)
    for w, p in zip(WEATHERS, (0.2, 0.5, 0.3), strict=True):
        assert _within_binomial(blocks.count(w), len(blocks), p), w


def test_blocks_are_independent_draws():
    """Whatever the previous block, the next one is rain with p_rain (and so on): no persistence."""
    settings = WeatherSettings(p_dry=0.2, p_rain=0.5, p_storm=0.3)
    blocks = weather_blocks(30000, settings, seed=6)
    for prev in WEATHERS:
        after = [b for a, b in zip(blocks[:-1], blocks[1:], strict=True) if a == prev]
        assert len(after) > 4000
        for w, p in zip(WEATHERS, settings.probabilities, strict=True):
            assert _within_binomial(after.count(w), len(after), p), (prev, w)


def test_daily_weather_repeats_each_block_for_its_days():
    settings = WeatherSettings(block_days=14)
    blocks = weather_blocks(60, settings, seed=1)
    days = daily_weather(60, settings, seed=1)
    assert len(blocks) == 5 and len(days) == 60
    assert days == [blocks[d // 14] for d in range(60)]
    assert len(set(blocks)) > 1  # the check above is not about a constant sequence


@pytest.mark.parametrize("kwargs, field", [
    (dict(p_dry=0.5), "sum to 1"), (dict(p_rain=-0.1, p_dry=0.9, p_storm=0.2), "p_rain"),
    (dict(block_days=0), "block_days"), (dict(block_days=1.5), "block_days"),
])
def test_bad_weather_settings_are_rejected(kwargs, field):
    with pytest.raises(ValueError, match=field):
        WeatherSettings(**kwargs)


def test_one_day_blocks_label_every_sample_and_only_wet_days_carry_extra_flow():
    inf = weather_influent(10, seed=2)
    days = daily_weather(10, seed=2)
    assert len(inf) == 960
    assert list(inf.weather) == [d for d in days for _ in range(96)]
    assert "rain" in days and "dry" in days
    extra = inf.Q - builtin_influent(["dry"] * 10).Q  # the same days, all dry
    for d, w in enumerate(days):
        mean = extra[96 * d:96 * d + 96].mean()
        if w == "rain":
            assert mean > 15000, d  # the 20000 m3/d plateau, ramps at its ends
        else:
            assert mean < 1000, d   # at most a ramp sample spilling over from a rain day


def _official(weather):
    return read_influent(OFFICIAL_DATA_DIR / f"{weather}influent.ascii", weather=weather)


def _days(extra, rule):
    """0-based days of a 14-day series of extra flow [m3/d] that satisfy ``rule(wet samples of the day)``."""
    wet = extra > 1000.0
    return {d for d in range(14) if rule(wet[96 * d:96 * d + 96], wet[96 * d - 1] if d else False)}


def _mostly_wet(day, before):
    return day.mean() > 0.5


def _event_starts(day, before):
    return bool(np.any(day[1:] & ~day[:-1]) or (day[0] and not before))


def _dry_all_day(extra, days):
    return all(np.all(np.abs(extra[96 * d:96 * d + 96]) < 1.0) for d in days)


def test_14_day_built_in_blocks_follow_the_day_pattern_of_the_official_files():
    settings = WeatherSettings(block_days=14)
    inf = weather_influent(70, settings, seed=8)
    blocks = inf.meta["weather_blocks"]
    assert blocks == ["dry", "storm", "dry", "rain", "rain"]  # seed 8: every weather
    extra = inf.Q - builtin_influent(["dry"] * 70).Q
    dry_file = _official("dry")
    official_extra = {w: _official(w).Q - dry_file.Q for w in ("rain", "storm")}
    # the official files: rain mostly on days 8 and 9 (t = 8.375-10.427 d), storms starting on days 8, 10
    assert _days(official_extra["rain"], _mostly_wet) == {8, 9}
    assert _days(official_extra["storm"], _event_starts) == {8, 10}
    week1, rain_tail, storm_tail = range(7), (11, 12, 13), (12, 13)
    assert _dry_all_day(official_extra["rain"], [*week1, *rain_tail])
    assert _dry_all_day(official_extra["storm"], [*week1, 7, 9, *storm_tail])
    for b, w in enumerate(blocks):
        part = slice(1344 * b, 1344 * (b + 1))
        e = extra[part]
        assert set(inf.weather[part]) == {w}  # every sample labelled with its block's weather
        if w == "dry":
            assert _dry_all_day(e, range(14)), b
        elif w == "rain":
            assert _days(e, _mostly_wet) == _days(official_extra["rain"], _mostly_wet), b
            assert _dry_all_day(e, [*week1, *rain_tail]), b
            assert e.sum() / 96 == pytest.approx(official_extra["rain"].sum() / 96, rel=0.02)  # rain volume, m3
        else:
            assert _days(e, _event_starts) == _days(official_extra["storm"], _event_starts), b
            assert _dry_all_day(e, [*week1, 7, 9, *storm_tail]), b


def test_14_day_blocks_from_the_official_files_are_those_files_sample_for_sample():
    settings = WeatherSettings(block_days=14)
    inf = weather_influent(56, settings, seed=8, official_dir=OFFICIAL_DATA_DIR)
    blocks = weather_blocks(56, settings, seed=8)
    assert blocks == ["dry", "storm", "dry", "rain"]
    assert len(inf) == 56 * 96
    np.testing.assert_allclose(np.diff(inf.t_d), 1 / 96, atol=1e-9)
    for b, w in enumerate(blocks):
        part = slice(1344 * b, 1344 * (b + 1))
        np.testing.assert_array_equal(inf.data[part], _official(w).data, err_msg=f"block {b} ({w})")
        assert set(inf.weather[part]) == {w}
    with pytest.raises(ValueError, match="block_days = 14"):
        weather_influent(28, WeatherSettings(block_days=1), official_dir=OFFICIAL_DATA_DIR)


def test_fine_on_both_sides_of_the_limit():
    f = Fine(da=4.0, b0=2.7, db=12.0, limit=4.0)
    Q = 1000.0  # m3/d, so the factor Q/1000 is 1
    assert fine_rate(3.0, Q, f) == pytest.approx(12.0)                # 4 * 3
    assert fine_rate(4.0, Q, f) == pytest.approx(16.0)                # at the limit: no jump yet
    assert fine_rate(4.5, Q, f) == pytest.approx(16.0 + 2.7 + 6.0)    # 4*4 + 2.7 + 12*0.5
    assert fine_rate(3.0, 2 * Q, f) == pytest.approx(24.0)


def _stream(**conc):
    c = np.zeros((1, 13))
    for name, v in conc.items():
        c[0, IDX[name]] = v
    return c


# effluent: TSS = 0.75 (X_I + X_BH) = 11.25 g/m3; N_tot = S_NH + S_ND + X_ND + 0.08 X_BH + 0.06 X_I + S_NO
#                                                       = S_NH + 0.5 + 0.4 + 0.4 + 0.6 + S_NO
# underflow: TSS = 0.75 (8000 + 400) = 6300 g/m3
UNDERFLOW = _stream(X_I=8000.0, X_S=400.0)
FLOWS = dict(Q_w=385.0, Q_a=55338.0, Q_r=18446.0)  # m3/d


def _effluent(S_NH, S_NO):
    return _stream(S_NH=S_NH, S_NO=S_NO, S_ND=0.5, X_ND=0.4, X_I=10.0, X_BH=5.0)


def _v(rates, key):
    """The one value of a cost_rates term (an array of one sample, or a scalar for flow-only terms)."""
    return float(np.asarray(rates[key]).ravel()[0])


def _rates(eff, Q_e, KLa, cost=None):
    return cost_rates(eff, Q_e, UNDERFLOW, FLOWS["Q_w"], FLOWS["Q_a"], FLOWS["Q_r"], np.array([KLa]), cost)


PUMPING_kWh_d = 0.004 * 55338 + 0.008 * 18446 + 0.05 * 385   # = 388.17


@pytest.mark.parametrize("case", ["below_both_limits", "above_both_limits_KLa_at_the_mixing_threshold"])
def test_cost_terms_against_hand_computation(case):
    if case == "below_both_limits":
        S_NH, S_NO, Q_e, KLa = 2.0, 10.0, 18000.0, (0, 0, 240, 240, 84)
        aeration = 8 / 1800 * 1333 * (240 + 240 + 84)               # S_O_sat / 1800 * sum V_k KLa_k, kWh/d
        mixing = 24 * 0.005 * (1000 + 1000)                         # tanks 1, 2 below KLa 20 1/d
        n_tot = 2 + 0.5 + 0.4 + 0.4 + 0.6 + 10                      # 13.9 < 18
        fines = 18.0 * (4 * 2.0 + 2.7 * n_tot)                      # Q_e/1000 * (da C) for both
    else:
        S_NH, S_NO, Q_e, KLa = 6.0, 15.0, 20000.0, (0, 30, 19.9, 20, 84)
        aeration = 8 / 1800 * (1000 * 30 + 1333 * (19.9 + 20 + 84))
        mixing = 24 * 0.005 * (1000 + 1333)                         # tanks 1 (0) and 3 (19.9), not 4 (20)
        n_tot = 6 + 0.5 + 0.4 + 0.4 + 0.6 + 15                      # 22.9 > 18
        fines = 20.0 * ((4 * 4 + 2.7 + 12 * (6 - 4))                # da L + b0 + db (C - L)
                        + (2.7 * 18 + 1.4 + 8.1 * (n_tot - 18)))
    energy = 0.1 * (aeration + PUMPING_kWh_d + mixing)
    sludge_kg_d = (6300 * 385 + 11.25 * Q_e) / 1000                 # (TSS_w Q_w + TSS_e Q_e) / 1000
    sludge = 0.5 * sludge_kg_d
    r = _rates(_effluent(S_NH, S_NO), Q_e, KLa)
    assert _v(r, "aeration_kWh_d") == pytest.approx(aeration)
    assert _v(r, "pumping_kWh_d") == pytest.approx(388.17)
    assert _v(r, "mixing_kWh_d") == pytest.approx(mixing)
    assert _v(r, "energy_EUR_d") == pytest.approx(energy)
    assert _v(r, "sludge_kg_d") == pytest.approx(sludge_kg_d)
    assert _v(r, "sludge_EUR_d") == pytest.approx(sludge)
    assert _v(r, "fines_EUR_d") == pytest.approx(fines)
    assert _v(r, "total_EUR_d") == pytest.approx(energy + sludge + fines)


def test_authors_agent_form_divides_the_fines_by_ten_with_the_n_tot_limit_at_12():
    a = _rates(_effluent(2.0, 10.0), 18000.0, (0, 0, 240, 240, 84), CostParameters.of_form("authors_fines_div10"))
    # N_tot 13.9 is above the authors' 12 g N/m3 (not above BSM1's 18): jump and steeper slope, all / 10
    n_tot_fine = 2.7 * 12 + 1.4 + 8.1 * (13.9 - 12)
    assert _v(a, "fines_EUR_d") == pytest.approx(18.0 * (4 * 2.0 + n_tot_fine) / 10)
    energy = 0.1 * (8 / 1800 * 1333 * 564 + PUMPING_kWh_d + 240)
    assert _v(a, "energy_EUR_d") == pytest.approx(energy)  # energy is the same in every form
    with pytest.raises(ValueError, match="authors_fines_div10"):  # the error lists the valid forms
        CostParameters(form="authors")
    with pytest.raises(ValueError, match="price_energy_EUR_kWh"):
        CostParameters(price_energy_EUR_kWh=-0.1)
    assert CostParameters.authors() == CostParameters.of_form("authors_fines_div10")


def test_authors_forms_charge_a_sludge_of_a_few_EUR_per_day_from_concentrations_over_1000():
    """The authors' models: SP = (TSS_w + TSS_e) / 1000 with TSS as concentrations [g SS/m3]
    (their public Modelica agent and operator models): 6.31125 'kg SS/d', 3.16 EUR/d -- three orders
    of magnitude below the consistent form's mass-flow sludge (about 1.2 kEUR/d at Q_w 385 m3/d)."""
    for form in ("authors_fines_div10", "authors_fines_undivided"):
        a = _rates(_effluent(2.0, 10.0), 18000.0, (0, 0, 240, 240, 84), CostParameters.of_form(form))
        assert _v(a, "sludge_kg_d") == pytest.approx((6300 + 11.25) / 1000)
        assert _v(a, "sludge_EUR_d") == pytest.approx(0.5 * 6.31125)
        assert 1.0 < _v(a, "sludge_EUR_d") < 10.0                     # a few EUR/d, not kEUR/d
    c = _rates(_effluent(2.0, 10.0), 18000.0, (0, 0, 240, 240, 84), CostParameters())
    assert _v(c, "sludge_EUR_d") > 300 * _v(a, "sludge_EUR_d")


def test_authors_operator_form_charges_the_fines_undivided():
    c = CostParameters.of_form("authors_fines_undivided")
    a = _rates(_effluent(2.0, 10.0), 18000.0, (0, 0, 240, 240, 84), c)
    energy = 0.1 * (8 / 1800 * 1333 * 564 + PUMPING_kWh_d + 240)
    fines = 18.0 * (4 * 2.0 + 2.7 * 12 + 1.4 + 8.1 * (13.9 - 12))
    assert c.fine_N_tot.limit == 12.0
    assert _v(a, "fines_EUR_d") == pytest.approx(fines)
    assert _v(a, "total_EUR_d") == pytest.approx(energy + 0.5 * 6.31125 + fines)


def test_in_the_authors_agent_form_energy_is_most_of_the_cost():
    """At a plant state inside the limits (NH4 2, N_tot 13.9 > 12), energy dominates the authors'
    agent form: about 70 % as the reference notes say (here 79 %: the N_tot fine of this state)."""
    a = _rates(_effluent(2.0, 10.0), 18000.0, (0, 0, 240, 240, 84), CostParameters.of_form("authors_fines_div10"))
    shares = cost_shares(_v(a, "energy_EUR_d"), _v(a, "sludge_EUR_d"), _v(a, "fines_EUR_d"))
    assert sum(shares.values()) == pytest.approx(1.0)
    assert 0.6 < shares["energy"] < 0.9 and shares["sludge"] < 0.01


def test_unknown_cost_form_names_the_valid_ones():
    with pytest.raises(ValueError, match="consistent.*authors_fines_div10.*authors_fines_undivided"):
        CostParameters.of_form("paper")


def _numpy_rates(sim, x, op, d, cost):
    """Cost rates [EUR/d] of system state x from the plant's streams, by ``cost_rates`` (numpy)."""
    u = sim.applied_inputs(x, op, d)[0]
    eff, und, _, _ = sim.model.streams(x[:N_PLANT_STATES], u, d)
    eff, und = np.asarray(eff).ravel(), np.asarray(und).ravel()
    r = cost_rates(eff[None, :N_COMP], eff[N_COMP], und[None, :N_COMP], u[2], u[0], u[1], u[None, 3:8], cost)
    return np.array([r[k][0] for k in ("energy_EUR_d", "sludge_EUR_d", "fines_EUR_d", "total_EUR_d")])


@pytest.mark.parametrize("cost", [CostParameters.of_form(f) for f in COST_FORMS], ids=list(COST_FORMS))
def test_step_cost_is_the_trapezoid_of_the_rates_at_start_and_end(sim, closed_loop_ss, bsm1_data, cost):
    from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
    d0 = read_influent(bsm1_data / "constinfluent.ascii").data[0]
    d1 = d0.copy()
    d1[N_COMP] *= 1.5                                        # more flow at the end of the step
    x0 = closed_loop_ss
    x1 = x0.copy()
    x1[SYSTEM_STATE_INDEX["settler.layer1.S_NH"]] += 6.0      # effluent NH4 above its limit
    x1[SYSTEM_STATE_INDEX["loop.I_DO5"]] += 60.0              # KLa5 60 1/d higher
    op = DEFAULT_CLOSED_LOOP.vector()
    dt = 1 / 96
    r0, r1 = _numpy_rates(sim, x0, op, d0, cost), _numpy_rates(sim, x1, op, d1, cost)
    assert np.all(np.abs(r1[[0, 2]] - r0[[0, 2]]) > 0.05 * np.abs(r0[[0, 2]]))  # energy and fines differ
    sc = StepCost(cost)
    out = sc(sim, x0, x1, op, d0, d1, dt)
    expected = 0.5 * (r0 + r1) * dt
    for i, key in enumerate(StepCost.TERMS):
        assert out[key] == pytest.approx(expected[i], rel=1e-9), key
    # the symbolic rates equal the numpy terms of cost_rates on the same samples
    assert sc.rates(sim, x1, op, d1) == pytest.approx(r1, rel=1e-12)
    assert out["energy_EUR"] > 0 and out["fines_EUR"] > 0 and out["sludge_EUR"] > 0


def _obs(weather):
    return observation(weather=weather)


@pytest.mark.parametrize("weather, sp", [("dry", 1.20), ("rain", 1.85), ("storm", 1.50)])
def test_operator_rule_on_every_weather(weather, sp):
    op, info = Operator().act(_obs(weather))
    assert op.DO_setpoints_g_m3 == (None, None, sp)
    assert op.NO_setpoint_g_m3 == 1.0
    assert info["DO_setpoint_g_m3"] == sp


@pytest.mark.parametrize("weather, sp", [("dry", 1.20), ("storm", 1.50)])
def test_the_operator_on_every_tank_sets_its_weather_setpoint_in_tanks_3_to_5_and_declares_them(weather, sp):
    from controllers.operator import OperatorSettings
    every = Operator(OperatorSettings(tanks=(5, 4, 3)))
    op, _ = every.act(_obs(weather))
    assert op.DO_setpoints_g_m3 == (sp, sp, sp) and op.NO_setpoint_g_m3 == 1.0
    assert every.handles == ("DO3", "DO4", "DO5") and Operator().handles == ("DO5",)
    with pytest.raises(ValueError, match=r"OperatorSettings.tanks must be \(5,\) or \(3, 4, 5\)"):
        OperatorSettings(tanks=(4, 5))


def test_operator_rejects_missing_or_unknown_weather():
    with pytest.raises(ValueError, match="no weather"):
        Operator().act(_obs(None))
    with pytest.raises(ValueError, match="unknown weather 'snow'"):
        Operator().act(_obs("snow"))
    with pytest.raises(ValueError, match="missing"):
        Operator({"dry": 1.0})
    assert with_setpoints(Operator(), dry=1.0).setpoints["dry"] == 1.0


def test_operator_switches_as_the_weather_changes(sim, closed_loop_ss):
    from plant.simulation.loop import simulate
    inf = weather_influent(3, seed=1)  # dry, storm, dry
    assert len(set(inf.weather)) == 2
    res = simulate(sim, Operator(), inf, closed_loop_ss)
    sp = res.operations[:-1, 10]  # DO set-point of tank 5
    expected = np.array([dict(dry=1.2, rain=1.85, storm=1.5)[w] for w in res.weather[:-1]])
    assert np.array_equal(sp, expected)
