"""The BSM2 digester (ADM1, plant/units/adm1.py) against the ring test's modular steady state, and its balances."""
import dataclasses
import shutil

import numpy as np
import pytest

from experiments.bsm2_validation.run import validate_digester
from experiments.setups.bsm2_ringtest import RINGTEST_DIR, read_sheet, stream
from plant.units.adm1 import ALGEBRAIC, DIFFERENTIAL, LIQUID, ADM1Parameters, DigesterParameters, build_digester_model
from plant.units.digester import digester_steady_state, inflow_vector

COD = ("S_su", "S_aa", "S_fa", "S_va", "S_bu", "S_pro", "S_ac", "S_h2", "S_ch4", "S_I", "X_c", "X_ch", "X_pr",
       "X_li", "X_su", "X_aa", "X_fa", "X_c4", "X_pro", "X_ac", "X_h2", "X_I")
BIOMASS = ("X_su", "X_aa", "X_fa", "X_c4", "X_pro", "X_ac", "X_h2")


@pytest.fixture(scope="module")
def ring():
    return read_sheet("bsm2_ss_modular.csv")


@pytest.fixture(scope="module")
def validation():
    return validate_digester()


@pytest.fixture(scope="module")
def solved(ring):
    model = build_digester_model()
    inflow = stream(ring, "ASM2ADM OUTPUT")
    return model, inflow, digester_steady_state(model, inflow)


def test_every_digester_output_agrees_with_matlab_to_its_printed_digits_or_its_solver_tolerance(validation):
    # the sheet prints MATLAB's digester output to 4 decimals, and its set-up says ode45 with reltol 1e-5
    compared = [r for r in validation["records"] if r["matlab"] is not None]
    assert len(compared) == len(LIQUID) + 6
    bad = [(r["name"], r["value"], r["matlab"], r["tolerance"]) for r in compared if not r["within"]]
    assert not bad


def test_the_digester_agrees_with_the_full_precision_west_column_to_2e6(validation):
    # WEST prints full precision and was fed the same interface output as MATLAB (to 6 digits): the
    # agreement is that of two implementations of one model, far inside the platforms' spread
    west = [(r["name"], abs(r["value"] - r["platforms"]["WEST"]) / abs(r["platforms"]["WEST"]))
            for r in validation["records"] if abs(r["platforms"].get("WEST", 0.0)) > 1e-9]
    assert len(west) >= 30
    assert max(e for _, e in west) < 2e-6, max(west, key=lambda t: t[1])
    spread_ac = next(r for r in validation["records"] if r["name"] == "S_ac")["platform_range"]
    assert spread_ac > 1e-3  # the platforms differ in S_ac by 5 %: our 1e-6 is not a loose test


def _cod_flow(conc: dict, q: float) -> float:
    return q * sum(conc[n] for n in COD)


def test_the_steady_state_conserves_cod_nitrogen_and_carbon(solved):
    model, inflow, ss = solved
    p = model.params.adm1
    q = inflow["Q"]
    gas = dict(zip(DIFFERENTIAL, ss.x, strict=True))
    q_head = ss.outputs["q_gas"] * model.params.P_atm_bar / ss.outputs["P_gas"]  # m3/d at headspace pressure
    cod_in = _cod_flow(inflow, q)
    cod_out = _cod_flow(ss.liquid, q) + q_head * (gas["S_gas_ch4"] + gas["S_gas_h2"])
    assert abs(cod_in - cod_out) / cod_in < 1e-9

    def nitrogen(c):
        return (c["S_IN"] + p.N_aa * (c["S_aa"] + c["X_pr"]) + p.N_xc * c["X_c"] + p.N_I * (c["S_I"] + c["X_I"])
                + p.N_bac * sum(c[n] for n in BIOMASS))
    assert abs(nitrogen(inflow) - nitrogen(ss.liquid)) / nitrogen(inflow) < 1e-9

    def carbon(c):
        return (c["S_IC"] + p.C_su * c["S_su"] + p.C_aa * c["S_aa"] + p.C_fa * c["S_fa"] + p.C_va * c["S_va"]
                + p.C_bu * c["S_bu"] + p.C_pro * c["S_pro"] + p.C_ac * c["S_ac"] + p.C_ch4 * c["S_ch4"]
                + p.C_sI * c["S_I"] + p.C_xc * c["X_c"] + p.C_ch * c["X_ch"] + p.C_pr * c["X_pr"]
                + p.C_li * c["X_li"] + p.C_xI * c["X_I"] + p.C_bac * sum(c[n] for n in BIOMASS))
    c_in = q * carbon(inflow)
    c_out = q * carbon(ss.liquid) + q_head * (p.C_ch4 * gas["S_gas_ch4"] + gas["S_gas_co2"])
    assert abs(c_in - c_out) / c_in < 1e-9


def test_the_algebraic_equations_hold_at_the_steady_state(solved):
    model, inflow, ss = solved
    ode, alg = model.dae(ss.x, ss.z, inflow_vector(inflow))
    assert np.max(np.abs(np.asarray(ode))) < 1e-9
    assert np.max(np.abs(np.asarray(alg))) < 1e-12
    assert ss.outputs["pH"] == pytest.approx(ss.z[ALGEBRAIC.index("pH")])


def test_a_warmer_digester_is_another_steady_state(ring):
    # the temperature enters the physico-chemical constants: 55 degC must move pH and the gas
    inflow = stream(ring, "ASM2ADM OUTPUT")
    base = digester_steady_state(build_digester_model(), inflow)
    warm = digester_steady_state(build_digester_model(DigesterParameters(T_op_K=328.15)), inflow)
    assert abs(warm.outputs["pH"] - base.outputs["pH"]) > 0.01
    assert warm.outputs["p_gas_h2o"] > 2 * base.outputs["p_gas_h2o"]


def test_bad_digester_settings_and_inflows_are_refused_naming_the_field(ring):
    with pytest.raises(ValueError, match="f_sI_xc .* must be 1"):
        ADM1Parameters(f_ch_xc=0.5)
    with pytest.raises(ValueError, match="pH_LL_ac must be below pH_UL_ac"):
        ADM1Parameters(pH_LL_ac=7.5)
    with pytest.raises(ValueError, match="V_liq_m3"):
        DigesterParameters(V_liq_m3=0.0)
    inflow = stream(ring, "ASM2ADM OUTPUT")
    with pytest.raises(ValueError, match="missing field.*S_an"):
        inflow_vector({k: v for k, v in inflow.items() if k != "S_an"})
    with pytest.raises(ValueError, match="X_pr"):
        inflow_vector(dict(inflow, X_pr=-1.0))
    with pytest.raises(ValueError, match="Q must be > 0"):
        inflow_vector(dict(inflow, Q=0.0))
    assert dataclasses.replace(ADM1Parameters(), k_dis=0.6).k_dis == 0.6


def test_an_edited_ring_test_sheet_is_refused_naming_the_file(tmp_path):
    for f in RINGTEST_DIR.glob("*.csv"):
        shutil.copy(f, tmp_path / f.name)
    sheet = tmp_path / "bsm2_ss_modular.csv"
    sheet.write_text(sheet.read_text().replace("0.0124,", "0.0125,", 1))
    with pytest.raises(ValueError, match="bsm2_ss_modular.csv: SHA-256 .* differs"):
        read_sheet("bsm2_ss_modular.csv", tmp_path)
