"""The ammonium cascade of tank 5 (ABAC) as a local loop of the plant, its tuning and its controllers."""
import dataclasses

import numpy as np
import pytest

from controllers.abac import (
    ABAC_SENSORS,
    ABACTuningSettings,
    abac_operation,
    cascade_pi_from_step,
    fopdt_loop_metrics,
    tune_abac,
)
from controllers.registry import ControllerContext, make
from controllers.tuning import FOPDT
from plant.bsm1.layout import reactor_index
from plant.bsm1.simulator import PlantSetup
from plant.bsm1.system import NH4_CASCADE_STATE, build_system_functions, true_signal
from plant.inputs.influent import Influent, read_influent
from plant.instrumentation.loops import AmmoniaCascade, LocalLoops, PIParameters
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP, OP, Operation
from plant.simulation.contract import FixedOperation
from plant.simulation.loop import simulate
from plant.units.components import COMPONENTS

PI = PIParameters(K=5.0, Ti_d=0.0166, Tt_d=0.0083, offset=1.0, u_min=0.5, u_max=3.0)
CASCADE = AmmoniaCascade(PI, ff_gain_g_m3=2.0, ff_reference_load_kg_d=580.0)  # that of conftest's cascade_sim
NH5 = reactor_index(5, "S_NH")


@pytest.fixture(scope="module")
def const_row(bsm1_data):
    return read_influent(bsm1_data / "constinfluent.ascii").data[0]


def _system_state(names, x149, d, integral=0.0):
    """A system state of the layout ``names``: the plant and loop integrals of ``x149``, each sensor's
    filter at its true signal, each actuator at the KLa of the default closed loop's steady state."""
    xs = np.zeros(len(names))
    xs[:149] = x149[:149]
    for i, n in enumerate(names[149:], start=149):
        if n.startswith("sensor."):
            xs[i] = float(true_signal(n[len("sensor."):n.rindex(".")], x149, d))
        elif n.startswith("actuator."):
            xs[i] = 120.0
        elif n == NH4_CASCADE_STATE:
            xs[i] = integral
    return xs


def _sp5(fns, xs, op, d) -> float:
    return float(fns.do5_setpoint(xs, op.vector(), d))


@pytest.fixture(scope="module")
def ideal_fns(cascade_sim):
    assert cascade_sim.loops.nh4_tank5 == CASCADE
    return cascade_sim.functions


@pytest.fixture(scope="module")
def sensor_fns(sim):
    return build_system_functions(sim.model, LocalLoops(nh4_tank5=CASCADE), ABAC_SENSORS)


def test_the_cascade_is_a_last_state_only_where_the_plant_has_one(sim, ideal_fns, sensor_fns):
    assert len(sim.state_names) == 149 and NH4_CASCADE_STATE not in sim.state_names
    assert ideal_fns.state_names[-1] == NH4_CASCADE_STATE and len(ideal_fns.state_names) == 150
    assert sensor_fns.state_names[-1] == NH4_CASCADE_STATE


def test_with_the_cascade_off_the_do5_setpoint_is_the_operations(ideal_fns, closed_loop_ss, const_row):
    xs = _system_state(ideal_fns.state_names, closed_loop_ss, const_row, integral=0.7)
    op = DEFAULT_CLOSED_LOOP.with_do_setpoint(1.7)
    assert _sp5(ideal_fns, xs, op, const_row) == 1.7


def test_the_cascade_is_reverse_acting_pi_with_the_documented_output(ideal_fns, closed_loop_ss, const_row):
    xs = _system_state(ideal_fns.state_names, closed_loop_ss, const_row, integral=0.2)
    nh = closed_loop_ss[NH5]
    sp = nh + 0.1  # NH4 0.1 g N/m3 below its set-point: DO set-point 1 + 5 * (-0.1) + 0.2 = 0.7 g O2/m3
    assert _sp5(ideal_fns, xs, abac_operation(sp), const_row) == pytest.approx(PI.offset + PI.K * (nh - sp) + 0.2,
                                                                              abs=1e-12)
    assert PI.offset + PI.K * nh + 0.2 > PI.u_max
    assert _sp5(ideal_fns, xs, abac_operation(0.0), const_row) == PI.u_max       # far above: saturated at 3
    assert _sp5(ideal_fns, xs, abac_operation(nh + 5.0), const_row) == PI.u_min  # far below: saturated at 0.5


def test_the_cascade_reads_the_tank5_nh4_sensor_not_the_true_value(sensor_fns, closed_loop_ss, const_row):
    names = sensor_fns.state_names
    xs = _system_state(names, closed_loop_ss, const_row)
    op = abac_operation(float(closed_loop_ss[NH5]))
    base = _sp5(sensor_fns, xs, op, const_row)
    true_up = xs.copy()
    true_up[NH5] += 0.1                       # the true NH4 moves, the sensor has not seen it yet
    assert _sp5(sensor_fns, true_up, op, const_row) == base
    read_up = xs.copy()
    read_up[names.index("sensor.tank5.S_NH.8")] += 0.1  # the sensor's output (its last lag) reads 0.1 more
    assert _sp5(sensor_fns, read_up, op, const_row) == pytest.approx(base + PI.K * 0.1, abs=1e-9)


def test_without_a_sensor_the_cascade_reads_the_true_nh4(ideal_fns, closed_loop_ss, const_row):
    xs = _system_state(ideal_fns.state_names, closed_loop_ss, const_row)
    op = abac_operation(float(closed_loop_ss[NH5]))
    up = xs.copy()
    up[NH5] += 0.1
    assert _sp5(ideal_fns, up, op, const_row) - _sp5(ideal_fns, xs, op, const_row) == pytest.approx(0.5, abs=1e-9)


@pytest.mark.parametrize("load_factor", [0.8, 1.1])
def test_the_feedforward_adds_its_gain_times_the_relative_load_above_the_reference(ideal_fns, closed_loop_ss,
                                                                                  const_row, load_factor):
    d = const_row.copy()
    load_kg_d = CASCADE.ff_reference_load_kg_d * load_factor
    d[COMPONENTS.index("S_NH")] = 1000.0 * load_kg_d / d[-1]
    xs = _system_state(ideal_fns.state_names, closed_loop_ss, d)
    sp = float(closed_loop_ss[NH5])
    off = _sp5(ideal_fns, xs, abac_operation(sp), d)
    on = _sp5(ideal_fns, xs, abac_operation(sp, feedforward=True), d)
    # 2 g O2/m3 per unit of relative load: +0.2 g O2/m3 at 110 % of the reference, -0.4 at 80 %
    assert on - off == pytest.approx(2.0 * (load_factor - 1.0), abs=1e-9)
    assert np.sign(on - off) == np.sign(load_factor - 1.0)


def test_the_feedforward_reads_the_influent_sensors_where_the_plant_has_them(sensor_fns, closed_loop_ss, const_row):
    names = sensor_fns.state_names
    xs = _system_state(names, closed_loop_ss, const_row)
    op = abac_operation(float(closed_loop_ss[NH5]), feedforward=True)
    base = _sp5(sensor_fns, xs, op, const_row)
    d_up = const_row.copy()
    d_up[COMPONENTS.index("S_NH")] *= 1.5                 # the sensor has not seen the influent change yet
    assert _sp5(sensor_fns, xs, op, d_up) == base
    read_up = xs.copy()
    read_up[names.index("sensor.influent.S_NH.8")] *= 1.5
    load = const_row[-1] * const_row[COMPONENTS.index("S_NH")] / 1000.0 / CASCADE.ff_reference_load_kg_d
    assert _sp5(sensor_fns, read_up, op, const_row) - base == pytest.approx(2.0 * 0.5 * load, abs=1e-9)


@pytest.fixture(scope="module")
def windup_run(cascade_sim, closed_loop_ss, const_row):
    """6 h with an unreachable NH4 set-point (0.01 g N/m3: the cascade saturates at 3 g O2/m3), then 2 h
    at a reachable one (the NH4 of the start), on the constant influent."""
    sim = cascade_sim
    n1, n2 = 24, 8
    inf = Influent(np.arange(n1 + n2 + 1) / 96, np.tile(const_row, (n1 + n2 + 1, 1)))
    x0 = np.r_[closed_loop_ss, 0.0]
    low = simulate(sim, FixedOperation(abac_operation(0.01)), inf, x0, n_steps=n1)
    back = simulate(sim, FixedOperation(abac_operation(float(closed_loop_ss[NH5]))),
                    Influent(inf.t_d[n1:], inf.data[n1:]), low.final_state)
    return sim, low, back


def test_the_cascade_saturates_within_its_range_and_its_integral_stops_at_the_back_calculation_balance(windup_run):
    sim, low, back = windup_run
    sp = sim.do5_setpoints(low.states, low.operations, low.influent)
    assert sp.min() >= PI.u_min and sp.max() == PI.u_max
    assert np.all(sim.do5_setpoints(back.states, back.operations, back.influent) >= PI.u_min)
    # saturated with a steady error e, the integral settles where dI/dt = K/Ti e + (u_max - u_raw)/Tt = 0:
    # u_raw - u_max = Tt K e / Ti (an integral without anti-windup would grow by K/Ti e every day)
    e = low.trace("tank5.S_NH")[-1] - 0.01
    u_raw = PI.offset + PI.K * e + low.trace(NH4_CASCADE_STATE)[-1]
    assert u_raw - PI.u_max == pytest.approx(PI.Tt_d * PI.K * e / PI.Ti_d, rel=0.02)


def test_the_cascade_leaves_saturation_at_once_when_its_error_falls(windup_run):
    """At the switch the integral is u_max - offset - K e / 2 (the balance above, Tt = Ti / 2), so the output
    leaves the bound as soon as the error falls below half its saturated value; without anti-windup the
    integral would have grown by K/Ti e 6 h = 45 g O2/m3 and held the output at 3 for hours."""
    sim, low, back = windup_run
    assert sim.do5_setpoints(low.states, low.operations, low.influent)[-1] == PI.u_max
    sp = sim.do5_setpoints(back.states, back.operations, back.influent)
    assert np.all(sp < PI.u_max - 0.5)


def test_the_simc_tuning_is_that_of_the_fopdt_fitted_to_the_step():
    true = FOPDT(gain=0.3, tau_d=0.017, theta_d=0.006)
    t = np.linspace(0, 1 / 6, 241)
    s = ABACTuningSettings()
    model, pi = cascade_pi_from_step(t, true.step(t, s.do_step_g_m3), s)
    assert (model.gain, model.tau_d, model.theta_d) == pytest.approx((0.3, 0.017, 0.006), rel=1e-4)
    # SIMC, tau_c = theta: K = tau / (k 2 theta), Ti = min(tau, 8 theta), Tt = Ti / 2
    assert pi.K == pytest.approx(0.017 / (0.3 * 2 * 0.006), rel=1e-3)
    assert (pi.Ti_d, pi.Tt_d) == pytest.approx((0.017, 0.0085), rel=1e-3)
    assert (pi.offset, pi.u_min, pi.u_max) == (s.operating_do_g_m3, 0.5, 3.0)
    m = fopdt_loop_metrics(model, pi)
    assert 50 < m["phase_margin_deg"] < 70 and m["gain_margin"] > 2.5  # SIMC's tau_c = theta: PM ~ 60 deg, GM ~ 3


def test_a_step_the_fit_cannot_use_is_refused():
    t = np.linspace(0, 1 / 6, 241)
    with pytest.raises(ValueError, match="positive gain"):
        cascade_pi_from_step(t, -FOPDT(0.3, 0.017, 0.006).step(t, 0.25), ABACTuningSettings())


def test_an_operation_with_the_cascade_needs_the_tank5_do_loop_and_a_plant_with_the_cascade(sim, closed_loop_ss,
                                                                                         const_row):
    with pytest.raises(ValueError, match="tank-5 DO loop must be on"):
        Operation(NH_setpoint_g_m3=1.0)
    with pytest.raises(ValueError, match="NH_feedforward=True needs the ammonium cascade on"):
        dataclasses.replace(DEFAULT_CLOSED_LOOP, NH_feedforward=True)
    with pytest.raises(ValueError, match=r"NH_setpoint_g_m3 must be None or in \[0, 20\]"):
        abac_operation(-1.0)
    with pytest.raises(ValueError, match="this plant has none: give the PlantSetup's LocalLoops an nh4_tank5"):
        sim.step(closed_loop_ss, abac_operation(1.0).vector(), const_row, const_row, 1 / 96)
    with pytest.raises(ValueError, match="the plant has no ammonium cascade"):
        make("abac", context=ControllerContext(loops=LocalLoops()))
    op = abac_operation(1.5, feedforward=True).vector()
    assert (op[OP["NH5_setpoint_g_m3"]], op[OP["NH5_loop_on"]], op[OP["NH5_feedforward_on"]]) == (1.5, 1.0, 1.0)


def test_a_cascade_outside_the_do_range_is_refused():
    with pytest.raises(ValueError, match=r"must lie within \[0, 8\] g O2/m3"):
        AmmoniaCascade(dataclasses.replace(PI, u_max=9.0))
    with pytest.raises(ValueError, match="ff_reference_load_kg_d must be a finite number > 0"):
        AmmoniaCascade(PI, 1.0, 0.0)
    with pytest.raises(ValueError, match="LocalLoops.nh4_tank5 must be None"):
        LocalLoops(nh4_tank5=PI)


def test_the_new_operation_slots_leave_a_plant_without_the_cascade_bitwise_unchanged(sim, closed_loop_ss, const_row):
    """The NH5 slots are not in the system of a plant without the cascade: any value in them (the cascade
    off) gives the same run, to the last bit."""
    op = DEFAULT_CLOSED_LOOP.vector()
    other = op.copy()
    other[OP["NH5_setpoint_g_m3"]], other[OP["NH5_feedforward_on"]] = 7.0, 1.0
    x, y = closed_loop_ss, closed_loop_ss
    for _ in range(96):
        x = sim.step(x, op, const_row, const_row, 1 / 96)
        y = sim.step(y, other, const_row, const_row, 1 / 96)
    assert np.array_equal(x, y)
    assert sim.functions.do5_setpoint.sparsity_jac(1, 0).nnz() == 1  # only the DO5 set-point slot enters


@pytest.mark.slow
def test_tune_abac_on_the_plant_returns_the_simc_tuning_of_its_fitted_fopdt():
    tuning = tune_abac(PlantSetup(instrumentation=ABAC_SENSORS))
    s = ABACTuningSettings()
    fit = tuning.fopdt.step(tuning.t_d, s.do_step_g_m3)
    assert np.sqrt(np.mean((fit - tuning.dy_g_m3) ** 2)) < 0.05 * abs(tuning.dy_g_m3[-1])
    model, pi = cascade_pi_from_step(tuning.t_d, tuning.dy_g_m3, s)
    assert tuning.cascade.pi == pi and tuning.fopdt == model
    assert tuning.margins["phase_margin_deg"] > 45 and tuning.margins["gain_margin"] > 2
    assert tuning.cascade.ff_gain_g_m3 > 0  # more influent ammonium, more DO


# Where the target (AE below the default's, S_NH violation time no worse) is missed at the default NH4
# set-point (2.5 g N/m3) with the tuning of tune_abac on the plant with sensors, as
# `python -m experiments.abac_comparison` measures it (AE [kWh/d], S_NH violation [% of days 7-14]):
MISSES = {
    ("ideal", "dry", "abac"): "S_NH violation 17.26 -> 17.56 % (AE 3696.7 -> 3641.6)",
    ("ideal", "rain", "abac"): "AE 3669.6 -> 3691.1 kWh/d (S_NH violation 26.93 -> 24.70 %)",
    ("ideal", "rain", "abac_ff"): "AE 3669.6 -> 3696.5 kWh/d (S_NH violation 26.93 -> 24.11 %)",
    ("sensors", "dry", "abac"): "S_NH violation 17.26 -> 17.56 % (AE 3696.9 -> 3646.5)",
    ("sensors", "dry", "abac_ff"): "S_NH violation 17.26 -> 17.41 % (AE 3696.9 -> 3652.8)",
    ("sensors", "rain", "abac"): "AE 3669.7 -> 3694.2 kWh/d (S_NH violation 27.08 -> 25.00 %)",
    ("sensors", "rain", "abac_ff"): "AE 3669.7 -> 3700.4 kWh/d (S_NH violation 27.08 -> 24.55 %)",
    ("sensors", "storm", "abac"): "S_NH violation 26.79 -> 27.08 % (AE 3719.2 -> 3715.2)",
    ("sensors", "storm", "abac_ff"): "AE 3719.2 -> 3721.2 kWh/d (S_NH violation 26.79 -> 26.34 %)",
}


@pytest.fixture(scope="module")
def protocol():
    from controllers.abac import ABACSettings
    from experiments.abac_comparison import compare
    return compare(ABACSettings().nh4_setpoint_g_m3)


@pytest.mark.slow
@pytest.mark.parametrize("plant, weather, controller", [
    pytest.param(p, w, c, marks=[pytest.mark.xfail(strict=True, reason=MISSES[(p, w, c)])] if (p, w, c) in MISSES
                 else []) for p in ("ideal", "sensors") for w in ("dry", "rain", "storm") for c in ("abac", "abac_ff")])
def test_abac_lowers_the_aeration_energy_of_the_bsm1_default_with_no_more_snh_violation_time(protocol, plant, weather,
                                                                                           controller):
    default, abac = protocol[plant][weather]["default"], protocol[plant][weather][controller]
    assert abac["AE_kWh_d"] < default["AE_kWh_d"]
    assert abac["S_NH_violation_percent"] <= default["S_NH_violation_percent"]


def test_the_cascade_and_its_tuning_are_part_of_the_store_key():
    from experiments.core.store import settings_key
    plain = PlantSetup()
    with_cascade = PlantSetup(loops=LocalLoops(nh4_tank5=CASCADE))
    other_ff = PlantSetup(loops=LocalLoops(nh4_tank5=dataclasses.replace(CASCADE, ff_gain_g_m3=3.0)))
    keys = {settings_key(s) for s in (plain, with_cascade, other_ff)}
    assert len(keys) == 3
    assert settings_key(PlantSetup(loops=LocalLoops(nh4_tank5=dataclasses.replace(CASCADE)))) == \
        settings_key(with_cascade)


def test_a_run_with_the_cascade_saves_and_loads_with_its_integral_and_operation_slots(windup_run, tmp_path):
    from plant.simulation.result import SimulationResult
    _, low, _ = windup_run
    low.save(tmp_path / "run.npz")
    back = SimulationResult.load(tmp_path / "run.npz")
    assert np.array_equal(back.trace(NH4_CASCADE_STATE), low.trace(NH4_CASCADE_STATE))
    assert np.all(back.trace("NH5_loop_on") == 1.0) and np.all(back.trace("NH5_setpoint_g_m3") == 0.01)


@pytest.fixture(scope="module")
def every_tank_run(closed_loop_ss, const_row):
    """4 h of the cascade on tanks 3-5 (ideal sensors, interpreted) with an NH4 set-point 0.3 g N/m3
    below the start's: the cascade raises the one DO set-point it gives the three tanks."""
    from plant.bsm1.simulator import Simulator
    sim = Simulator(loops=LocalLoops(nh4_tank5=dataclasses.replace(CASCADE, tanks=(3, 4, 5))), jit=False)
    n = 16
    inf = Influent(np.arange(n + 1) / 96, np.tile(const_row, (n + 1, 1)))
    op = abac_operation(float(closed_loop_ss[NH5]) - 0.3, tanks=(3, 4, 5))
    return sim, simulate(sim, FixedOperation(op), inf, np.r_[closed_loop_ss, 0.0])


def test_the_cascade_on_tanks_3_to_5_gives_its_one_setpoint_to_the_do_loops_of_each(every_tank_run):
    sim, res = every_tank_run
    sp = sim.do5_setpoints(res.states, res.operations, res.influent)
    assert sp[-1] > sp[0] + 0.3                          # the cascade's output moved: the test sees it follow
    for tank in (3, 4, 5):                              # each tank's DO loop holds its tank at it
        do = res.trace(f"tank{tank}.S_O")
        assert abs(do[0] - sp[-1]) > 0.4 and do[-1] == pytest.approx(sp[-1], abs=0.05)
    assert FixedOperation(abac_operation(1.0, tanks=(3, 4, 5))).handles == ("DO3", "DO4", "DO5")


def test_the_abac_on_tanks_3_to_5_needs_a_plant_whose_cascade_sets_them():
    from controllers.abac import ABACSettings
    with pytest.raises(ValueError, match=r"cascade sets the DO of tanks \(5,\).*tanks=\(3, 4, 5\)"):
        make("abac", context=ControllerContext(loops=LocalLoops(nh4_tank5=CASCADE)), tanks=(3, 4, 5))
    with pytest.raises(ValueError, match=r"ABACSettings.tanks must be \(5,\) or \(3, 4, 5\): tank 5, or every "
                                         r"aerated tank"):
        ABACSettings(tanks=(3, 5))


def test_a_plant_whose_cascade_sets_tanks_3_to_5_refuses_an_operation_with_one_of_their_do_loops_off(every_tank_run,
                                                                                                    closed_loop_ss,
                                                                                                    const_row):
    sim, _ = every_tank_run
    op = abac_operation(1.0)                           # the cascade on, but the DO loops of tanks 3 and 4 off
    with pytest.raises(ValueError, match=r"DO loop of tank\(s\) \[3, 4\] off"):
        sim.step(np.r_[closed_loop_ss, 0.0], op.vector(), const_row, const_row, 1 / 96)
