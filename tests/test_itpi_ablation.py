"""The ablation scaled down (a few days, one seed) through every code path, and its verdict rule."""
import json

import pytest

from experiments.core.store import Store, settings_key
from experiments.itpi_ablation import analysis as an
from experiments.itpi_ablation import cli
from experiments.itpi_ablation.run import load_cells
from experiments.itpi_ablation.settings import PAPER_CELL, AblationSettings, Cell, default_cells
from experiments.setups.presets import preset


def test_the_grid_is_weather_by_cost_plus_the_state_variants_of_the_paper_cell():
    cells = default_cells()
    names = [c.name for c in cells]
    assert len(cells) == 8 and len(set(names)) == 8
    assert sum(c.state == "tank5" for c in cells) == 6                         # 2 weathers x 3 cost forms
    assert {c.state for c in cells if c.state != "tank5"} == {"effluent", "authors_wiring"}
    assert all((c.weather, c.cost) == PAPER_CELL[:2] for c in cells if c.state != "tank5")
    assert [c for c in cells if c.is_paper] == [Cell(*PAPER_CELL)]


def test_the_paper_cell_is_the_main_study_and_the_baselines_do_not_depend_on_the_agent_state():
    a = AblationSettings(seeds=3)
    paper = next(c for c in a.cells if c.is_paper)
    main = preset("paper")
    for arm in ("operator", "itpi_0d", "itpi_180d", "fixed_1.85"):
        assert settings_key(a.study(paper).run_settings(arm, 2)) == settings_key(main.run_settings(arm, 2))
    wiring = Cell(*PAPER_CELL[:2], "authors_wiring")
    assert a.study(wiring).run_settings("operator", 1) == a.study(paper).run_settings("operator", 1)
    assert a.study(wiring).run_settings("itpi_0d", 1) != a.study(paper).run_settings("itpi_0d", 1)
    assert len(a.all_runs()) == 6 * 3 * 3 + 8 * 2 * 3                          # baselines shared by state cells


@pytest.mark.parametrize("cell, message", [
    (("monthly", "consistent"), "unknown weather 'monthly'; expected one of ['daily', 'blocks']"),
    (("daily", "authors"), "unknown cost 'authors'; expected one of ['consistent', 'authors_fines_div10'"),
    (("daily", "consistent", "tank9"), "unknown state 'tank9'; expected one of ['tank1'"),
])
def test_unknown_cell_choices_list_the_valid_names(cell, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        Cell(*cell)


def _row(cell, arm, pct, outcome):
    return {"cell": cell, "arm": arm, "label": arm, "saving_percent": (pct, 0.1), "saving_kEUR": (pct, 0.1),
            "outcome": outcome, "n_seeds": 3}


def test_the_verdict_names_the_choice_that_flips_the_outcome():
    rows = [_row("daily/consistent/tank5", "itpi_0d", -0.5, "loses"),
            _row("blocks/consistent/tank5", "itpi_0d", 0.8, "beats"),
            _row("daily/authors_fines_div10/tank5", "itpi_0d", -0.4, "loses"),
            _row("blocks/authors_fines_div10/tank5", "itpi_0d", 0.6, "beats")]
    lines = an.verdict(rows, ("itpi_0d",))
    assert lines[0] == "Deciding: weather."
    assert any(line.startswith("The weather decides in 2 of 2 comparisons") for line in lines)
    assert any(line.startswith("The cost changes no outcome (2 comparisons") for line in lines)
    paper = "In the paper cell (blocks/authors_fines_div10/tank5): no instruction beats the operator (+0.60 %)"
    assert paper in lines[-1]


def test_the_ablation_runs_scaled_down_and_its_report_says_what_ran(tmp_path, pdf_text):
    argv = ["--days", "4", "--warmup", "1,1", "--seeds", "1", "--settings", "operator,fixed_1.85,itpi_0d,itpi_1d",
            "--store", str(tmp_path / "store"), "--out", str(tmp_path / "out"), "--no-progress", "--workers", "1"]
    out = cli.main(argv)
    rows = [line.split(",") for line in out["table"].read_text().splitlines()[1:]]
    assert len(rows) == 8 * 3                                          # 8 cells x 3 settings beside the operator
    assert {r[7] for r in rows} <= {"beats", "loses", "ties"}
    pages = pdf_text(out["report"])
    for text in ("4 simulated days", "a 2-d warm-up (1 d constant influent, 1 d dry files)", "Deciding",
                 "authors_wiring: nitrate of tank 2", "blocks/authors_fines_div10/tank5 (the paper preset)",
                 "core-hours", "wall time", "own wall times add up to"):
        assert text in pages, text
    timing = json.loads((tmp_path / "out" / "data" / "itpi_ablation" / "timing.json").read_text())
    assert timing["wall_s"] > 0
    settings = cli.build_settings(cli.parser().parse_args(argv))
    cells = load_cells(settings, Store(tmp_path / "store"))
    for s in an.share_rows(cells):
        assert s["energy"] + s["sludge"] + s["fines"] == pytest.approx(1.0)
    consistent = next(s for s in an.share_rows(cells) if s["cell"] == "daily/consistent/tank5")
    authors = next(s for s in an.share_rows(cells) if s["cell"] == "daily/authors_fines_div10/tank5")
    assert authors["sludge"] < 0.01 < consistent["sludge"]                      # the authors' sludge is / 1000
    again = cli.main(argv + ["--plot-only"])                                    # plot() only reads the store
    assert again["table"].read_text() == out["table"].read_text()


@pytest.mark.parametrize("argv, message", [
    (["--cells", "daily"], "--cells: 'daily' must be WEATHER/COST[/STATE]"),
    (["--cells", "daily/cheap"], "unknown cost 'cheap'"),
    (["--warmup", "1,1", "--settings", "itpi_0d,pid"], "unknown arm 'pid'"),
    (["--warmup", "1"], "--warmup must be CONSTANT_DAYS,DRY_DAYS"),
    (["--cells", ""], "--cells '' names no cell"),
    (["--settings", " , "], "--settings ' , ' names no arm"),
    (["--warmup", "2,2"], "--days 4 must be longer than the blocks weather's warm-up (4 d)"),
    ([], "--days 4 must be longer than the blocks weather's warm-up (112 d)"),
    (["--warmup", "1,1", "--settings", "operator,fixed_1.20"], "no ITPI agent among"),
    (["--warmup", "1,1", "--days", "100000000000"],
     "--days / ITPIStudySettings.days must be an integer from 1 to 36500"),
])
def test_the_ablation_cli_rejects_bad_input_before_any_work(tmp_path, capsys, argv, message):
    with pytest.raises(SystemExit):
        cli.main(["--days", "4", "--seeds", "1", "--store", str(tmp_path / "s")] + argv)
    assert message in capsys.readouterr().err
    assert not list((tmp_path / "s").glob("*.npz"))


def test_plot_only_on_an_empty_store_names_the_ablation_command(tmp_path, capsys):
    with pytest.raises(SystemExit):
        cli.main(["--days", "4", "--warmup", "1,1", "--seeds", "1", "--cells", "daily/consistent", "--settings",
                  "operator,fixed_1.20,fixed_1.85,itpi_0d,itpi_1d",
                  "--store", str(tmp_path / "s"), "--out", str(tmp_path / "o"), "--plot-only"])
    err = capsys.readouterr().err
    assert "itpi_ablation, cell daily/consistent/tank5: the store" in err and "lacks 5 of the 5 runs" in err
    assert "make them with python -m experiments.itpi_ablation" in err


def test_the_verdict_counts_the_cells_where_a_constant_and_where_an_agent_beat_the_operator():
    def row(cell, arm, outcome, pct):
        return {"cell": cell, "arm": arm, "outcome": outcome, "saving_percent": (pct, 0.0)}

    rows = [row("blocks/authors_fines_div10/tank5", "fixed_1.20", "beats", 0.3),
            row("blocks/authors_fines_div10/tank5", "itpi_0d", "beats", 0.2),
            row("daily/authors_fines_div10/tank5", "fixed_1.20", "beats", 0.1),
            row("daily/authors_fines_div10/tank5", "itpi_0d", "loses", -0.1)]
    line = an.verdict(rows, ("itpi_0d",))[-1]
    assert line == ("A constant 1.20 g/m3 beats the operator in 2 of 2 cells (blocks/authors_fines_div10/tank5, "
                    "daily/authors_fines_div10/tank5); an agent beats the operator in 1 cell "
                    "(blocks/authors_fines_div10/tank5).")
