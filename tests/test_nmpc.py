"""Economic NMPC: the reduced model, feasible plans, economic sensitivity, soft constraints, forecasts,
fallback, warm start, the 24-h default, closed loop, bad input."""
import dataclasses

import numpy as np
import pytest

from controllers.nmpc import (
    FROZEN_INDICES,
    STATE_INDICES,
    EconomicNMPC,
    NMPCSettings,
    PerfectForecast,
    make_forecast,
    reduced_model,
)
from controllers.registry import ControllerContext, make
from plant.bsm1.layout import N_LAYERS, N_TANKS, reactor_index, settler_soluble_index
from plant.bsm1.steady_state import steady_state
from plant.economics.cost import CostParameters, Fine, StepCost
from plant.inputs.builtin_influent import builtin_influent
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
from plant.simulation.contract import FixedOperation, Observation
from plant.simulation.loop import simulate
from plant.units.components import N_COMP
from tests.helpers import observation

SHORT = NMPCSettings(horizon_d=0.5, forecast="perfect")  # 12 h, 1-h moves: quick to solve


@pytest.fixture(scope="module")
def scenario(sim):
    inf = builtin_influent(["dry", "dry"])
    xs = steady_state(sim, DEFAULT_CLOSED_LOOP.with_do_setpoint(1.5), inf.data.mean(axis=0))
    return inf, xs


def _obs(inf, xs, k=0):
    return observation(inf.t_d[k], state=xs, influent=inf.data[k])


def test_reduced_model_is_at_rest_at_a_steady_state_of_the_full_plant(sim, scenario):
    """At a full-plant steady state the settler solubles equal tank 5's, so the splitter is exact."""
    inf, xs = scenario
    d = inf.data.mean(axis=0)
    u = sim.applied_inputs(xs, DEFAULT_CLOSED_LOOP.with_do_setpoint(1.5).vector(), d)[0]
    from plant.instrumentation.loops import bsm1_nitrate_pi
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


def test_the_expanded_nlp_is_the_same_problem_with_the_same_plan(sim, scenario):
    inf, xs = scenario
    six_hours = dataclasses.replace(SHORT, horizon_d=0.25)
    plans = [EconomicNMPC(sim.model, six_hours, forecast=PerfectForecast(inf), expand=e).plan(_obs(inf, xs))
             for e in (False, True)]
    assert all(p["success"] for p in plans)
    # the same NLP differentiated as SX instead of MX: the round-off differs, and so may IPOPT's path from a
    # cold start (measured on a 12-h horizon: 43 and 49 iterations), but both end within its tolerance (1e-6
    # on the scaled NLP error) of the one optimum (measured: set-points 2.5e-6 g/m3 apart at most)
    np.testing.assert_allclose(plans[1]["setpoints_g_m3"], plans[0]["setpoints_g_m3"], atol=1e-5)
    assert plans[1]["predicted_cost_EUR"] == pytest.approx(plans[0]["predicted_cost_EUR"], rel=1e-7)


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
    res = simulate(sim, ctrl, inf, xs, n_steps=96, step_summary=StepCost(), oracle=True)
    return float(res.steps["cost_EUR"].sum()), res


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


# ----------------------------------------------------------------------------- soft constraints

def _ammonia_peak(xs, extra_g_m3):
    """The dry-day steady state with ``extra_g_m3`` more ammonia in every reactor and settler layer (as
    after a load peak): with the morning load arriving at 10:00, the effluent S_NH passes 4 g/m3 within
    hours even with the plan at full aeration."""
    x = np.array(xs, float)
    x[[reactor_index(t, "S_NH") for t in range(1, N_TANKS + 1)]] += extra_g_m3
    x[[settler_soluble_index(j, "S_NH") for j in range(N_LAYERS)]] += extra_g_m3
    return x


def _slacks(settings, res):
    """The plan's slacks per collocation element, columns (S_NH, N_tot) [g/m3]: the last 2 * n_elements
    entries of the decision vector."""
    n = settings.n_elements
    return res["w"][-2 * n:].reshape(n, 2)


def test_soft_constraint_slacks_equal_the_predicted_excess_over_the_effluent_limits(sim, scenario):
    """Per element the slack is the largest predicted excess over the limit at its collocation points
    (0 where the prediction stays below it): the slack is neither dropped, nor free, nor on the wrong limit."""
    inf, xs = scenario
    s = NMPCSettings(horizon_d=0.25, forecast="perfect")
    ctrl = EconomicNMPC(sim.model, s, forecast=PerfectForecast(inf))
    obs = Observation.from_state(inf.t_d[40], _ammonia_peak(xs, 2.0), inf.data[40], "dry", None)   # 10:00
    res = ctrl.plan(obs)
    assert res["success"], res["status"]
    pred = ctrl.predicted(obs, res)
    sl = _slacks(s, res)
    cost = CostParameters()
    for col, key, limit in ((0, "S_NH_e", cost.fine_S_NH.limit), (1, "N_tot_e", cost.fine_N_tot.limit)):
        excess = np.maximum(0.0, pred[key].reshape(s.n_elements, s.degree).max(axis=1) - limit)
        assert excess.max() > 1.0 and np.any(excess == 0.0), key   # the peak and the time before it
        np.testing.assert_allclose(sl[:, col], excess, atol=1e-4, err_msg=key)


def test_a_dearer_ammonia_slack_buys_more_aeration_at_the_peak(sim, scenario):
    """slack_weight at its minimum (1) vs 20: the price of the soft constraints changes the plan."""
    inf, xs = scenario
    obs = Observation.from_state(inf.t_d[40], _ammonia_peak(xs, 3.0), inf.data[40], "dry", None)
    out = {}
    for weight in (1.0, 20.0):
        s = NMPCSettings(horizon_d=0.125, forecast="perfect", slack_weight=weight)
        ctrl = EconomicNMPC(sim.model, s, forecast=PerfectForecast(inf))
        res = ctrl.plan(obs)
        assert res["success"], res["status"]
        out[weight] = res["setpoints_g_m3"], ctrl.predicted(obs, res)["KLa5"].mean(), _slacks(s, res)[:, 0].sum()
    (sp_cheap, kla_cheap, nh_cheap), (sp_dear, kla_dear, nh_dear) = out[1.0], out[20.0]
    assert np.abs(sp_dear - sp_cheap).max() > 0.5                  # g/m3: a different plan
    assert kla_dear > 1.2 * kla_cheap                               # more aeration ...
    assert nh_dear < 0.8 * nh_cheap                                 # ... for less ammonia above the limit


# ----------------------------------------------------------------------------- forecasts

def test_diurnal_forecast_is_the_builtin_dry_day_at_the_same_time_of_day():
    dry = builtin_influent(["dry"])
    fc = make_forecast("diurnal")
    junk = np.full(dry.data.shape[1], -1.0)                         # the current sample plays no part
    k = np.array([0, 24, 40, 72, 95])                               # 00:00, 06:00, 10:00, 18:00, 23:45
    for days in (0.0, 1.0, 3.0):                                    # the same time of day on later days
        np.testing.assert_allclose(fc(5.3, junk, dry.t_d[k] + days), dry.data[k], rtol=1e-12, err_msg=days)
    six, eighteen = fc(0.0, junk, np.array([0.25, 1.25]))[:, N_COMP], dry.data[72, N_COMP]
    assert np.all(np.abs(six - eighteen) > 0.05 * eighteen)          # 12 h off is another time of day
    mid = fc(0.0, junk, dry.t_d[[40, 95]] + 2 + dry.dt_d / 2)       # between samples: linear, and periodic
    np.testing.assert_allclose(mid, (dry.data[[40, 95]] + dry.data[[41, 0]]) / 2, rtol=1e-12)


def test_persistence_forecast_holds_the_current_sample():
    inf = builtin_influent(["dry"])
    out = make_forecast("persistence")(0.5, inf.data[48], 0.5 + np.linspace(0, 1, 7))
    assert out.shape == (7, inf.data.shape[1])
    np.testing.assert_array_equal(out, np.tile(inf.data[48], (7, 1)))


def test_perfect_forecast_is_the_influent_itself_held_beyond_its_end():
    inf = builtin_influent(["dry", "rain"])
    fc = make_forecast("perfect", inf)
    now, current = inf.t_d[20], inf.data[20]                        # forecast times are absolute
    k = np.array([0, 30, 130, len(inf) - 1])
    np.testing.assert_allclose(fc(now, current, inf.t_d[k]), inf.data[k], rtol=1e-12)
    held = fc(now, current, inf.t_d[-1] + np.array([0.01, 0.5, 3.0]))
    np.testing.assert_array_equal(held, np.tile(inf.data[-1], (3, 1)))
    np.testing.assert_array_equal(fc(now, current, np.array([-0.5]))[0], inf.data[0])


def test_the_plan_sees_the_forecast_at_its_own_future_times(sim, scenario):
    """At 06:00 on day 2 the diurnal plan sees the dry day from 06:00 on (absolute times, not offsets)."""
    inf, xs = scenario
    s = NMPCSettings(horizon_d=0.125, forecast="diurnal")
    ctrl = EconomicNMPC(sim.model, s)
    obs = Observation.from_state(inf.t_d[120], xs, inf.data[120], "dry", None)                     # t = 1.25 d
    res = ctrl.plan(obs)
    t = ctrl.predicted(obs, res)["t_d"]
    assert t[0] > obs.t_d and t[-1] == pytest.approx(obs.t_d + s.horizon_d)
    dry = builtin_influent(["dry"])
    expected = np.column_stack([np.interp(t - 1.0, dry.t_d, dry.data[:, j], period=1.0)
                                for j in range(dry.data.shape[1])])
    np.testing.assert_allclose(res["influent_forecast"], expected, rtol=1e-12)


# ----------------------------------------------------------------------------- fallback and warm start

def _casadi_error(obs):
    raise RuntimeError("Error in Function::call for 'nmpc'\nInvalid_Number_Detected")


class _FailingSolver:
    """Wraps an IPOPT solver: it solves, but reports a failure (as a solve that ran out of time)."""

    def __init__(self, solver):
        self.solver = solver

    def __call__(self, **kwargs):
        return self.solver(**kwargs)

    def stats(self):
        return {**self.solver.stats(), "success": False, "return_status": "Maximum_CpuTime_Exceeded"}


def _recording_plans(ctrl):
    """Make ``ctrl.plan`` keep every result it returns (the list returned)."""
    plans, plan = [], ctrl.plan

    def recording(obs):
        plans.append(plan(obs))
        return plans[-1]
    ctrl.plan = recording
    return plans


def test_a_failed_solve_replays_the_previous_plan_at_the_current_time(sim, scenario, monkeypatch):
    inf, xs = scenario
    s = NMPCSettings(horizon_d=0.25, forecast="perfect")           # six 1-h moves
    ctrl = EconomicNMPC(sim.model, s, forecast=PerfectForecast(inf))
    plans = _recording_plans(ctrl)
    t0 = 36                                                         # the plan is made at 09:00
    op, info = ctrl.act(_obs(inf, xs, t0))
    assert not info["fallback"]
    moves = plans[0]["setpoints_g_m3"].copy()
    assert np.abs(np.diff(moves)).max() > 0.1                       # the moves differ: the index matters
    monkeypatch.setattr(ctrl, "_solver", _FailingSolver(ctrl._solver))
    monkeypatch.setattr(ctrl, "_warm_solver", _FailingSolver(ctrl._warm_solver))
    # 1 h later (the move boundary, in floating point 0.9999999999999991 moves), 2.25 h, 8 h (past the plan)
    for n, (k, move) in enumerate([(t0 + 4, 1), (t0 + 9, 2), (t0 + 32, 5)], start=1):
        op, info = ctrl.act(_obs(inf, xs, k))
        assert info["fallback"] and not info["solver_success"]
        assert info["DO_setpoint_g_m3"] == op.DO_setpoints_g_m3[2] == pytest.approx(moves[move]), k
        assert ctrl.n_fallbacks == info["n_fallbacks"] == n
        assert ctrl.failures[-1][:2] == (inf.t_d[k], "Maximum_CpuTime_Exceeded")
    # a CasADi evaluation error is a failure too, and still replays the first plan, not a failed one
    monkeypatch.setattr(ctrl, "plan", _casadi_error)
    op, info = ctrl.act(_obs(inf, xs, t0 + 6))
    assert info["DO_setpoint_g_m3"] == pytest.approx(moves[1]) and ctrl.n_fallbacks == 4
    assert ctrl.failures[-1][:2] == (inf.t_d[t0 + 6], "error: Invalid_Number_Detected")


def test_after_a_fallback_the_next_plan_counts_its_moves_from_the_setpoint_applied(sim, scenario):
    inf, xs = scenario
    s = NMPCSettings(horizon_d=0.25, forecast="perfect")
    ctrl = EconomicNMPC(sim.model, s, forecast=PerfectForecast(inf))
    ctrl.act(_obs(inf, xs, 36))
    solve = ctrl.plan
    ctrl.plan = _casadi_error
    _, failed = ctrl.act(_obs(inf, xs, 44))                         # 2 h on: replays the plan's third move
    ctrl.plan = solve
    _, info = ctrl.act(_obs(inf, xs, 45))
    assert not info["fallback"]
    # the same problem from the set-point applied: a new controller starts its moves from the state's DO
    x1 = np.array(xs, float)
    x1[reactor_index(5, "S_O")] = failed["DO_setpoint_g_m3"]
    cold = EconomicNMPC(sim.model, s, forecast=PerfectForecast(inf)).plan(_obs(inf, x1, 45))
    assert info["DO_setpoint_g_m3"] == pytest.approx(cold["setpoints_g_m3"][0], abs=1e-3)


@pytest.mark.parametrize("base_setpoint, bounds, expected", [
    (0.2, (0.5, 3.0), 0.5),         # below the set-point range: raised to its lower bound
    (2.0, (0.5, 1.5), 1.5),         # above it: lowered to its upper bound
    (1.2, (0.5, 3.0), 1.2),
])
def test_a_failed_first_solve_falls_back_to_the_clipped_base_setpoint(sim, scenario, base_setpoint, bounds,
                                                                      expected):
    inf, xs = scenario
    s = NMPCSettings(horizon_d=0.125, forecast="perfect", setpoint_min_g_m3=bounds[0], setpoint_max_g_m3=bounds[1])
    ctrl = EconomicNMPC(sim.model, s, forecast=PerfectForecast(inf),
                        base=DEFAULT_CLOSED_LOOP.with_do_setpoint(base_setpoint))
    ctrl.plan = _casadi_error
    op, info = ctrl.act(_obs(inf, xs))
    assert info["fallback"] and ctrl.n_fallbacks == 1
    assert op.DO_setpoints_g_m3[2] == info["DO_setpoint_g_m3"] == pytest.approx(expected)


class _CountingSolver:
    def __init__(self, solver):
        self.solver, self.calls = solver, 0

    def __call__(self, **kwargs):
        self.calls += 1
        return self.solver(**kwargs)

    def stats(self):
        return self.solver.stats()


def test_the_next_decision_is_warm_started_and_needs_fewer_iterations_than_a_cold_solve(sim, scenario):
    """The second decision (15 min later) goes to the warm solver, from the previous solution and
    multipliers, and finds the cold solve's plan in at most 70 % of its IPOPT iterations (at 05:00 the
    shifted guess matters most, at 15:00 the multipliers; measured: 9 vs 20 and 6 vs 10 iterations)."""
    inf, xs = scenario
    s = NMPCSettings(horizon_d=0.25, forecast="perfect")
    for k in (20, 60):
        ctrl = EconomicNMPC(sim.model, s, forecast=PerfectForecast(inf))
        cold_solver, warm_solver = _CountingSolver(ctrl._solver), _CountingSolver(ctrl._warm_solver)
        ctrl._solver, ctrl._warm_solver = cold_solver, warm_solver
        plans = _recording_plans(ctrl)
        ctrl.act(_obs(inf, xs, k))
        assert (cold_solver.calls, warm_solver.calls) == (1, 0)
        _, info = ctrl.act(_obs(inf, xs, k + 1))
        assert (cold_solver.calls, warm_solver.calls) == (1, 1) and not info["fallback"]
        # the same problem solved cold: a new controller (its move penalty starts from the state's DO,
        # so give that the first plan's set-point, which the warm problem starts from)
        x1 = np.array(xs, float)
        x1[reactor_index(5, "S_O")] = plans[0]["setpoints_g_m3"][0]
        cold = EconomicNMPC(sim.model, s, forecast=PerfectForecast(inf)).plan(_obs(inf, x1, k + 1))
        assert cold["success"], cold["status"]
        np.testing.assert_allclose(plans[1]["setpoints_g_m3"], cold["setpoints_g_m3"], atol=1e-4)
        assert info["iterations"] <= 0.7 * cold["iterations"], (k, info["iterations"], cold["iterations"])
    ctrl.reset()                                                    # a new episode starts cold again
    ctrl.act(_obs(inf, xs, k))
    assert (cold_solver.calls, warm_solver.calls) == (2, 1)


# ----------------------------------------------------------------------------- the default configuration

def test_the_default_24h_nmpc_makes_a_feasible_decision_within_bounds(sim, scenario):
    """NMPCSettings() as the registry builds it (24-h horizon, 1-h moves), one decision (~1-2 s)."""
    inf, xs = scenario
    ctrl = make("nmpc", context=ControllerContext.of_run(sim, inf))
    s = ctrl.settings
    assert s == NMPCSettings() and (s.horizon_d, s.n_moves) == (1.0, 24)
    plans = _recording_plans(ctrl)
    obs = _obs(inf, xs, 40)
    op, info = ctrl.act(obs)
    assert info["solver_success"] and not info["fallback"] and info["solve_time_s"] <= s.max_cpu_s
    sp = plans[0]["setpoints_g_m3"]
    tol = 1e-6                      # IPOPT relaxes bounds by 1e-8 relative (bound_relax_factor): 3.00000003
    assert sp.size == 24 and np.all(sp >= s.setpoint_min_g_m3 - tol) and np.all(sp <= s.setpoint_max_g_m3 + tol)
    assert op.DO_setpoints_g_m3[2] == pytest.approx(sp[0])
    pred = ctrl.predicted(obs, plans[0])
    assert pred["t_d"][-1] == pytest.approx(obs.t_d + 1.0)
    assert np.all(pred["KLa5"] >= -1e-6) and np.all(pred["KLa5"] <= s.kla_max_d + 1e-6)
    assert np.all(pred["cost_rate"] > 0) and np.isfinite(info["predicted_cost_EUR"])


def test_under_a_time_of_use_tariff_the_plan_shifts_aeration_out_of_the_dear_hours(sim, scenario):
    """Hours 0-6 cheap, 6-12 dear: with the price over its horizon, the plan aerates more in the
    cheap hours than in the dear ones, and more than the flat-price plan does there."""
    from plant.economics.tariff import Band, TimeOfUse
    inf, xs = scenario
    tou = CostParameters(tariff=TimeOfUse((Band("night", 18, 6, 0.02), Band("day", 6, 18, 0.5))))
    priced = EconomicNMPC(sim.model, SHORT, cost=tou, forecast=PerfectForecast(inf))
    res = priced.plan(_obs(inf, xs))
    assert res["success"], res["status"]
    kla = priced.predicted(_obs(inf, xs), res)["KLa5"]
    n = kla.size // 2                                               # collocation times of hours 0-6 and 6-12
    assert kla[:n].mean() > 1.2 * kla[n:].mean()
    assert res["influent_forecast"].shape[1] == 15                  # the price is part of what the plan sees
    np.testing.assert_allclose(res["influent_forecast"][:, 14], np.where(priced._times * 24 < 6, 0.02, 0.5))
    flat = EconomicNMPC(sim.model, SHORT, forecast=PerfectForecast(inf))
    res_flat = flat.plan(_obs(inf, xs))
    assert res_flat["influent_forecast"].shape[1] == 14             # a flat price: the NLP as before
    kla_flat = flat.predicted(_obs(inf, xs), res_flat)["KLa5"]
    assert kla[n:].mean() < kla_flat[n:].mean()


MULTI = dataclasses.replace(SHORT, handles=("DO3", "DO4", "DO5", "Q_a"))


def test_the_nmpc_on_every_handle_plans_each_within_its_bounds_and_sets_only_what_it_declares(sim, scenario):
    """The DO set-points of tanks 3-5 and Q_a planned together (expanded NLP): every move within its
    bounds, the decision a DO loop in each tank and Q_a by hand (the nitrate loop off)."""
    inf, xs = scenario
    ctrl = EconomicNMPC(sim.model, MULTI, forecast=PerfectForecast(inf), expand=True)
    assert ctrl.handles == ("DO3", "DO4", "DO5", "Q_a")
    res = ctrl.plan(_obs(inf, xs))
    assert res["success"], res["status"]
    moves = res["setpoints_g_m3"].reshape(-1, 4)
    assert moves.shape == (MULTI.n_moves, 4)
    tol = 1e-6
    do = moves[:, :3]
    assert np.all(do >= MULTI.setpoint_min_g_m3 - tol) and np.all(do <= MULTI.setpoint_max_g_m3 + tol)
    assert np.all(moves[:, 3] >= MULTI.q_a_min_m3_d - 1e-3) and np.all(moves[:, 3] <= MULTI.q_a_max_m3_d + 1e-3)
    op = ctrl.operation_of(moves[0])
    assert op.DO_setpoints_g_m3 == pytest.approx(tuple(moves[0, :3]))
    assert op.NO_setpoint_g_m3 is None and op.Q_a_m3_d == pytest.approx(moves[0, 3])
    pred = ctrl.predicted(_obs(inf, xs), res)
    assert {"KLa3", "KLa4", "KLa5"} <= set(pred) and pred["setpoint_g_m3"].shape[1] == 4
    assert all(np.all(pred[k] >= -1e-6) and np.all(pred[k] <= MULTI.kla_max_d + 1e-6) for k in ("KLa3", "KLa4", "KLa5"))


def test_under_a_time_of_use_tariff_the_plan_on_every_handle_moves_aeration_into_the_cheap_hours(sim, scenario):
    """Hours 0-6 cheap, 6-12 dear: the plan on the DO of tanks 3-5 and Q_a aerates the three tanks more in
    the cheap hours than in the dear ones, and less in the dear hours than its flat-price plan."""
    from plant.economics.tariff import Band, TimeOfUse
    inf, xs = scenario
    tou = CostParameters(tariff=TimeOfUse((Band("night", 18, 6, 0.02), Band("day", 6, 18, 0.5))))
    plans = {}
    for name, cost in (("tou", tou), ("flat", CostParameters())):
        ctrl = EconomicNMPC(sim.model, MULTI, cost=cost, forecast=PerfectForecast(inf), expand=True)
        res = ctrl.plan(_obs(inf, xs))
        assert res["success"], res["status"]
        pred = ctrl.predicted(_obs(inf, xs), res)
        plans[name] = pred["KLa3"] + pred["KLa4"] + pred["KLa5"]
    kla = plans["tou"]
    n = kla.size // 2                                               # collocation times of hours 0-6 and 6-12
    assert kla[:n].mean() > 1.2 * kla[n:].mean()
    assert kla[n:].mean() < plans["flat"][n:].mean()
