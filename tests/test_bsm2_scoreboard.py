"""The BSM2 scoreboard (experiments/bsm2_scoreboard): the cascade tuned on BSM2, a scaled-down
scoreboard's outputs from its store, its targets, bad options named. Runs of 2 days."""
import json

import pytest

from experiments.bsm2_scoreboard import cli
from experiments.bsm2_scoreboard.analysis import targets
from experiments.bsm2_scoreboard.tuning import tune_bsm2_cascade


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    root = tmp_path_factory.mktemp("bsm2sb")
    outputs = cli.main(["--rows", "default,abac", "--days", "2", "--eval-from", "1", "--store", str(root / "store"),
                        "--out", str(root / "out"), "--no-progress"])
    return root, outputs


def test_the_cascade_tuned_on_bsm2_lowers_the_do_as_nh4_falls_and_its_feedforward_raises_it_with_the_load():
    cascade, info = tune_bsm2_cascade()
    assert info["fopdt"]["gain"] > 0 and info["fopdt"]["theta_d"] > 0     # more DO, less NH4, after a delay
    assert cascade.pi.K > 0 and cascade.pi.offset == 1.0                  # SIMC at the operating DO
    assert cascade.ff_gain_g_m3 > 0                                       # more load, more DO
    assert cascade.ff_reference_load_kg_d == pytest.approx(20648.36 * 23.8595 / 1000, rel=1e-4)


def test_a_scaled_down_scoreboard_writes_its_rows_from_the_store_and_the_abac_row_follows_its_nh4_setpoint(small):
    root, outputs = small
    data = json.loads(outputs["json"].read_text())
    assert set(data["rows"]) == {"default", "abac"}
    default, abac = data["rows"]["default"]["values"], data["rows"]["abac"]["values"]
    assert default["DO_setpoint_mean_g_m3"] == pytest.approx(2.0)
    assert abac["DO_setpoint_mean_g_m3"] < 1.5                            # NH4 below 1 g/m3 at DO 2: less air
    assert abac["AE_kWh_d"] < default["AE_kWh_d"]
    assert data["rows"]["default"]["published"] is None                   # not the protocol's window: no sheet
    assert "ABAC" in outputs["docs_table"].read_text() and outputs["report"].exists()
    again = cli.main(["--rows", "default,abac", "--days", "2", "--eval-from", "1", "--store", str(root / "store"),
                      "--out", str(root / "out2"), "--no-progress", "--plot-only"])
    assert json.loads(again["json"].read_text())["rows"] == data["rows"]  # from the store


def test_the_targets_compare_each_abac_row_with_the_default_and_the_published_rows_with_their_sheet():
    rows = {"default": {"label": "default", "values": {"AE_kWh_d": 4222.0, "S_NH_violation_percent": 0.4,
                                                        "EQI_kgPU_d": 5578.0, "OCI_SP_flow_only": 9447.0},
                        "published": {"EQI_kgPU_d": 5577.98, "OCI_SP_flow_only": 9447.24}},
            "abac": {"label": "ABAC", "values": {"AE_kWh_d": 4000.0, "S_NH_violation_percent": 0.5,
                                                  "EQI_kgPU_d": 5600.0, "OCI_SP_flow_only": 9300.0}, "published": None}}
    got = {t["target"].split(":")[0].split(" row")[0]: t["met"] for t in targets(None, rows)}
    assert got["the default closed loop (CL-IDEAL)"] is True
    assert got["ABAC, tanks 3-5"] is False                                # less air but more S_NH violation


def test_bad_options_are_named_before_any_work(tmp_path, capsys):
    with pytest.raises(SystemExit):
        cli.main(["--rows", "default,nmpc", "--store", str(tmp_path / "s")])
    assert "--rows: unknown row(s) ['nmpc']" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["--nh4-setpoint", "0", "--store", str(tmp_path / "s")])
    assert "--nh4-setpoint: expected (0, 20] g N/m3" in capsys.readouterr().err
