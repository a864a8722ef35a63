"""The store: a run is reused for exactly the settings that made it, and never trusted when damaged."""
import dataclasses
import json
import warnings

import numpy as np
import pytest

from controllers.registry import spec
from experiments.core.runs import RunSettings, SteadyStart
from experiments.core.store import Store, StoreError, settings_key
from plant.bsm1.parameters import PlantParameters
from plant.bsm1.simulator import PlantSetup
from plant.economics.cost import CostParameters
from plant.inputs.scenarios import RandomWeather, WeatherWeek
from plant.inputs.weather import WeatherSettings
from plant.instrumentation.loops import LocalLoops
from plant.simulation.result import SimulationResult
from plant.simulation.solver import SolverSettings
from plant.units.asm1 import ASM1Parameters

BASE = RunSettings(PlantSetup(), RandomWeather(2, 0), spec("itpi", instruction_time_d=1.0), CostParameters(),
                   SteadyStart(1.2), seed=0)
NMPC = dataclasses.replace(BASE, controller=spec("nmpc", forecast="diurnal"))
R = dataclasses.replace


def _changes():
    """(what, changed settings, the same settings built again from scratch) for every kind of setting."""
    p, loops = BASE.plant, BASE.plant.loops
    return [
        ("plant parameter", R(BASE, plant=R(p, params=R(p.params, asm1=R(p.params.asm1, mu_A=0.55)))),
         R(BASE, plant=PlantSetup(PlantParameters(asm1=ASM1Parameters()), LocalLoops(), SolverSettings()))),
        ("PI tuning", R(BASE, plant=R(p, loops=R(loops, do_tank5=R(loops.do_tank5, K=10.0)))),
         R(BASE, plant=R(p, loops=LocalLoops()))),
        ("ITPI setting", R(BASE, controller=spec("itpi", instruction_time_d=1.0, step=0.1)),
         R(BASE, controller=spec("itpi", instruction_time_d=1))),
        ("NMPC setting", R(NMPC, controller=spec("nmpc", forecast="diurnal", horizon_d=0.5)),
         R(NMPC, controller=spec("nmpc", forecast="diurnal", horizon_d=1.0))),
        ("price", R(BASE, cost=R(BASE.cost, price_energy_EUR_kWh=0.2)), R(BASE, cost=CostParameters())),
        ("weather", R(BASE, scenario=RandomWeather(2, 0, WeatherSettings(p_dry=0.6, p_rain=0.3))),
         R(BASE, scenario=RandomWeather(2, 0, WeatherSettings()))),
        ("weather seed", R(BASE, scenario=RandomWeather(2, 1)), R(BASE, scenario=RandomWeather(2, 0))),
        ("integrator tolerance", R(BASE, plant=R(p, solver=R(p.solver, rtol=1e-6))),
         R(BASE, plant=R(p, solver=SolverSettings(rtol=1e-5)))),
        ("controller seed", R(BASE, seed=1), R(BASE, seed=0)),
        ("start state", R(BASE, start=SteadyStart(2.0)), R(BASE, start=SteadyStart(1.2, 7.0))),
    ]


def _fake_result(value: float) -> SimulationResult:
    t = np.arange(3) / 96
    return SimulationResult(t, None, None, None, None, ("dry",) * 3, {}, {}, {"cost_EUR": np.full(2, value)},
                            {}, np.zeros(149))


@pytest.mark.parametrize("what, changed, rebuilt", _changes(), ids=[c[0] for c in _changes()])
def test_changing_a_setting_misses_the_store_and_changing_it_back_hits(tmp_path, what, changed, rebuilt):
    store = Store(tmp_path)
    base = NMPC if what == "NMPC setting" else BASE
    store.save(base, _fake_result(1.0))
    assert changed != base and settings_key(changed) != settings_key(base)
    assert store.load(changed) is None                                   # changed: recompute
    assert rebuilt == base and settings_key(rebuilt) == settings_key(base)
    hit = store.load(rebuilt)                                            # back: the stored run
    assert hit is not None and hit.steps["cost_EUR"][0] == 1.0


def test_the_label_is_not_part_of_the_key_but_the_model_version_is(tmp_path, monkeypatch):
    assert settings_key(R(BASE, label="other name")) == settings_key(BASE)
    store = Store(tmp_path)
    store.save(R(BASE, label="first"), _fake_result(5.0))
    assert store.load(R(BASE, label="second")).steps["cost_EUR"][0] == 5.0   # found under its first name
    key = settings_key(BASE)
    monkeypatch.setattr("experiments.core.store.MODEL_VERSION", "another")
    assert settings_key(BASE) != key


def test_official_files_are_keyed_by_content_not_location(tmp_path, bsm1_data):
    for name in ("dryinfluent.ascii", "raininfluent.ascii"):
        (tmp_path / name).write_bytes((bsm1_data / name).read_bytes())
    here, there = WeatherWeek("rain", str(bsm1_data)), WeatherWeek("rain", str(tmp_path))
    assert settings_key(here) == settings_key(there) != settings_key(WeatherWeek("rain"))
    (tmp_path / "raininfluent.ascii").write_bytes((bsm1_data / "raininfluent.ascii").read_bytes() + b"\n0 0\n")
    assert settings_key(WeatherWeek("rain", str(tmp_path))) != settings_key(here)


@pytest.mark.parametrize("damage", ["truncate", "bitflip", "garbage", "empty"])
def test_a_damaged_file_is_named_and_not_trusted(tmp_path, damage):
    store = Store(tmp_path)
    path = store.save(BASE, _fake_result(2.0))
    data = bytearray(path.read_bytes())
    if damage == "truncate":
        data = data[: len(data) // 2]
    elif damage == "bitflip":
        data[len(data) // 2] ^= 0xFF
    elif damage == "garbage":
        data = bytearray(b"corrupted")
    else:
        data = bytearray()
    path.write_bytes(bytes(data))
    with pytest.warns(RuntimeWarning, match=path.name):
        assert store.load(BASE) is None


def test_a_file_with_other_settings_under_this_key_is_not_trusted(tmp_path):
    store = Store(tmp_path)
    other = R(BASE, seed=5)
    store.save(other, _fake_result(3.0))
    store.path(other).rename(store.path(BASE))
    with pytest.warns(RuntimeWarning, match="other settings"):
        assert store.load(BASE) is None


def test_stored_settings_are_readable_json(tmp_path):
    store = Store(tmp_path)
    path = store.save(BASE, _fake_result(1.0))
    side = json.loads(path.with_suffix(".json").read_text())
    assert side["controller"]["name"] == "itpi" and side["plant"]["loops"]["do_tank5"]["K"] == 25.0
    assert SimulationResult.load(path).meta["settings"] == side


def test_save_is_atomic_and_leaves_no_temporary_files(tmp_path):
    store = Store(tmp_path)
    store.save(BASE, _fake_result(1.0))
    store.save(BASE, _fake_result(4.0))
    assert sorted(p.suffix for p in tmp_path.iterdir()) == [".json", ".npz"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert store.load(BASE).steps["cost_EUR"][0] == 4.0


def test_an_unusable_store_folder_fails_at_once(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(StoreError, match="is not a folder"):
        Store(blocker)
    with pytest.raises(StoreError, match="not writable"):
        Store(blocker / "sub")                       # a folder below a file cannot be made


UNLESS_DEFAULT = {  # every field left out of a key at its default, and that default: part of the keys' meaning
    ("plant.instrumentation.loops", "AmmoniaCascade", "tanks"): (5,),
    ("controllers.abac", "ABACSettings", "tanks"): (5,),
    ("controllers.abac", "ABACTuningSettings", "tanks"): (5,),
    ("controllers.operator", "OperatorSettings", "tanks"): (5,),
    ("controllers.registry", "FixedSettings", "tanks"): (5,),
    ("controllers.nmpc.settings", "NMPCSettings", "handles"): ("DO5",),
    ("controllers.nmpc.settings", "NMPCSettings", "q_a_min_m3_d"): 0.0,
    ("controllers.nmpc.settings", "NMPCSettings", "q_a_max_m3_d"): 92230.0,
    ("controllers.nmpc.settings", "NMPCSettings", "plan_price"): "tariff",
    ("plant.bsm2.control", "BSM2Control", "nh4_setpoint_g_m3"): 1.0,
}


def test_a_field_left_out_of_the_key_at_its_default_keeps_that_default():
    """A key made while such a field was at its default means that default: changing the default would
    make old keys mean new settings (plant.infrastructure.keys). Every such field of the project is listed here."""
    import ast
    import dataclasses
    import importlib
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    found = set()
    for path in [p for layer in ("plant", "controllers", "experiments") for p in (root / layer).rglob("*.py")]:
        text = path.read_text()
        if '"unless_default"' not in text:
            continue
        module = ".".join(path.relative_to(root).with_suffix("").parts)
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.ClassDef) and '"unless_default"' in ast.get_source_segment(text, node):
                cls = getattr(importlib.import_module(module), node.name)
                for f in dataclasses.fields(cls):
                    if f.metadata.get("store_key") == "unless_default":
                        found.add((module, node.name, f.name))
                        assert f.default == UNLESS_DEFAULT[(module, node.name, f.name)], (module, node.name, f.name)
    assert found == set(UNLESS_DEFAULT)
