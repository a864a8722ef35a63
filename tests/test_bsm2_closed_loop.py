"""The BSM2 closed loop (plant/bsm2/control.py): its steady state with the loop closed, the DO loop and
the KLa couplings in time, the Q_w timer, and the mechanisms that only the 609-day runs exercised: the
influent bypass above 60000 m3/d and the timer's switch. Runs of 1-2 days from the steady state."""
import dataclasses

import numpy as np
import pytest

from plant.bsm2.control import CL_IDEAL, BSM2Control
from plant.bsm2.evaluation import controller_performance, dynamic_performance
from plant.bsm2.influent import CONSTANT, DYNAMIC, read_bsm2_influent
from plant.bsm2.layout import INFLUENT_ROW, N_STATES
from plant.bsm2.parameters import BSM2_LINE
from plant.bsm2.simulation import integrate
from plant.bsm2.steady_state import closed_loop_steady_state
from plant.bsm2.system import build_bsm2_model


@pytest.fixture(scope="module")
def closed():
    row = read_bsm2_influent(CONSTANT).row(0)
    x, z, ss = closed_loop_steady_state(row, CL_IDEAL)
    return row, x, z, ss, build_bsm2_model(control=CL_IDEAL)


def _rows(t0_d: float, days: float, control: BSM2Control = CL_IDEAL):
    dyn = read_bsm2_influent(DYNAMIC)
    k0 = int(round(t0_d * 96))
    sl = slice(k0, k0 + int(round(days * 96)) + 1)
    t = dyn.influent.t_d[sl]
    return np.column_stack([dyn.influent.data[sl, :13], dyn.influent.data[sl, 13], dyn.T_C[sl],
                            control.q_w_at(t)]), t


def test_the_closed_loops_steady_state_holds_tank4_at_its_setpoint_and_every_derivative_vanishes(closed):
    row, x, z, ss, model = closed
    assert ss.streams["tank4"]["S_O"] == pytest.approx(2.0, abs=1e-9)
    d = np.r_[[row[n] for n in INFLUENT_ROW], CL_IDEAL.q_w_schedule[0][1]]
    ode, alg = (np.asarray(v).ravel() for v in model.dae(x, z, d))
    scale = np.maximum(np.abs(x), 1e-3)
    assert np.max(np.abs(ode) / scale) < 1e-8 and np.max(np.abs(alg)) < 1e-12
    kla4 = x[N_STATES] + CL_IDEAL.do_pi.offset                            # the PI's integral at rest
    named = dict(zip(model.output_names, np.asarray(model.outputs(x, z, d)[2]).ravel(), strict=True))
    assert named["KLa4_d"] == pytest.approx(kla4) and named["KLa3_d"] == pytest.approx(kla4)
    assert named["KLa5_d"] == pytest.approx(kla4 / 2)


def test_in_time_the_loop_holds_the_do_and_sets_kla3_to_kla4_and_kla5_to_half_of_it(closed):
    _, x, z, _, model = closed
    rows, t = _rows(0.0, 1.0)
    s = integrate(model, rows, t, x, z)
    err = s.column("S_O4_error_g_m3")
    assert np.max(np.abs(err)) < 0.2                                       # a PI on a 3-min integral time
    assert np.ptp(s.column("KLa4_d")) > 20                                 # and the load moves it
    assert np.allclose(s.column("KLa3_d"), s.column("KLa4_d"), rtol=1e-12)
    assert np.allclose(s.column("KLa5_d"), 0.5 * s.column("KLa4_d"), rtol=1e-12)
    perf = controller_performance(s, t_start_d=0.0, t_end_d=1.0)
    assert perf["DO_IAE_g_m3_d"] == pytest.approx(np.sum(np.abs(err[:-1])) / 96)
    assert perf["KLa4_mean_d"] == pytest.approx(np.mean(s.column("KLa4_d")[:-1]))
    ev = dynamic_performance(s, BSM2_LINE, carbon_kgCOD_d=800.0, V_digester_m3=3400.0, t_start_d=0.0, t_end_d=1.0)
    kla = s.column("KLa3_d")[:-1] * 3000 + s.column("KLa4_d")[:-1] * 3000 + s.column("KLa5_d")[:-1] * 3000
    assert ev["AE_kWh_d"] == pytest.approx(8.0 / 1800.0 * np.mean(kla), rel=1e-12)  # from the applied KLa


def test_the_timer_switches_q_w_where_the_ring_test_does_and_the_pumping_follows(closed):
    """Days 181-183: Q_w 300 m3/d to day 182, then 450 (the sheet's timer); from the steady state."""
    _, x, z, _, model = closed
    rows, t = _rows(181.0, 2.0)
    s = integrate(model, rows, t, x, z)
    q_w = s.column("Q_w_m3_d")
    assert np.all(q_w[t < 182.0 - 1e-9] == 300.0) and np.all(q_w[t >= 182.0 - 1e-9][1:] == 450.0)
    before = dynamic_performance(s, BSM2_LINE, carbon_kgCOD_d=800.0, V_digester_m3=3400.0, t_start_d=181.0,
                                 t_end_d=182.0)
    after = dynamic_performance(s, BSM2_LINE, carbon_kgCOD_d=800.0, V_digester_m3=3400.0, t_start_d=182.0,
                                t_end_d=183.0)
    assert after["PE_kWh_d"] - before["PE_kWh_d"] == pytest.approx(150 * 0.05, abs=3.0)  # Q_w's 0.05 kWh/m3


def test_a_timer_switch_inside_an_integration_call_is_refused_naming_it(closed):
    _, x, z, _, _ = closed
    odd = dataclasses.replace(CL_IDEAL, q_w_schedule=((0.0, 300.0), (0.5, 450.0)))
    rows, t = _rows(0.0, 1.0, odd)
    with pytest.raises(ValueError, match="Q_w_timer changes at t = 0.5 d, inside the integration call from 0 d"):
        integrate(build_bsm2_model(control=odd), rows, t, x, z)


def _sheet_bypass_m3_d() -> float:
    """The bypass threshold as the ring test's sheets specify it ("Bypassing of all influent wastewater >
    60000 m3/d directly to effluent"), read from the shipped sheet: a source apart from our constant."""
    import re

    from experiments.setups.bsm2_ringtest import RINGTEST_DIR
    text = (RINGTEST_DIR / "bsm2_cl_ideal_1_year.csv").read_text()
    return float(re.search(r"Bypassing of all influent wastewater > (\d+) m3/d", text).group(1))


def test_the_influent_above_60000_m3_d_bypasses_the_plant_to_the_effluent(closed):
    """The day of the dynamic influent with its highest flow: the flow above the sheets' threshold leaves
    with the effluent, sample by sample (a threshold moved to 65000 m3/d fails this)."""
    _, x, z, _, model = closed
    threshold = _sheet_bypass_m3_d()
    assert threshold == 60000.0
    q = read_bsm2_influent(DYNAMIC).influent.data[:, 13]
    day = float(np.floor(np.argmax(q) / 96))
    rows, t = _rows(day, 1.0)
    q_in = rows[:, INFLUENT_ROW.index("Q")]
    assert q_in.max() > 65000.0                                            # the check can tell 60000 from 65000
    s = integrate(model, rows, t, x, z)
    assert np.allclose(s.column("Q_bypass"), np.maximum(q_in - threshold, 0.0), atol=1e-6)
    assert np.all(s.effluent[:, 13] >= s.column("Q_bypass") - 1e-9)


@pytest.mark.parametrize("field, value, message", [
    ("do_sensor", "B0", "do_sensor: expected 'ideal' or 'A'"),
    ("noise", True, "an ideal sensor has no noise"),
    ("q_w_schedule", ((1.0, 300.0),), "q_w_schedule: expected"),
    ("q_w_filter_d", 0.0, "q_w_filter_d: expected None or a time constant > 0"),
    ("kla_gains", ((4, 1.0),), "kla_gains: expected a gain for each of tanks 3, 4, 5"),
])
def test_bad_closed_loop_settings_are_named(field, value, message):
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(CL_IDEAL, **{field: value})


@pytest.mark.slow
def test_the_609_day_closed_loop_gives_the_cl_ideal_sheets_indices_within_1e3(tmp_path):
    """About 3 min of one core: the CL-IDEAL sheet's loop over the whole dynamic influent from its steady
    state, evaluated over days 245-609: the indices within 1e-3 of MATLAB, the controller figures within
    MATLAB's tolerance or the platforms' range, but the change of KLa4 from sample to sample, where our
    standard deviation is SIMBA's and WEST's (4.30 1/d, within 1e-3 of both) and MATLAB's 2.82 is alone."""
    from experiments.bsm2_validation.dynamic import compare_closed_loop
    from experiments.core.store import Store
    from experiments.setups.bsm2 import ClosedLoopSettings, load_or_run
    settings = ClosedLoopSettings()
    res = compare_closed_loop(load_or_run(settings, Store(tmp_path)), settings)
    by = {r["name"]: r for r in res["records"]}
    for name in ("EQI_kgPU_d", "IQI_kgPU_d", "AE_kWh_d", "PE_kWh_d", "ME_kWh_d", "HE_kWh_d", "CH4_kg_d",
                 "q_gas_m3_d", "SP_disposal_flow_kgSS_d", "OCI_SP_flow_only", "effluent_N_tot_g_m3", "SNH95_g_m3",
                 "KLa4_mean_d", "DO_IAE_g_m3_d", "Q_w_mean_m3_d"):
        assert by[name]["rel_err"] < 1e-3, name
    step = by["KLa4_step_std_d"]
    assert step["closest_platform"] in ("SIMBA", "WEST") and step["closest_rel_err"] < 1e-3
    assert all(r["within_platform_range"] for r in res["records"] if not r["within"] and r is not step)


def test_the_bsm2_noise_is_the_bsm1_table_repeated_every_14_days_without_its_last_row():
    from plant.bsm2.control import bsm2_noise
    from plant.instrumentation.noise import official_noise_table
    table = official_noise_table()
    noise = bsm2_noise(30.0)
    assert noise.size == 30 * 1440 + 1
    assert np.array_equal(noise[:20160], table[:-1, 1])                   # class A: the file's column 2
    assert np.array_equal(noise[20160:2 * 20160], table[:-1, 1])          # day 14 reads the file's day 0


def test_the_noisy_loop_reads_the_do_through_its_sensor_and_noise_and_still_holds_it():
    from plant.bsm2.control import CL, bsm2_noise
    row = read_bsm2_influent(CONSTANT).row(0)
    x, z, _ = closed_loop_steady_state(row, CL)
    rows, t = _rows(0.0, 0.25, CL)
    s = integrate(build_bsm2_model(control=CL), rows, t, x, z, fine=bsm2_noise(0.25)[:, None])
    read = s.column("S_O4_measured_g_m3")
    assert 0.15 < np.std(read[1:] - 2.0) < 0.4                            # the BSM1 noise: sd 0.25 g/m3
    assert np.all((read >= 0.0) & (read <= 10.0))
    with pytest.raises(ValueError, match="reads do_sensor_noise once a minute; give fine="):
        integrate(build_bsm2_model(control=CL), rows, t, x, z)
