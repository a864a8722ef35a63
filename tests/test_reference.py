"""Agreement with the published BSM1 results, asserted at the accuracy README.md claims (with a
stated margin of about 2x the measured worst case), far below the ring-test platform spread
(0.2-1.4 % in EQI). A zero-order-hold reading of the influent, which moves SP by +0.07 % and OCI by
+0.05 %, must fail these checks (the last test)."""
import math

import pytest

from experiments import bsm1_validation
from experiments.bsm1_validation import WEATHERS
from experiments.bsm1_validation import leaves as _leaves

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
    from plant.loops import LocalLoops
    ref = reference["parameters"]["default_controllers"]
    loops = LocalLoops()
    do, no = ref["DO_tank5"], ref["NO3_tank2"]
    assert (loops.do_tank5.K, loops.do_tank5.Ti_d, loops.do_tank5.Tt_d, loops.do_tank5.offset) == \
        (do["K_d^-1_per_g_m3"], do["Ti_d"], do["Tt_antiwindup_d"], do["offset_KLa5_d^-1"])
    assert (loops.nitrate_tank2.K, loops.nitrate_tank2.Ti_d, loops.nitrate_tank2.Tt_d, loops.nitrate_tank2.offset) == \
        (no["K_m3_d_per_gN_m3"], no["Ti_d"], no["Tt_antiwindup_d"], no["offset_Qa_m3_d"])


def test_zero_order_hold_influent_fails_the_checks(tmp_path, bsm1_data):
    """The checks can fail: reading the influent as a zero-order hold instead of linearly (as Simulink
    does) moves SP and OCI beyond the claimed accuracy."""
    from plant.system import Simulator
    zoh = bsm1_validation.run(bsm1_validation.DEFAULT_REFS, bsm1_data, tmp_path / "zoh.json",
                              sim=Simulator(interpolation="zoh"))
    keys = {f[0][-1] for f in failures(zoh)}
    assert {"OCI", "SP_sludge_for_disposal_kg_d"} <= keys


def test_validation_cli_checks_its_input_folders_before_any_work(tmp_path, capsys):
    with pytest.raises(SystemExit):
        bsm1_validation.main(["--data", str(tmp_path / "nowhere")])
    err = capsys.readouterr().err
    assert "missing input file(s)" in err and "nowhere/dryinfluent.ascii" in err


NOISY_RTOL = {                 # measured worst over dry, rain, storm (mean of 5 noise seeds)
    "EQI_kgPU_d": 5e-4,        # 2.6e-4 (rain)
    "OCI": 3e-4,               # 1.2e-4 (storm)
    "SP_sludge_for_disposal_kg_d": 2e-4,  # 6.7e-5 (storm)
}


def test_the_noisy_closed_loop_matches_the_published_one_over_five_noise_seeds(validation, reference):
    """The official noise file is not public: the mean over our noise seeds must sit within the ring-test
    platforms' spread of ``default_with_sensor_noise`` and within the accuracy we claim for it."""
    for w in WEATHERS:
        c = validation["closed_loop_performance"][w]["default_with_sensor_noise"]
        assert len(c["seeds"]) >= 5
        for m, tol in NOISY_RTOL.items():
            n = c[m]
            assert n["reference"] == reference["closed_loop_performance"][w]["default_with_sensor_noise"][m]["value"]
            assert n["rel_err"] <= tol, (w, m, n["value"], n["reference"])
            assert abs(n["value"] - n["reference"]) <= n["platform_spread"], (w, m)
            assert n["seed_sd"] > 0  # the seeds do give different noise


def test_sensors_and_noise_raise_eqi_by_what_the_published_runs_show(validation, reference):
    """EQI with sensors and noise minus EQI with ideal sensors: +7.4, +9.7, +9.2 kg PU/d in the published
    runs (dry, rain, storm). The sd of a 5-seed mean is about 0.8 kg PU/d, 10 % of that effect: within
    30 %. The noise-free sensor dynamics alone already make most of it (their lag), the noise the rest."""
    for w in WEATHERS:
        c = validation["closed_loop_performance"][w]
        ours = c["default_with_sensor_noise"]["EQI_kgPU_d"]["value"] - c["EQI_kgPU_d"]["value"]
        ref = reference["closed_loop_performance"][w]
        published = (ref["default_with_sensor_noise"]["EQI_kgPU_d"]["value"]
                     - ref["ideal_sensors_no_noise"]["EQI_kgPU_d"]["value"])
        assert ours == pytest.approx(published, rel=0.3), w
        lag_only = c["sensors_no_noise"]["EQI_kgPU_d"]["value"] - c["EQI_kgPU_d"]["value"]
        assert 0 < lag_only < ours, w
