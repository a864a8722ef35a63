"""Agreement with the published BSM1 results (tolerances from the platform spread, refs README)."""
import pytest

from experiments.bsm1_validation import WEATHERS
from experiments.bsm1_validation import leaves as _leaves


def test_open_loop_steady_state_every_state_within_rtol_1e3(validation):
    ss = validation["steady_state_open_loop"]
    leaves = list(_leaves(ss))
    assert len(leaves) > 13 * 5 + 10  # every tank state, outflows and the TSS profile
    bad = [(p, n["value"], n["reference"]) for p, n in leaves if n["rel_err"] > 1e-3]
    assert not bad, bad


def test_open_loop_steady_state_at_reference_precision(validation):
    # The Matlab table prints 5 significant digits; Matlab, WEST and SIMBA agree to about 1e-4.
    tanks = {k: v for k, v in validation["steady_state_open_loop"].items() if k.startswith("tank")}
    bad = [(p, n["value"], n["reference"]) for p, n in _leaves(tanks) if n["rel_err"] > 1e-4]
    assert not bad, bad


@pytest.mark.parametrize("weather", WEATHERS)
def test_open_loop_dynamic(validation, weather):
    c = validation["open_loop_performance"][weather]
    assert c["EQI_kgPU_d"]["rel_err"] < 0.01
    assert c["SP_sludge_for_disposal_kg_d"]["rel_err"] < 0.005
    assert c["AE_kWh_d"]["rel_err"] < 1e-6   # constant KLa: exact
    assert c["PE_kWh_d"]["rel_err"] < 1e-6   # constant flows: exact
    assert c["IQI_kgPU_d"]["rel_err"] < 1e-6


@pytest.mark.parametrize("weather", WEATHERS)
def test_closed_loop_ideal_sensors(validation, weather):
    c = validation["closed_loop_performance"][weather]
    assert c["EQI_kgPU_d"]["rel_err"] < 0.005
    assert c["OCI"]["rel_err"] < 0.01
    assert c["SP_sludge_for_disposal_kg_d"]["rel_err"] < 0.005
    assert c["Q_a_mean_m3_d"]["rel_err"] < 0.05
    assert c["KLa5_mean_d"]["rel_err"] < 0.02
    for name, v in c["violations"].items():
        pct = v["percent_of_time"]
        assert abs(pct["value"] - pct["reference"]) <= 3.0, (name, pct)


def test_validation_json_is_keyed_like_the_reference(validation, reference):
    assert validation["steady_state_open_loop"]["tank5"]["S_O"]["reference"] == \
        reference["steady_state_open_loop"]["reactors_full_precision"]["tank5"]["S_O"]
    assert "S_NH" in validation["steady_state_open_loop"]["settler_effluent"]
    assert validation["closed_loop_performance"]["rain"]["OCI"]["reference"] == \
        reference["closed_loop_performance"]["rain"]["ideal_sensors_no_noise"]["OCI"]["value"]
