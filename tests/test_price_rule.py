"""The price-rule baseline: DO set-point low in each day's dearest hours, high in its cheapest."""
import numpy as np
import pytest

from controllers.price_rule import PriceRule, PriceRuleSettings, hour_classes
from controllers.registry import ControllerContext, make
from plant.economics.cost import CostParameters, StepCost, mean_price_paid_EUR_kWh
from plant.economics.tariff import Band, Flat, TimeOfUse, day_ahead_2023
from plant.simulation.contract import Observation

TOU = TimeOfUse((Band("off-peak", 22, 6, 0.06), Band("shoulder", 6, 17, 0.12), Band("peak", 17, 22, 0.30)))


@pytest.mark.parametrize("change, message", [
    ({"share": 0.6}, r"share must be a fraction of the day's hours in \(0, 0.5\]"),
    ({"share": 0.0}, "share must be"),
    ({"low_g_m3": 0.0}, r"low_g_m3 must be in \(0, 8\] g O2/m3"),
    ({"low_g_m3": 2.2}, "need low_g_m3 <= normal_g_m3 <= high_g_m3"),
])
def test_bad_price_rule_settings_are_refused_by_name(change, message):
    with pytest.raises(ValueError, match=message):
        PriceRuleSettings(**change)
    with pytest.raises(ValueError, match="needs the run's tariff"):
        PriceRule(PriceRuleSettings(), tariff=None)


def test_the_dearest_and_cheapest_hours_of_a_time_of_use_day_and_no_hour_of_a_flat_one():
    third = hour_classes(TOU, 3, 1 / 3)                         # 8 hours each way
    assert np.flatnonzero(third == 1).tolist() == [17, 18, 19, 20, 21]            # the 5 peak hours
    assert np.flatnonzero(third == -1).tolist() == [0, 1, 2, 3, 4, 5, 22, 23]     # the 8 off-peak hours
    # 6 hours each way: the 8 tied off-peak hours straddle the boundary, so none is counted cheap
    assert np.flatnonzero(hour_classes(TOU, 3, 0.25) == -1).tolist() == []
    assert not hour_classes(Flat(0.1), 0, 0.5).any()


def test_the_rule_reads_the_runs_tariff_from_the_registry_context():
    ctrl = make("price_rule", context=ControllerContext(cost=CostParameters(tariff=TOU)), share=1 / 3)
    obs = [Observation.from_state(t, np.zeros(149), np.zeros(14)) for t in (2 + 18.5 / 24, 2 + 12 / 24, 2 + 3 / 24)]
    assert [ctrl.act(o)[1]["DO_setpoint_g_m3"] for o in obs] == [1.5, 2.0, 2.5]
    assert make("price_rule").act(obs[0])[1]["DO_setpoint_g_m3"] == 2.0          # no context: flat, normal


@pytest.fixture(scope="module")
def two_days(sim):
    """Two built-in dry days on the 2023 day-ahead prices (1-2 January): the price rule and a fixed
    DO set-point at the rule's normal one."""
    from plant.bsm1.steady_state import steady_state
    from plant.inputs.builtin_influent import builtin_influent
    from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
    from plant.simulation.loop import simulate
    inf = builtin_influent(["dry", "dry"])
    x0 = steady_state(sim, DEFAULT_CLOSED_LOOP, inf.data.mean(axis=0))
    cost = CostParameters(tariff=day_ahead_2023())
    ctx = ControllerContext(model=sim.model, influent=inf, cost=cost)
    return {name: simulate(sim, make(name, context=ctx, **kw), inf, x0, n_steps=192, step_summary=StepCost(cost))
            for name, kw in (("price_rule", {}), ("fixed", {"do_setpoint_g_m3": 2.0}))}


def test_on_day_ahead_prices_the_rule_lowers_the_setpoint_in_each_days_six_dearest_hours(two_days):
    res = two_days["price_rule"]
    hourly = day_ahead_2023().table().prices_EUR_kWh[:192:4].reshape(2, 24)     # each hour's four quarters
    sp = res.trace("DO5_setpoint_g_m3")[:-1].reshape(2, 24, 4)
    assert np.all(sp == sp[:, :, :1])                           # one set-point per hour
    for day in range(2):
        order = np.argsort(hourly[day])
        assert hourly[day][order[5]] < hourly[day][order[6]] and hourly[day][order[17]] < hourly[day][order[18]]
        assert sorted(np.flatnonzero(sp[day, :, 0] == 1.5)) == sorted(order[18:])   # the 6 dearest: low
        assert sorted(np.flatnonzero(sp[day, :, 0] == 2.5)) == sorted(order[:6])    # the 6 cheapest: high
        assert np.sum(sp[day, :, 0] == 2.0) == 12
    # the plant's DO follows: lower in the dear hours than in the cheap ones
    do5 = res.trace("tank5.S_O")[:-1].reshape(2, 24, 4).mean(axis=2)
    assert do5[sp[:, :, 0] == 1.5].mean() < 1.7 < 2.3 < do5[sp[:, :, 0] == 2.5].mean()


def test_the_rule_pays_a_lower_mean_price_than_the_fixed_setpoint(two_days):
    rule, fixed = (mean_price_paid_EUR_kWh(two_days[n].steps) for n in ("price_rule", "fixed"))
    assert rule < fixed
