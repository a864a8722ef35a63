"""Economic NMPC: the reduced model, feasible plans, economic sensitivity, closed loop, bad input."""
import dataclasses

import numpy as np
import pytest

from controllers.base import FixedOperation, Observation
from controllers.nmpc import FROZEN_INDICES, STATE_INDICES, EconomicNMPC, NMPCSettings, PerfectForecast, reduced_model
from plant.builtin_influent import builtin_influent
from plant.cost import CostParameters, Fine, StepCost
from plant.simulate import simulate
from plant.steady_state import steady_state
from plant.system import DEFAULT_CLOSED_LOOP

SHORT = NMPCSettings(horizon_d=0.5, forecast="perfect")  # 12 h, 1-h moves: quick to solve


@pytest.fixture(scope="module")
def scenario(sim):
    inf = builtin_influent(["dry", "dry"])
    xs = steady_state(sim, DEFAULT_CLOSED_LOOP.with_do_setpoint(1.5), inf.data.mean(axis=0))
    return inf, xs


def _obs(inf, xs, k=0):
    return Observation(inf.t_d[k], xs, inf.data[k], "dry", None)


def test_reduced_model_is_at_rest_at_a_steady_state_of_the_full_plant(sim, scenario):
    """At a full-plant steady state the settler solubles equal tank 5's, so the splitter is exact."""
    inf, xs = scenario
    d = inf.data.mean(axis=0)
    u = sim.applied_inputs(xs, DEFAULT_CLOSED_LOOP.with_do_setpoint(1.5).vector(), d)[0]
    from plant.loops import bsm1_nitrate_pi
    fn = reduced_model(sim.model, CostParameters(), 0.1, (bsm1_nitrate_pi(), 1.0))
    z = np.r_[xs[list(STATE_INDICES)], xs[145 + 3]]          # with the nitrate loop's integral
    dz, rate, snh, ntot, qe, kla = fn(z, 1.5, xs[list(FROZEN_INDICES)], u, d)
    assert np.abs(np.asarray(dz)).max() < 1e-5
    assert float(kla) == pytest.approx(u[7], rel=1e-6)      # the KLa5 the DO loop settled at


def test_plan_is_feasible_and_within_bounds(sim, scenario):
    inf, xs = scenario
    ctrl = EconomicNMPC(sim.model, SHORT, forecast=PerfectForecast(inf))
    res = ctrl.plan(_obs(inf, xs))
    assert res["success"], res["status"]
    sp = res["setpoints_g_m3"]
    assert sp.size == 12
    assert np.all(sp >= SHORT.setpoint_min_g_m3 - 1e-8) and np.all(sp <= SHORT.setpoint_max_g_m3 + 1e-8)
    pred = ctrl.predicted(_obs(inf, xs), res)
    assert np.all(pred["KLa5"] >= -1e-6) and np.all(pred["KLa5"] <= 360 + 1e-6)
    assert np.all(pred["cost_rate"] > 0)


def _mean_kla(sim, inf, xs, cost):
    ctrl = EconomicNMPC(sim.model, SHORT, cost=cost, forecast=PerfectForecast(inf))
    res = ctrl.plan(_obs(inf, xs, 40))
    assert res["success"], res["status"]
    return ctrl.predicted(_obs(inf, xs, 40), res)["KLa5"].mean()


def test_dearer_electricity_means_less_aeration(sim, scenario):
    inf, xs = scenario
    base = _mean_kla(sim, inf, xs, CostParameters())
    dear = _mean_kla(sim, inf, xs, CostParameters(price_energy_EUR_kWh=0.5))
    assert dear < 0.97 * base          # "less": by more than numerical noise


def test_a_tighter_ammonia_limit_means_more_aeration(sim, scenario):
    inf, xs = scenario
    base = _mean_kla(sim, inf, xs, CostParameters())
    tight = _mean_kla(sim, inf, xs, CostParameters(fine_S_NH=Fine(da=4.0, b0=2.7, db=12.0, limit=1.0)))
    assert tight > 1.03 * base


def _day_cost(sim, ctrl, inf, xs):
    sc = StepCost(record=True)
    res = simulate(sim, ctrl, inf, xs, n_steps=96, step_summary=sc)
    return float(sc.recorded()[:, 3].sum()), res


def test_beats_the_fixed_bsm1_setpoint_on_a_day_with_perfect_forecast(sim, scenario):
    inf, xs = scenario
    nmpc = EconomicNMPC(sim.model, SHORT, forecast=PerfectForecast(inf))
    cost_nmpc, res = _day_cost(sim, nmpc, inf, xs)
    cost_fixed, _ = _day_cost(sim, FixedOperation(DEFAULT_CLOSED_LOOP), inf, xs)
    assert nmpc.n_fallbacks == 0
    assert cost_nmpc < cost_fixed - 10.0            # EUR over the day
    assert np.all(np.isfinite(res.infos["solve_time_s"]))


def test_a_failed_solve_falls_back_and_is_reported(sim, scenario):
    inf, xs = scenario
    ctrl = EconomicNMPC(sim.model, dataclasses.replace(SHORT, max_cpu_s=1e-6), forecast=PerfectForecast(inf))
    op, info = ctrl.act(_obs(inf, xs))
    assert info["fallback"] and ctrl.n_fallbacks == 1
    assert op.DO_setpoints_g_m3[2] == 2.0          # no plan yet: the base operation's set-point
    t, status, active = ctrl.failures[0]
    assert t == inf.t_d[0] and status and "moves" in active


@pytest.mark.parametrize("kwargs, message", [
    (dict(horizon_d=1 / 48), "at least one move"),
    (dict(move_d=1 / 200), "at least one decision interval"),
    (dict(forecast="oracle"), "forecast"),
    (dict(setpoint_min_g_m3=2.0, setpoint_max_g_m3=1.0), "setpoint_min"),
])
def test_infeasible_settings_are_rejected(kwargs, message):
    with pytest.raises(ValueError, match=message):
        NMPCSettings(**kwargs)


def test_negative_prices_and_limits_are_rejected():
    with pytest.raises(ValueError, match="price_energy_EUR_kWh"):
        CostParameters(price_energy_EUR_kWh=-0.1)
    with pytest.raises(ValueError, match="limit"):
        Fine(da=1.0, b0=1.0, db=1.0, limit=-1.0)


def test_perfect_forecast_needs_the_influent(sim):
    with pytest.raises(ValueError, match="perfect"):
        EconomicNMPC(sim.model, NMPCSettings(forecast="perfect"))


@pytest.mark.slow
def test_default_nmpc_beats_the_best_fixed_setpoints_over_a_day(sim):
    """The 24-h-horizon default, one built-in dry day from the BSM1 default steady state (~1 min)."""
    inf = builtin_influent(["dry", "dry"])
    xs = steady_state(sim, DEFAULT_CLOSED_LOOP, inf.data[:96].mean(axis=0))
    nmpc = EconomicNMPC(sim.model, NMPCSettings(forecast="perfect"), forecast=PerfectForecast(inf))
    cost_nmpc, res = _day_cost(sim, nmpc, inf, xs)
    for sp in (1.2, 1.85, 2.0):
        cost_fixed, _ = _day_cost(sim, FixedOperation(DEFAULT_CLOSED_LOOP.with_do_setpoint(sp)), inf, xs)
        assert cost_nmpc < cost_fixed - 20.0, sp
    assert nmpc.n_fallbacks == 0 and np.all(np.isfinite(res.infos["solve_time_s"]))
