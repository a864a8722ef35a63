"""Agreement with the published BSM1 results, asserted at the accuracy README.md claims (with a
stated margin of about 2x the measured worst case), far below the ring-test platform spread
(0.2-1.4 % in EQI). A zero-order-hold reading of the influent, which moves SP by +0.07 % and OCI by
+0.05 %, must fail these checks (``test_zero_order_hold_influent_fails_the_checks``). Each check holds for
both integration methods the studies use (the ``validation`` fixture runs both)."""
import math

import pytest

from experiments import bsm1_validation
from experiments.bsm1_validation import leaves as _leaves
from plant.inputs.influent import WEATHERS

STEADY_STATE_RTOL = 1e-4       # measured worst 3.6e-5 over every tank state, outflow and TSS layer
DYNAMIC_RTOL = {               # measured worst over dry, rain, storm, open and closed loop
    "EQI_kgPU_d": 5e-4,        # 2.4e-4
    "OCI": 2e-4,               # 7.1e-5
    "SP_sludge_for_disposal_kg_d": 3e-4,  # 9.6e-5
    "IQI_kgPU_d": 1e-6,        # 1.4e-9
    "ME_kWh_d": 1e-6,          # exact
}
OPEN_LOOP_RTOL = {"AE_kWh_d": 1e-6, "PE_kWh_d": 1e-6}             # constant KLa and flows: exact
CLOSED_LOOP_RTOL = {"AE_kWh_d": 1e-4, "PE_kWh_d": 2e-4,            # 1.1e-5, 4.3e-5
                    "Q_a_mean_m3_d": 2e-3, "KLa5_mean_d": 5e-4}     # 7.7e-4, 1.4e-4
EFFLUENT_AVG_RTOL = 2e-3       # 1.0e-3 (S_NH, closed-loop dry)
PERCENTILE95_RTOL = 3e-3       # 1.2e-3 (S_NH)
VIOLATION_POINTS = 0.5         # % of time; one 15-min sample is 0.149 % of a week; measured <= 0.149


def _rel(node) -> float:
    return node["rel_err"] if isinstance(node["rel_err"], float) and not math.isnan(node["rel_err"]) else 0.0


def failures(validation) -> list:
    """Every checked number outside its tolerance, as (where, value, reference, tolerance)."""
    bad = []
    for path, n in _leaves(validation["steady_state_open_loop"]):
        if _rel(n) > STEADY_STATE_RTOL:
            bad.append((("steady_state", *path), n["value"], n["reference"], STEADY_STATE_RTOL))
    for kind, extra in (("open_loop_performance", OPEN_LOOP_RTOL), ("closed_loop_performance", CLOSED_LOOP_RTOL)):
        for w in WEATHERS:
            c = validation[kind][w]
            for key, tol in {**DYNAMIC_RTOL, **extra}.items():
                if _rel(c[key]) > tol:
                    bad.append(((kind, w, key), c[key]["value"], c[key]["reference"], tol))
            for group, tol in (("effluent_avg", EFFLUENT_AVG_RTOL), ("percentile95", PERCENTILE95_RTOL)):
                for path, n in _leaves(c[group]):
                    if _rel(n) > tol:
                        bad.append(((kind, w, group, *path), n["value"], n["reference"], tol))
            for name, v in c["violations"].items():
                pct, occ = v["percent_of_time"], v["occurrences"]
                if abs(pct["value"] - pct["reference"]) > VIOLATION_POINTS:
                    bad.append(((kind, w, "violation %", name), pct["value"], pct["reference"], VIOLATION_POINTS))
                if occ["value"] != occ["reference"]:
                    bad.append(((kind, w, "violation count", name), occ["value"], occ["reference"], 0))
    return bad


def test_every_published_number_within_the_claimed_accuracy(validation):
    assert failures(validation) == []


def test_every_kind_of_number_is_checked(validation):
    ss = list(_leaves(validation["steady_state_open_loop"]))
    assert len(ss) > 13 * 5 + 10  # every tank state, outflows and the TSS profile
    c = validation["closed_loop_performance"]["dry"]
    assert len(list(_leaves(c["effluent_avg"]))) >= 8 and set(c["percentile95"]) >= {"S_NH", "N_tot", "TSS"}
    assert set(c["violations"]) >= {"N_tot", "S_NH"} and "occurrences" in c["violations"]["S_NH"]


def test_validation_json_is_keyed_like_the_reference(validation, reference):
    assert validation["steady_state_open_loop"]["tank5"]["S_O"]["reference"] == \
        reference["steady_state_open_loop"]["reactors_full_precision"]["tank5"]["S_O"]
    assert "S_NH" in validation["steady_state_open_loop"]["settler_effluent"]
    assert validation["closed_loop_performance"]["rain"]["OCI"]["reference"] == \
        reference["closed_loop_performance"]["rain"]["ideal_sensors_no_noise"]["OCI"]["value"]


def test_the_plants_pi_loops_are_the_published_ones(reference):
    """K, Ti, Tt and the offsets of the BSM1 default loops, against the reference file, not our code."""
    from plant.instrumentation.loops import LocalLoops
    ref = reference["parameters"]["default_controllers"]
    loops = LocalLoops()
    do, no = ref["DO_tank5"], ref["NO3_tank2"]
    assert (loops.do_tank5.K, loops.do_tank5.Ti_d, loops.do_tank5.Tt_d, loops.do_tank5.offset) == \
        (do["K_d^-1_per_g_m3"], do["Ti_d"], do["Tt_antiwindup_d"], do["offset_KLa5_d^-1"])
    assert (loops.nitrate_tank2.K, loops.nitrate_tank2.Ti_d, loops.nitrate_tank2.Tt_d, loops.nitrate_tank2.offset) == \
        (no["K_m3_d_per_gN_m3"], no["Ti_d"], no["Tt_antiwindup_d"], no["offset_Qa_m3_d"])


@pytest.mark.slow
def test_zero_order_hold_influent_fails_the_checks(tmp_path, bsm1_data):
    """The checks can fail: reading the influent as a zero-order hold instead of linearly (as Simulink
    does) moves SP and OCI beyond the claimed accuracy (a whole validation run, 45 s: a slow test)."""
    from plant.bsm1.simulator import Simulator
    from tests.compiled_plant import jit_compiled
    with jit_compiled():
        zoh = bsm1_validation.run(bsm1_validation.DEFAULT_REFS, bsm1_data, tmp_path / "zoh.json",
                                  sim=Simulator(interpolation="zoh"), sensors=False)
    keys = {f[0][-1] for f in failures(zoh)}
    assert {"OCI", "SP_sludge_for_disposal_kg_d"} <= keys


def test_validation_cli_checks_its_input_folders_before_any_work(tmp_path, capsys):
    with pytest.raises(SystemExit):
        bsm1_validation.main(["--data", str(tmp_path / "nowhere")])
    err = capsys.readouterr().err
    assert "missing input file(s)" in err and "nowhere/dryinfluent.ascii" in err


PE_NOISY_RTOL = 1.5e-3         # measured +1.21e-3 (dry), +4.7e-4 (rain), +8.5e-4 (storm): the 3e-4 aimed at is
#                                not reached; README.md ("With the BSM1 sensors, actuator and noise") says why
EQI_RISE_RTOL = 0.3            # +22 / +20 / +17 %: our ideal-case EQI is 0.015-0.023 % (1.1-1.4 kg PU/d) low
AE_RISE_RTOL = 0.05            # -1.8 / -2.2 / -2.1 %; the seeded generator's noise gives -86 / -82 / -78 %
NOISY_RTOL = {                 # the official noise file; measured worst over dry, rain, storm
    "EQI_kgPU_d": 1e-4,        # 8.9e-5 (rain)
    "OCI": 1e-4,               # 4.6e-5 (storm)
    "SP_sludge_for_disposal_kg_d": 1e-4,  # 7.5e-5 (storm)
    "AE_kWh_d": 1e-4,          # 1.2e-5 (dry)
    "PE_kWh_d": PE_NOISY_RTOL,
    "ME_kWh_d": 1e-9,          # exact
}


def noisy_failures(cases: dict, reference: dict) -> list:
    """Every number of ``default_with_sensor_noise`` (``cases``: weather -> that case of the validation)
    outside NOISY_RTOL, as (weather, metric, value, reference, rel_err)."""
    bad = []
    for w in WEATHERS:
        for m, tol in NOISY_RTOL.items():
            n = cases[w][m]
            assert n["reference"] == reference["closed_loop_performance"][w]["default_with_sensor_noise"][m]["value"]
            if not n["rel_err"] <= tol:
                bad.append((w, m, n["value"], n["reference"], n["rel_err"]))
    return bad


def test_the_noisy_closed_loop_with_the_official_noise_file_matches_the_published_one(validation, reference):
    """``default_with_sensor_noise`` run with the official noise file: EQI, OCI, SP and AE within 1e-4
    of the published Matlab numbers in every weather, PE within PE_NOISY_RTOL, ME exactly."""
    assert "official BSM1 noise file" in validation["meta"]["sensors"]["noisy"]
    cases = {w: validation["closed_loop_performance"][w]["default_with_sensor_noise"] for w in WEATHERS}
    assert noisy_failures(cases, reference) == []


@pytest.mark.slow
def test_class_b0_sensors_reading_the_class_a_column_fail_the_noisy_checks(monkeypatch, bsm1_data, reference):
    """The noisy checks can fail: the nitrate sensor (class B0) reading the file's column 2 instead of 3
    moves rain's EQI by -3.9e-4 (about 2 min)."""
    from plant.bsm1.simulator import Simulator
    from plant.instrumentation import noise, sensors
    monkeypatch.setitem(noise.OFFICIAL_NOISE_COLUMN, "B0", 2)
    section = bsm1_validation.sensor_section(Simulator(instrumentation=sensors.BSM1_OFFICIAL_NOISE),
                                             Simulator(instrumentation=sensors.BSM1_NOISE_FREE), bsm1_data, reference)
    bad = noisy_failures({w: section[w]["default_with_sensor_noise"] for w in WEATHERS}, reference)
    assert ("rain", "EQI_kgPU_d") in {b[:2] for b in bad}


def _published_rise(reference, w, metric):
    ref = reference["closed_loop_performance"][w]
    return ref["default_with_sensor_noise"][metric]["value"] - ref["ideal_sensors_no_noise"][metric]["value"]


def test_sensors_and_noise_raise_eqi_and_ae_by_what_the_published_runs_show(validation, reference):
    """EQI and AE with sensors and noise minus with ideal sensors: EQI +7.4, +9.7, +9.2 kg PU/d and AE
    +1.68, +1.81, +1.94 kWh/d in the published runs (dry, rain, storm); ours within EQI_RISE_RTOL and
    AE_RISE_RTOL of those. The seeded generator's noise raises AE by 0.2-0.4 kWh/d only. The noise-free
    sensor dynamics make most of the EQI rise (their lag), the noise the rest."""
    for w in WEATHERS:
        c = validation["closed_loop_performance"][w]
        for metric, tol in (("EQI_kgPU_d", EQI_RISE_RTOL), ("AE_kWh_d", AE_RISE_RTOL)):
            ours = c["default_with_sensor_noise"][metric]["value"] - c[metric]["value"]
            assert ours == pytest.approx(_published_rise(reference, w, metric), rel=tol), (w, metric, ours)
        lag_only = c["sensors_no_noise"]["EQI_kgPU_d"]["value"] - c["EQI_kgPU_d"]["value"]
        assert 0 < lag_only < c["default_with_sensor_noise"]["EQI_kgPU_d"]["value"] - c["EQI_kgPU_d"]["value"], w


METHOD_RTOL = {           # RK4 x 90 against CVODES (rtol 1e-5), measured worst over the validation's cases
    "EQI_kgPU_d": 3e-5,   # 1.6e-5 (open loop, storm)
    "OCI": 2e-5,          # 1.0e-5 (closed loop, storm)
    "SP_sludge_for_disposal_kg_d": 3e-5,   # 1.3e-5 (open loop, storm)
    "AE_kWh_d": 5e-6,     # 2.0e-6 (closed loop, storm)
    "PE_kWh_d": 2e-5,     # 1.1e-5 (closed loop, storm)
}


def _cases(v: dict) -> dict:
    out = {}
    for kind in ("open_loop_performance", "closed_loop_performance"):
        for w in WEATHERS:
            c = v[kind][w]
            out[(kind, w)] = c
            if kind == "closed_loop_performance":
                out[("official noise", w)] = c["default_with_sensor_noise"]
                out[("noise-free sensors", w)] = c["sensors_no_noise"]
    return out


def test_rk4_gives_the_cvodes_indices_on_every_case_of_the_protocol(validation_of):
    """Open and closed loop, ideal, noise-free and noisy sensors, every weather: RK4 x 90 within
    METHOD_RTOL of CVODES, a tenth of the ring-test platforms' spread and below our error against them."""
    a, b = _cases(validation_of("cvodes")), _cases(validation_of("rk4"))
    bad = []
    for case, ca_ in a.items():
        for m, tol in METHOD_RTOL.items():
            if m not in ca_:
                continue
            x, y = ca_[m]["value"], b[case][m]["value"]
            if abs(y - x) > tol * abs(x):
                bad.append((case, m, x, y, abs(y - x) / abs(x)))
    assert bad == []
    assert validation_of("rk4")["meta"]["method"] == "rk4 x 90"
    assert validation_of("cvodes")["meta"]["method"] == "cvodes"
