"""Parameter validation and analytic checks of the BSM1 evaluation formulas."""
import dataclasses

import numpy as np
import pytest

from plant.bsm1.evaluation import EvaluationInput, assess, violations
from plant.bsm1.layout import reactor_index
from plant.bsm1.model import INPUT_NAMES
from plant.bsm1.parameters import PlantParameters
from plant.bsm1.steady_state import steady_state
from plant.inputs.influent import read_influent
from plant.instrumentation.loops import PIParameters, bsm1_do_pi, pi_law
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP, OPEN_LOOP, Operation
from plant.units.asm1 import ASM1Parameters
from plant.units.components import IDX
from plant.units.settler import SettlerParameters


@pytest.mark.parametrize("factory, field, value", [
    (ASM1Parameters, "mu_H", -1.0), (ASM1Parameters, "f_P", 1.5), (ASM1Parameters, "Y_H", 1.2),
    (SettlerParameters, "X_t", 0.0), (SettlerParameters, "feed_layer", 10),
    (PlantParameters, "S_O_sat", float("nan")), (PlantParameters, "Q_w_m3_d", -1.0),
])
def test_invalid_parameter_names_the_field(factory, field, value):
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(factory(), **{field: value})


def test_parameters_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        ASM1Parameters().mu_H = 5.0


def test_operation_rejects_bad_values():
    with pytest.raises(ValueError, match="DO_setpoints_g_m3"):
        Operation(DO_setpoints_g_m3=(None, None, -1.0))
    with pytest.raises(ValueError, match="KLa_d"):
        Operation(KLa_d=(0, 0, 240, 240))
    assert OPEN_LOOP.with_do_setpoint(1.5).DO_setpoints_g_m3 == (None, None, 1.5)


def _constant_input(n=672, KLa=(0, 0, 240, 240, 84), Qa=55338.0):
    eff = np.zeros((n, 13))
    eff[:, IDX["S_NH"]] = 2.0
    return EvaluationInput(effluent=eff, underflow=np.zeros((n, 13)), Q_e=np.full(n, 18061.0),
                           Q_w=np.full(n, 385.0), Q_r=np.full(n, 18446.0), Q_a=np.full(n, Qa),
                           KLa=np.tile(KLa, (n, 1)).astype(float), influent=np.zeros((n, 14)),
                           tss_inventory_start_kg=0.0, tss_inventory_end_kg=0.0, dt=1 / 96)


def test_energy_terms_match_hand_computation():
    out = assess(_constant_input())
    assert out["AE_kWh_d"] == pytest.approx(8 / 1800 * 1333 * (240 + 240 + 84), rel=1e-12)
    assert out["PE_kWh_d"] == pytest.approx(0.004 * 55338 + 0.008 * 18446 + 0.05 * 385, rel=1e-12)
    assert out["ME_kWh_d"] == pytest.approx(24 * 0.005 * 2000, rel=1e-12)
    # EQI of pure ammonium: 30 * S_NH * Q_e / 1000
    assert out["EQI_kgPU_d"] == pytest.approx(30 * 2.0 * 18061 / 1000, rel=1e-12)


def test_violation_counting():
    dt = 1 / 96
    v = violations(np.array([5, 5, 1, 1, 5, 1, 4.0, 4.0001]), 4.0, dt)
    assert v["occurrences"] == 3  # a run starting at the first sample counts; 4.0 is not above
    assert v["time_d"] == pytest.approx(4 * dt)
    assert v["percent_of_time"] == pytest.approx(50.0)


def test_pi_law_proportional_integral_and_antiwindup():
    p = PIParameters(K=2.0, Ti_d=0.5, Tt_d=0.1, offset=10.0, u_min=0.0, u_max=20.0)
    u, di = pi_law(3.0, 1.0, 1.0, p)           # e = 2, inside the range
    assert float(u) == pytest.approx(10 + 4 + 1)
    assert float(di) == pytest.approx(2 / 0.5 * 2)
    u, di = pi_law(10.0, 0.0, 5.0, p)          # u_raw = 35 > u_max: saturate and bleed the integral
    assert float(u) == pytest.approx(20.0)
    assert float(di) == pytest.approx(2 / 0.5 * 10 + (20 - 35) / 0.1)
    assert bsm1_do_pi().u_max == 360.0
    with pytest.raises(ValueError, match="u_max"):
        PIParameters(K=1, Ti_d=1, Tt_d=1, offset=0, u_min=5, u_max=1)


def test_do_and_nitrate_loops_hold_their_setpoints_at_steady_state(sim, bsm1_data):
    const = read_influent(bsm1_data / "constinfluent.ascii")
    op = DEFAULT_CLOSED_LOOP.with_do_setpoint(1.5)
    x = steady_state(sim, op, const.data[0])
    assert x[reactor_index(5, "S_O")] == pytest.approx(1.5, abs=1e-8)
    assert x[reactor_index(2, "S_NO")] == pytest.approx(1.0, abs=1e-8)
    u = dict(zip(INPUT_NAMES, sim.applied_inputs(x, op.vector(), const.data[0])[0], strict=True))
    assert 0 < u["KLa5"] < 360 and 0 < u["Q_a"] < 92230  # neither loop saturated
