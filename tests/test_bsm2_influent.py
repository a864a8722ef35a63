"""The shipped BSM2 influent files and their reader (plant/bsm2/influent.py)."""
import gzip
import warnings

import numpy as np
import pytest

from experiments.setups.bsm2_ringtest import ASM1_NAMES, read_sheet, stream
from plant.bsm2.influent import CONSTANT, DYNAMIC, read_bsm2_influent
from plant.infrastructure.shipped import ShippedDataWarning
from plant.inputs.influent import InfluentFileError


def test_the_constant_influent_is_the_ring_tests_input_wastewater():
    row = read_bsm2_influent(CONSTANT).row(0)
    ref = stream(read_sheet("bsm2_ss_modular.csv"), "INPUT WASTEWATER", names=ASM1_NAMES)
    for name, value in ref.items():
        if name in row:
            assert row[name] == pytest.approx(value, rel=5e-8, abs=1e-12), name  # the file prints 8 digits


def test_the_dynamic_influent_is_609_days_at_15_minutes_with_its_temperature():
    d = read_bsm2_influent(DYNAMIC)
    t = d.influent.t_d
    assert t.size == 58465 and t[0] == 0.0 and t[-1] == pytest.approx(609.0)
    assert np.allclose(np.diff(t), 1 / 96, atol=2e-5)  # its times are printed to 1e-5 d
    assert 9.0 < d.T_C.min() < 10.0 and 20.0 < d.T_C.max() < 21.0  # the seasons
    assert d.influent.data[:, -1].max() > 60000.0  # flows the BSM2 bypasses


def test_a_bad_or_edited_bsm2_influent_is_refused_or_flagged_naming_the_file(tmp_path, monkeypatch):
    bad = tmp_path / "bad.csv"
    bad.write_text("0," * 21 + "0\n" + "0.5,1,2\n")
    with pytest.raises(InfluentFileError, match=r"bad.csv:2: expected 22 comma-separated columns"):
        read_bsm2_influent(bad)
    bad.write_text("0," * 21 + "x\n")
    with pytest.raises(InfluentFileError, match=r"bad.csv:1: column 22 is not a number: 'x'"):
        read_bsm2_influent(bad)
    with pytest.raises(InfluentFileError, match="cannot read"):
        read_bsm2_influent(tmp_path / "missing.csv.gz")
    # a shipped file whose content is not the recorded one warns (checked on a copy of the data folder)
    import plant.infrastructure.shipped as shipped
    data = tmp_path / "data"
    (data / "bsm2").mkdir(parents=True)
    edited = data / "bsm2" / CONSTANT.name
    with gzip.open(edited, "wt") as fh:
        fh.write(gzip.decompress(CONSTANT.read_bytes()).decode().replace("2.7226191e+001", "2.7226192e+001", 1))
    monkeypatch.setattr(shipped, "DATA_DIR", data)
    monkeypatch.setattr(shipped, "recorded", lambda: {f"bsm2/{CONSTANT.name}": shipped.sha256(CONSTANT)})
    shipped._checked.cache_clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        read_bsm2_influent(edited)
    assert any(issubclass(w.category, ShippedDataWarning) for w in caught)
    shipped._checked.cache_clear()
