"""The BSM2 units other than the digester, each alone against the ring test's modular steady state:
the thickener and dewatering (plant/units/separators.py) and the ASM2ADM / ADM2ASM interfaces
(plant/units/interfaces.py); their balances; the validation command."""
import json

import pytest

from experiments.bsm2_validation.cli import main as validation_main
from experiments.bsm2_validation.run import MISPRINTS, UNITS, ring_tables, validate
from experiments.setups.bsm2_ringtest import ASM1_NAMES, read_sheet, stream
from plant.bsm2.parameters import CarbonDosing, with_carbon
from plant.units.adm1 import ADM1Parameters
from plant.units.asm1 import ASM1Parameters as ASM1
from plant.units.interfaces import InterfaceParameters, adm_to_asm, asm_to_adm
from plant.units.primary import PrimaryClarifierParameters, particulate_removal, primary_steady_state
from plant.units.separators import THICKENER, SeparatorParameters, separate
from plant.units.temperature import S_O_sat_at, asm1_at, kla_factor

ASM_COD = ("S_I", "S_S", "X_I", "X_S", "X_BH", "X_BA", "X_P")
ADM_COD = ("S_su", "S_aa", "S_fa", "S_va", "S_bu", "S_pro", "S_ac", "S_I", "X_c", "X_ch", "X_pr", "X_li",
           "X_su", "X_aa", "X_fa", "X_c4", "X_pro", "X_ac", "X_h2", "X_I")


@pytest.fixture(scope="module")
def ring():
    return read_sheet("bsm2_ss_modular.csv")


@pytest.fixture(scope="module")
def results(ring):
    return {name: validate(check, ring) for name, check in UNITS.items() if name not in ("digester", "plant")}


@pytest.mark.parametrize("unit", ["primary", "activated_sludge", "thickener", "asm2adm", "adm2asm", "dewatering"])
def test_each_unit_alone_gives_matlabs_output_within_the_sheets_own_precision(results, unit):
    res = results[unit]
    compared = [r for r in res["records"] if r["matlab"] is not None]
    assert len(compared) >= 14
    bad = [(r["table"], r["name"], r["value"], r["matlab"], r["tolerance"]) for r in compared
           if not r["within"] and not r["misprint"]]
    assert not bad


@pytest.mark.parametrize("unit, limit", [("thickener", 1e-12), ("dewatering", 1e-12), ("primary", 1e-7),
                                         ("activated_sludge", 5e-6), ("adm2asm", 2e-6), ("asm2adm", 2e-4)])
def test_fed_wests_full_precision_input_each_unit_gives_wests_output(results, unit, limit):
    # the separators are algebra: 1e-12; the primary clarifier's efficiency takes a logarithm of the
    # retention time (WEST agrees to 1e-8); the activated-sludge line is a steady state WEST reached by
    # simulating (its tank-2 S_O, 0.0001 g/m3, agrees to 3e-6); the interfaces take the digester's
    # pH, printed to 1e-6
    errs = [r["west_fed_rel_err"] for r in results[unit]["records"] if "west_fed_rel_err" in r]
    assert len(errs) >= 8
    assert max(errs) < limit


def test_the_one_misprint_is_inconsistent_within_the_sheet_itself(ring, results):
    # a separator passes solubles unchanged: MATLAB's own S_ND in and out of the dewatering must agree
    assert set(MISPRINTS) == {("dewatering", "SLUDGE FOR DISPOSAL.S_ND"), ("plant", "SLUDGE FOR DISPOSAL.S_ND")}
    unit, key = "dewatering", "SLUDGE FOR DISPOSAL.S_ND"
    table, name = key.split(".")
    s_in = stream(ring, "ADM2ASM OUTPUT", names=ASM1_NAMES)[name]
    s_out = stream(ring, table, names=ASM1_NAMES)[name]
    assert abs(s_in - s_out) / s_in > 1e-3
    rec = next(r for r in results[unit]["records"] if f"{r['table']}.{r['name']}" == key)
    assert not rec["within"] and abs(rec["value"] - s_in) < 1e-12


def test_the_thickener_keeps_solids_and_water(ring):
    feed = stream(ring, "SECONDARY WASTAGE SLUDGE", names=ASM1_NAMES)
    under, over = separate(feed, THICKENER)
    assert under["Q"] + over["Q"] == pytest.approx(feed["Q"], rel=1e-14)
    for n in ("X_I", "X_S", "X_BH", "X_BA", "X_P", "X_ND", "TSS"):
        assert under[n] * under["Q"] + over[n] * over["Q"] == pytest.approx(feed[n] * feed["Q"], rel=1e-12)
    assert under["TSS"] == pytest.approx(THICKENER.underflow_TSS_g_m3)
    assert under["TSS"] * under["Q"] == pytest.approx(THICKENER.TSS_removal * feed["TSS"] * feed["Q"])


def test_the_primary_clarifier_keeps_every_component_and_removes_by_its_retention_time(ring):
    feed = stream(ring, "INPUT WASTEWATER", names=ASM1_NAMES)
    sludge, effluent = primary_steady_state(feed)
    p = PrimaryClarifierParameters()
    assert sludge["Q"] == pytest.approx(p.f_PS * feed["Q"]) and sludge["Q"] + effluent["Q"] == pytest.approx(feed["Q"])
    for n in ASM1_NAMES.values():
        if n in ("TSS", "Q", "T"):
            continue
        assert sludge[n] * sludge["Q"] + effluent[n] * effluent["Q"] == pytest.approx(feed[n] * feed["Q"], rel=1e-12)
    # 1 h of retention: the Otterpohl formula's 47.7 % of the particulates settle (the ring test's stream)
    removal = particulate_removal(feed["Q"], p)
    assert effluent["X_S"] == pytest.approx((1 - removal) * feed["X_S"]) and effluent["S_S"] == feed["S_S"]
    assert float(particulate_removal(2 * feed["Q"], p)) < removal  # less time, less settles
    with pytest.raises(ValueError, match="f_PS must be < 1"):
        PrimaryClarifierParameters(f_PS=1.0)
    with pytest.raises(ValueError, match="primary clarifier inflow: missing field.*T"):
        primary_steady_state({k: v for k, v in feed.items() if k != "T"})


def test_at_15_degc_the_bsm2_temperature_laws_give_the_bsm1_values_and_move_with_temperature():
    assert asm1_at(15.0) == ASM1()
    assert S_O_sat_at(15.0) == pytest.approx(8.0, rel=1e-12) and kla_factor(15.0) == 1.0
    cold = asm1_at(10.0)
    moved = (cold.mu_H, cold.b_H, cold.mu_A, cold.b_A, cold.k_h, cold.k_a)
    assert moved == pytest.approx((3.0, 0.2, 0.3, 0.03, 2.5, 0.04))
    assert S_O_sat_at(20.0) < 8.0 < S_O_sat_at(10.0)  # warmer water holds less oxygen
    assert kla_factor(20.0) == pytest.approx(1.024 ** 5)
    with pytest.raises(ValueError, match="temperature must be within"):
        asm1_at(80.0)


def test_the_carbon_dose_adds_its_cod_and_flow_to_reactor_1():
    fed = {n: 10.0 for n in ("S_I", "S_S", "X_I", "X_S", "X_BH", "X_BA", "X_P", "S_O", "S_NO", "S_NH", "S_ND", "X_ND",
                             "S_ALK")}
    fed["Q"] = 998.0
    mixed = with_carbon(fed, CarbonDosing(Q_m3_d=2.0, COD_g_m3=400000.0))
    assert mixed["Q"] == 1000.0
    assert mixed["S_S"] * 1000.0 == pytest.approx(10.0 * 998.0 + 800000.0)
    assert mixed["X_I"] * 1000.0 == pytest.approx(10.0 * 998.0)


def _asm_N(c, ip):
    return (c["S_NH"] + c["S_ND"] + c["X_ND"] + ip.f_N_bac * (c["X_BH"] + c["X_BA"]) + ip.f_N_xI * (c["X_I"] + c["X_P"])
            + ip.f_N_sI_asm * c["S_I"])


def _adm_N(c, ip):
    p = ADM1Parameters()
    bio = sum(c[n] for n in ("X_su", "X_aa", "X_fa", "X_c4", "X_pro", "X_ac", "X_h2"))
    return 14000 * (c["S_IN"] + p.N_aa * (c["S_aa"] + c["X_pr"]) + p.N_xc * c["X_c"] + p.N_I * (c["S_I"] + c["X_I"])
                    + p.N_bac * bio)


def test_the_interfaces_conserve_cod_and_nitrogen(ring):
    ip = InterfaceParameters()
    sludge = {**stream(ring, "PRIMARY UNDERFLOW", names=ASM1_NAMES)}
    feed = asm_to_adm(sludge, 7.26)
    demand = sludge["S_O"] + ip.COD_equiv * sludge["S_NO"]  # oxygen and nitrate oxidise COD; nitrate N leaves as N2
    assert 1000 * sum(feed[n] for n in ADM_COD) == pytest.approx(sum(sludge[n] for n in ASM_COD) - demand, rel=1e-12)
    assert _adm_N(feed, ip) == pytest.approx(_asm_N(sludge, ip), rel=1e-12)
    digested = stream(ring, "DIGESTER OUTPUT")
    back = adm_to_asm(digested, digested["pH"], 14.86)
    assert sum(back[n] for n in ASM_COD) == pytest.approx(1000 * sum(digested[n] for n in ADM_COD), rel=1e-12)
    assert _asm_N(back, ip) == pytest.approx(_adm_N(digested, ip), rel=1e-12)
    assert back["T"] == 14.86 and feed["T"] == pytest.approx(35.0)


def test_bad_unit_inputs_and_settings_are_refused_naming_the_field(ring):
    feed = stream(ring, "SECONDARY WASTAGE SLUDGE", names=ASM1_NAMES)
    with pytest.raises(ValueError, match="missing field.*X_ND"):
        separate({k: v for k, v in feed.items() if k != "X_ND"}, THICKENER)
    with pytest.raises(ValueError, match="too thick"):
        separate(dict(feed, TSS=80000.0), THICKENER)
    with pytest.raises(ValueError, match="TSS_removal"):
        SeparatorParameters(TSS_removal=1.5, underflow_TSS_g_m3=7e4)
    with pytest.raises(ValueError, match="f_degrade_adm must be 0"):
        InterfaceParameters(f_degrade_adm=0.1)
    with pytest.raises(ValueError, match="ASM2ADM inflow: missing field.*S_ALK"):
        asm_to_adm({k: v for k, v in feed.items() if k != "S_ALK"}, 7.0)
    with pytest.raises(ValueError, match="ADM2ASM inflow: field.*X_ac"):
        adm_to_asm(dict(stream(ring, "DIGESTER OUTPUT"), X_ac=-1.0), 7.0, 15.0)


def test_the_validation_command_writes_every_compared_value(tmp_path, capsys):
    validation_main(["--units", "thickener,dewatering", "--out", str(tmp_path)])
    data = json.loads((tmp_path / "validation.json").read_text())
    assert [d["unit"] for d in data] == ["thickener", "dewatering"]
    assert all(d["all_within_tolerance"] for d in data)
    table = (tmp_path / "table.md").read_text()
    assert "(misprint)" in table and "**out**" not in table
    assert "1 misprint" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        validation_main(["--units", "clarifier"])
    assert "unknown clarifier; expected some of primary, activated_sludge, thickener" in capsys.readouterr().err


@pytest.fixture(scope="module")
def integrated():
    return validate(UNITS["plant"], ring_tables())


def test_the_whole_plant_at_steady_state_gives_the_ring_tests_indices_to_1e6(integrated):
    # EQI, OCI and every energy and sludge term of the BSM2 SS sheet, from the influent alone
    perf = [r for r in integrated["records"] if r["table"].startswith("PERFORMANCE")]
    indices = {"EQI_kgPU_d", "OCI", "AE_kWh_d", "PE_kWh_d", "ME_kWh_d", "HE_kWh_d", "CH4_kg_d", "SP_disposal_kgSS_d",
               "IQI_kgPU_d", "q_gas_m3_d", "EC_kgCOD_d"}
    assert {r["name"] for r in perf} >= indices
    assert all(r["within"] for r in perf)  # the effluent averages too, printed to 3-5 digits
    assert max(r["rel_err"] for r in perf if r["name"] in indices) < 1e-6  # printed to 7-8 digits


def test_every_stream_of_the_whole_plant_agrees_with_matlab_or_lies_inside_the_platforms_range(integrated):
    streams = [r for r in integrated["records"] if not r["table"].startswith("PERFORMANCE") and r["matlab"] is not None]
    assert len(streams) > 200
    outside = [r for r in streams if not r["within"] and not r["misprint"]]
    # MATLAB's sludge for disposal is 2e-5 off its own ADM2ASM output (its ode45 at reltol 1e-5 run to steady
    # state); WEST and we agree to 2e-7 there, and the platforms spread wider than our error
    assert {(r["table"], r["name"]) for r in outside} <= {("SLUDGE FOR DISPOSAL", n) for n in ("X_S", "X_P", "X_ND")}
    assert all(r["within_platform_range"] and r["west_fed_rel_err"] < 1e-6 for r in outside)
