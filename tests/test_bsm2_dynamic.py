"""The BSM2 plant in time (plant/bsm2/system.py): one DAE of the validated units, its evaluation, and
the stored open-loop run (experiments/setups/bsm2.py) against the OL sheet (experiments/bsm2_validation/dynamic.py)."""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

import experiments.bsm2_validation.dynamic as validation
import experiments.setups.bsm2 as dyn
from experiments.core.store import Store
from plant.bsm2.evaluation import dynamic_performance, steady_state_performance
from plant.bsm2.influent import CONSTANT, read_bsm2_influent
from plant.bsm2.layout import INFLUENT_ROW, OFFSETS, OUTPUT_NAMES, STATE_LAYOUT
from plant.bsm2.parameters import BSM2_LINE
from plant.bsm2.simulation import integrate
from plant.bsm2.steady_state import plant_steady_state, state_of
from plant.bsm2.system import build_bsm2_model


@pytest.fixture(scope="module")
def steady():
    row = read_bsm2_influent(CONSTANT).row(0)
    ss = plant_steady_state(row)
    return row, ss, build_bsm2_model()


def test_the_plants_dae_is_at_rest_at_the_validated_steady_state_of_its_units(steady):
    # the dynamic plant is assembled from the units validated alone: at their joint steady state every
    # derivative vanishes (a wrong connection, flow or temperature would move some state)
    row, ss, model = steady
    x, z = state_of(ss)
    ode, alg = (np.asarray(v).ravel() for v in model.dae(x, z, np.array([row[n] for n in INFLUENT_ROW])))
    scale = np.maximum(np.abs(x), 1e-3)
    for name, n in STATE_LAYOUT:
        o = OFFSETS[name]
        assert np.max(np.abs(ode[o:o + n]) / scale[o:o + n]) < 1e-9, name
    assert np.max(np.abs(alg)) < 1e-12


def test_a_day_on_the_constant_influent_keeps_the_steady_states_indices(steady):
    row, ss, model = steady
    x, z = state_of(ss)
    rows = np.tile([row[n] for n in INFLUENT_ROW], (97, 1))
    samples = integrate(model, rows, np.arange(97) / 96, x, z)
    dyn_perf = dynamic_performance(samples, BSM2_LINE, carbon_kgCOD_d=800.0, V_digester_m3=3400.0,
                                   t_start_d=0.0, t_end_d=1.0)
    ss_perf = steady_state_performance(ss, BSM2_LINE, carbon_kgCOD_d=800.0, V_digester_m3=3400.0)
    for k in ("EQI_kgPU_d", "OCI", "PE_kWh_d", "HE_kWh_d", "CH4_kg_d", "SP_disposal_kgSS_d", "IQI_kgPU_d"):
        assert dyn_perf[k] == pytest.approx(ss_perf[k], rel=1e-6), k
    assert dyn_perf["evaluated_days"] == pytest.approx(1.0, abs=1e-12)


def test_the_open_loop_run_is_stored_and_reused_only_for_its_exact_settings(tmp_path, monkeypatch):
    store = Store(tmp_path)
    short = dyn.OpenLoopSettings(days=0.25, t_start_d=0.0)
    first = dyn.load_or_run(short, store)
    assert first.t_d.size == 25

    def refuse(*a, **k):
        raise AssertionError("simulated again")
    monkeypatch.setattr(dyn, "integrate", refuse)
    again = dyn.load_or_run(short, store)
    assert np.array_equal(again.effluent, first.effluent) and np.array_equal(again.x_end, first.x_end)
    other = dataclasses.replace(short.solver, rtol=1e-7)
    with pytest.raises(AssertionError, match="simulated again"):
        dyn.load_or_run(dyn.OpenLoopSettings(days=0.25, t_start_d=0.0, solver=other), store)
    with pytest.raises(AssertionError, match="simulated again"):  # another influent file
        dyn.load_or_run(dataclasses.replace(short, influent=(("dyninfluent_bsm2.csv.gz", "0" * 64),)), store)
    with pytest.raises(ValueError, match="OpenLoopSettings.days must be within"):
        dyn.OpenLoopSettings(days=700.0)
    with pytest.raises(ValueError, match="SolverSettings.fixed_step"):
        dyn.OpenLoopSettings(solver=dataclasses.replace(short.solver, fixed_step="rk4"))


def test_the_open_loop_run_is_made_again_when_any_source_of_the_plant_it_runs_changes(tmp_path, monkeypatch):
    """The store key holds the plant's code the run runs, found by following the imports: a changed
    constant in a unit model (here the ASM1 kinetics, which no hand-kept list of BSM2 sources named) makes
    the run again in a new process; a changed docstring does not, nor a change in a module the run does not
    import (the BSM1 simulator)."""
    from experiments.core import store as store_module
    store = Store(tmp_path)
    short = dyn.OpenLoopSettings(days=1 / 96, t_start_d=0.0)
    dyn.load_or_run(short, store)
    real = store_module.plant_sources_of

    def sources_with(module, text):
        path = tmp_path / f"{module}.py"
        path.write_text(text)

        def patched(roots):
            out = dict(real(roots))
            if module in out:
                out[module] = path
            return out
        return patched

    def new_process(module, text):  # the digest is the code a process imported, taken once
        monkeypatch.setattr(store_module, "plant_sources_of", sources_with(module, text))
        store_module._CODE_VERSION.clear()

    asm1 = Path(real({"plant.units.asm1"})["plant.units.asm1"]).read_text()
    assert "plant.bsm1.simulator" not in real({"experiments.setups.bsm2"})
    monkeypatch.setattr(dyn, "integrate", lambda *a, **k: (_ for _ in ()).throw(AssertionError("simulated again")))
    new_process("plant.units.asm1", asm1.replace('"""', '"""Edited. ', 1))
    dyn.load_or_run(short, store)  # a docstring edited: the stored run
    new_process("plant.bsm1.simulator", "X = 1\n")
    dyn.load_or_run(short, store)  # a module it does not run: the stored run
    new_process("plant.units.asm1", asm1.replace("K_S: float = 10.0", "K_S: float = 10.5"))
    with pytest.raises(AssertionError, match="simulated again"):
        dyn.load_or_run(short, store)
    store_module._CODE_VERSION.clear()


def test_the_reactors_temperatures_conserve_the_heat_the_primary_effluent_brings(steady):
    # a warm primary tank and cold reactors: the reactors' heat changes by the heat the water through
    # them brings minus what leaves to the settler (the recycles stay inside): sum V_k dT_k/dt = q (T_p - T_5)
    row, ss, model = steady
    x, z = state_of(ss)
    x[OFFSETS["primary_T"]] = 20.0
    x[OFFSETS["tank_T"]:OFFSETS["tank_T"] + 5] = [14.0, 14.5, 15.0, 15.5, 16.0]
    d = np.array([row[n] for n in INFLUENT_ROW])
    ode = np.asarray(model.dae(x, z, d)[0]).ravel()
    eff, _, named = (np.asarray(v).ravel() for v in model.outputs(x, z, d))
    q_through = eff[13] + BSM2_LINE.Q_w_m3_d - named[OUTPUT_NAMES.index("Q_bypass")]
    heat = sum(V * dT for V, dT in zip(BSM2_LINE.volumes_m3, ode[OFFSETS["tank_T"]:OFFSETS["tank_T"] + 5],
                                        strict=True))
    assert heat == pytest.approx(q_through * (20.0 - 16.0), rel=1e-9)


@pytest.mark.slow
def test_the_609_day_open_loop_gives_the_ring_tests_indices_within_1e3(tmp_path):
    # about 8 min of one core: the whole dynamic influent from the steady state, evaluated over days 245-609
    res = validation.compare_open_loop(dyn.load_or_run(dyn.OpenLoopSettings(), Store(tmp_path)), dyn.OpenLoopSettings())
    by = {r["name"]: r for r in res["records"]}
    for name in ("EQI_kgPU_d", "IQI_kgPU_d", "AE_kWh_d", "PE_kWh_d", "ME_kWh_d", "HE_kWh_d", "CH4_kg_d",
                 "q_gas_m3_d", "SP_disposal_flow_kgSS_d", "OCI_SP_flow_only", "effluent_N_tot_g_m3", "SNH95_g_m3"):
        assert by[name]["rel_err"] < 1e-3, name
    # what is outside 1e-3 of MATLAB (the sludge production with the plant's solids inventory, two
    # violation times) is inside the platforms' range
    assert all(r["within_platform_range"] for r in res["records"] if not r["within"])
