"""The fixed-step method (its indices on the BSM1 protocol against CVODES' are in ``tests/test_reference.py``,
beside the validation runs they compare): its steps well inside RK4's stability region, compiled and
interpreted alike, and the setting in the store key only where it is used."""
import numpy as np
import pytest

from experiments.core.store import to_jsonable
from plant.bsm1.simulator import PlantSetup, Simulator
from plant.bsm1.steady_state import steady_state
from plant.bsm1.stiffness import RK4_REAL_LIMIT, rk4_stability, step_stability
from plant.inputs.influent import read_influent
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP, OPEN_LOOP
from plant.simulation.contract import FixedOperation
from plant.simulation.loop import simulate
from plant.simulation.solver import FIXED_STEP_METHODS, FixedStep, SolverSettings


@pytest.fixture(scope="module")
def storm_open_loop():
    """The open-loop storm run of the protocol (steady state, 14 d dry, 14 d storm) with RK4: the stiffest
    states the validation meets (the first flush's substrate in the anoxic tanks)."""
    from plant.inputs.influent import OFFICIAL_DATA_DIR
    from tests.compiled_plant import jit_compiled
    with jit_compiled():
        sim = Simulator(solver=SolverSettings(fixed_step=FixedStep()))
        x = steady_state(sim, OPEN_LOOP, read_influent(OFFICIAL_DATA_DIR / "constinfluent.ascii").data[0])
        dry = read_influent(OFFICIAL_DATA_DIR / "dryinfluent.ascii")
        x = simulate(sim, FixedOperation(OPEN_LOOP), dry, x).final_state
        res = simulate(sim, FixedOperation(OPEN_LOOP), read_influent(OFFICIAL_DATA_DIR / "storminfluent.ascii"), x)
    return sim, res


def test_the_default_steps_keep_rk4_at_about_half_its_stability_limit(storm_open_loop):
    """At the storm's states every 2 h: the largest |lambda dt| of a decaying mode is 120-135 per 15-min
    interval; RK4 with the default 90 steps stays within 55 % of its real-axis limit (|R| <= 1), 45 steps
    leave the stability region (|R| > 1, where the prototype failed), 48 is the least that stays in it."""
    sim, res = storm_open_loop
    rows = slice(0, None, 8)
    st = step_stability(sim, res.states[rows], res.operations[rows], res.influent[rows], res.dt_d, (45, 48, 90))
    assert 110 < st["max_abs_lambda_dt"] < 140
    assert st["max_abs_lambda_dt"] / FixedStep().steps_per_interval < 0.55 * RK4_REAL_LIMIT
    growth = st["max_rk4_growth"]
    assert growth[90] <= 1 + 1e-12 and growth[48] <= 1 + 1e-12 and growth[45] > 1.05


@pytest.mark.parametrize("through", ["time", "input"])
def test_the_fixed_step_method_is_fourth_order_its_error_falling_16_times_per_halved_step(through):
    """The step the simulator chains (``FIXED_STEP_METHODS['rk4']``) on x' = -2 x + t, x(0) = 1, whose
    solution is (x0 + 1/4) exp(-2 t) + t / 2 - 1/4: at t = 1 the error falls by 2^4 = 16 per halved
    step (a second-order method's by 4), whether t reaches the right-hand side as time or as the
    piecewise-linear input the in-loop noise uses."""
    step = FIXED_STEP_METHODS["rk4"]

    def f(x, t, e):
        return -2.0 * x + (t if through == "time" else e)

    exact = 1.25 * np.exp(-2.0) + 0.25
    errors = []
    for n in (16, 32, 64, 128):
        h, x = 1.0 / n, 1.0
        for k in range(n):
            x = step(f, x, k * h, h, k * h, (k + 1) * h)
        errors.append(abs(x - exact))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 15.0) & (ratios < 18.0)), ratios


def test_rk4_s_stability_function_reaches_one_where_its_limit_says():
    assert rk4_stability(-RK4_REAL_LIMIT) == pytest.approx(1.0, abs=2e-3)
    assert rk4_stability(-2.0) < 1 < rk4_stability(-3.0)


def test_compiled_and_interpreted_rk4_give_the_same_numbers_to_the_last_bit():
    from plant.inputs.weather import weather_influent
    inf = weather_influent(1, seed=3).slice(0, 49)
    compiled = Simulator(solver=SolverSettings(fixed_step=FixedStep(), jit=True))
    interpreted = Simulator(solver=SolverSettings(fixed_step=FixedStep(), jit=False))
    assert compiled.jit_used and not interpreted.jit_used
    x0 = steady_state(interpreted, DEFAULT_CLOSED_LOOP, inf.data.mean(axis=0))
    a, b = (simulate(s, FixedOperation(DEFAULT_CLOSED_LOOP), inf, x0) for s in (compiled, interpreted))
    assert np.array_equal(a.states, b.states) and np.array_equal(a.inputs, b.inputs)


def test_a_longer_interval_takes_proportionally_more_steps_on_the_knot_grid():
    fs = FixedStep(steps_per_interval=60)
    assert fs.steps(1 / 96) == 60 and fs.steps(1 / 960) == 60 and fs.steps(1 / 48) == 120
    assert fs.steps(1.3 / 96) == 90  # 78 rounded up to the 15 knots of an interval


def test_the_fixed_step_setting_is_checked_and_named():
    assert SolverSettings(fixed_step="rk4").fixed_step == FixedStep()
    assert SolverSettings(fixed_step={"steps_per_interval": 45}).fixed_step == FixedStep("rk4", 45)
    with pytest.raises(ValueError, match="FixedStep.method must be one of rk4"):
        SolverSettings(fixed_step="euler")
    with pytest.raises(ValueError, match="steps_per_interval must be a positive multiple of 15"):
        FixedStep(steps_per_interval=50)
    with pytest.raises(ValueError, match="SolverSettings.fixed_step"):
        SolverSettings(fixed_step=3)


def test_cvodes_settings_keep_their_store_key_and_a_fixed_step_is_in_it():
    """The field is left out while None, so the runs made before it exist keep their keys; JIT never
    enters the key."""
    plain = to_jsonable(SolverSettings())
    assert "fixed_step" not in plain and "jit" not in plain
    assert to_jsonable(SolverSettings(jit=True)) == plain
    assert to_jsonable(SolverSettings(fixed_step=FixedStep()))["fixed_step"] == {
        "__type__": "FixedStep", "method": "rk4", "steps_per_interval": 90.0}
    assert PlantSetup(solver=SolverSettings(fixed_step="rk4")).simulator() is not PlantSetup().simulator()


def test_the_steady_state_is_the_same_root_whatever_the_method(sim, closed_loop_ss, bsm1_data):
    """``settle`` integrates with CVODES and Newton polishes: the fixed-step plant starts where CVODES'
    does, to the solver's tolerance."""
    rk4 = Simulator(solver=SolverSettings(fixed_step=FixedStep()))
    x = steady_state(rk4, DEFAULT_CLOSED_LOOP, read_influent(bsm1_data / "constinfluent.ascii").data[0])
    assert np.allclose(x, closed_loop_ss, rtol=1e-9, atol=1e-9)


def test_too_few_fixed_steps_fail_saying_to_raise_the_steps_per_interval():
    """Before: RK4 at too few steps stopped with "left its physical bounds" and no word of the cause."""
    from plant.errors import PlantError
    from plant.inputs.weather import weather_influent
    inf = weather_influent(1, seed=3)
    sim = Simulator(solver=SolverSettings(fixed_step=FixedStep(steps_per_interval=15)), jit=False)
    x0 = steady_state(sim, DEFAULT_CLOSED_LOOP, inf.data.mean(axis=0))
    with pytest.raises(PlantError, match=r"integrated with 15 RK4 steps per interval, a step too long for the plant's "
                                         r"stiffest mode does this: raise FixedStep.steps_per_interval"):
        simulate(sim, FixedOperation(DEFAULT_CLOSED_LOOP), inf, x0)
