"""Influent reader (format and bad input) and the calibration of the built-in influent."""
import hashlib
import warnings
from pathlib import Path

import numpy as np
import pytest

from plant.bsm1.evaluation import influent_statistics
from plant.inputs.builtin_influent import WeatherEvents, builtin_influent
from plant.inputs.influent import InfluentFileError, read_influent
from plant.units.components import IDX, N_COMP

GOOD = "0\t63.6\t31.4\t224.3\t58.4\t30.2\t30\t6.3\t11.8\t21477\n" \
       "0.0104166\t61.6\t31.4\t224.3\t58.4\t30.2\t30\t6.1\t11.8\t21474\n"


def test_reads_ten_column_file(bsm1_data):
    dry = read_influent(bsm1_data / "dryinfluent.ascii")
    assert len(dry) == 1344
    assert dry.dt_d == pytest.approx(1 / 96, abs=1e-8)
    assert dry.data[0, IDX["S_S"]] == pytest.approx(63.63455)
    assert dry.data[0, IDX["S_I"]] == 30
    assert np.all(dry.data[:, IDX["S_ALK"]] == 7.0)
    assert np.all(dry.data[:, IDX["X_BA"]] == 0.0)
    assert dry.Q[0] == 21477


def test_reads_sixteen_column_file(bsm1_data, reference):
    const = read_influent(bsm1_data / "constinfluent.ascii")
    ic = reference["influent_constant"]
    assert const.data[0, IDX["X_S"]] == pytest.approx(ic["X_S"])
    assert const.Q[0] == ic["Q"]


@pytest.mark.parametrize("text, expected", [
    ("", "empty influent file"),
    (GOOD + "0.02\t1\t2\t3\n", ":3: expected 10 columns"),
    ("0 1 2 3 4\n", ":1: expected 10 columns"),
    (GOOD.replace("224.3", "abc", 1), ":1: column 4 is not a number: 'abc'"),
    (GOOD.replace("21474", "-5"), ":2: negative flow Q [m3/d]"),
    (GOOD.replace("0.0104166", "0"), ":2: time 0.0 d does not increase"),
    (GOOD.replace("58.4", "-1", 1), ":1: negative concentration X_I"),
    (GOOD.replace("21474", "1e12"), ":2: flow Q [m3/d] = 1e+12 is above 1e+07, not a plausible influent"),
    (GOOD.replace("58.4", "5e7", 1), ":1: concentration X_I [g/m3] = 5e+07 is above 1e+06"),
])
def test_malformed_file_names_file_line_and_expectation(tmp_path, text, expected):
    path = tmp_path / "bad.ascii"
    path.write_text(text)
    with pytest.raises(InfluentFileError) as info:
        read_influent(path)
    assert str(path) in str(info.value)
    assert expected in str(info.value)


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(InfluentFileError, match="cannot read influent file"):
        read_influent(tmp_path / "nope.ascii")


def _week_stats(influent, start):
    sl = slice(start, start + 672)
    return influent_statistics(influent.data[sl, :N_COMP], influent.Q[sl])


def test_builtin_dry_week_matches_official_dry_file(bsm1_data):
    official = _week_stats(read_influent(bsm1_data / "dryinfluent.ascii"), 672)
    built = _week_stats(builtin_influent(["dry"] * 7), 0)
    for name in ("S_I", "S_S", "X_I", "X_S", "X_BH", "S_NH", "S_ND", "X_ND", "TSS", "COD", "TKN"):
        assert built[name] == pytest.approx(official[name], rel=0.02), name
    for name in ("Q_mean", "Q_min", "Q_max"):
        assert built[name] == pytest.approx(official[name], rel=0.05), name


def test_builtin_dry_week_keeps_the_diurnal_and_weekly_pattern(bsm1_data):
    official = read_influent(bsm1_data / "dryinfluent.ascii").Q[:672].reshape(7, 96)
    built = builtin_influent(["dry"] * 7).Q.reshape(7, 96)
    # the weekend (days 5, 6) carries less flow, and the daily cycles correlate strongly
    assert built[5:].mean() < 0.9 * built[:5].mean()
    assert built.mean(axis=1) == pytest.approx(official.mean(axis=1), rel=0.01)
    for day in range(7):
        assert np.corrcoef(built[day], official[day])[0, 1] > 0.9


def test_builtin_rain_day_comparable_to_rain_file(bsm1_data):
    rain_file = read_influent(bsm1_data / "raininfluent.ascii")
    dry_file = read_influent(bsm1_data / "dryinfluent.ascii")
    days = ["dry", "rain", "rain", "dry", "dry", "dry", "dry"]
    b = builtin_influent(days)
    dry = builtin_influent(["dry"] * 7)
    rain_peak = rain_file.Q[672:].max()
    assert b.Q.max() == pytest.approx(rain_peak, rel=0.1)
    # dilution: the loads of a rain day are those of the dry day
    for c in ("S_NH", "X_S", "S_S"):
        assert (b.column(c) * b.Q)[96:288].sum() == pytest.approx((dry.column(c) * dry.Q)[96:288].sum(), rel=1e-9)
    # extra volume per rain day like the file's plateau (20000 m3/d)
    extra_per_day = (b.Q - dry.Q)[96:288].sum() / 96 / 2
    file_extra = (rain_file.Q - dry_file.Q)[864:960].sum() / 96  # day 9 of the file: all rain
    assert extra_per_day == pytest.approx(file_extra, rel=0.1)
    assert b.weather[100] == "rain" and b.weather[0] == "dry"


def test_builtin_storm_day_comparable_to_first_storm_event(bsm1_data):
    storm_file = read_influent(bsm1_data / "storminfluent.ascii")
    dry_file = read_influent(bsm1_data / "dryinfluent.ascii")
    b = builtin_influent(["dry", "storm"])
    dry = builtin_influent(["dry", "dry"])
    ev = slice(840, 900)  # the first storm event of the file (t = 8.75 .. 9.375 d)
    assert b.Q.max() == pytest.approx(storm_file.Q[ev].max(), rel=0.1)
    for c in ("X_I", "X_S", "X_BH"):
        built_extra = ((b.column(c) - dry.column(c) * dry.Q / b.Q) * b.Q).sum() / 96
        file_extra = ((storm_file.column(c) * storm_file.Q - dry_file.column(c) * dry_file.Q)[ev]).sum() / 96
        assert built_extra == pytest.approx(file_extra, rel=0.05), c
    extra_volume = (b.Q - dry.Q).sum() / 96
    file_volume = (storm_file.Q - dry_file.Q)[ev].sum() / 96
    assert extra_volume == pytest.approx(file_volume, rel=0.15)


def test_builtin_rejects_bad_settings():
    with pytest.raises(ValueError, match="day 1 has unknown weather 'snow'"):
        builtin_influent(["dry", "snow"])
    with pytest.raises(ValueError, match="storm_taper"):
        WeatherEvents(storm_taper=2.0)
    with pytest.raises(ValueError, match="storm_start_h"):
        WeatherEvents(storm_start_h=23.0)
    with pytest.raises(ValueError, match="start_weekday"):
        builtin_influent(["dry"], start_weekday=9)


def test_shipped_data_are_the_official_files(bsm1_data):
    """The shipped data files and reference numbers are byte for byte the ones whose provenance their
    README.md records (the hashes of plant/data/SHA256SUMS, which the README tables repeat)."""
    from plant.infrastructure import shipped
    names = shipped.recorded()
    assert {"bsm1/constinfluent.ascii", "bsm1/dryinfluent.ascii", "bsm1/raininfluent.ascii",
            "bsm1/storminfluent.ascii", "bsm1/sensornoise_bsm1.mat", "prices/electricity_prices_2023.csv"} <= set(names)
    readme = (bsm1_data / "README.md").read_text()
    for name, digest in names.items():
        assert shipped.sha256(shipped.DATA_DIR / name) == digest, name
        if name.startswith("bsm1/"):
            assert digest in readme, name
    refs = Path(__file__).resolve().parents[1] / "experiments" / "data"
    ref = hashlib.sha256((refs / "bsm1_reference.json").read_bytes()).hexdigest()
    assert ref == "cb70b11ec352c67475d1f58380af77ca5a1f2c1e6c127d6b8f68c7b71a86ae1b"


def test_an_edited_shipped_file_is_named_in_a_warning_when_read(tmp_path, monkeypatch):
    from plant.infrastructure import shipped
    data = tmp_path / "data"
    (data / "bsm1").mkdir(parents=True)
    original = (shipped.DATA_DIR / "bsm1" / "constinfluent.ascii").read_text()
    (data / "bsm1" / "constinfluent.ascii").write_text(original)
    (data / "SHA256SUMS").write_text((shipped.DATA_DIR / "SHA256SUMS").read_text())
    monkeypatch.setattr(shipped, "DATA_DIR", data.resolve())
    monkeypatch.setattr(shipped, "MANIFEST", data / "SHA256SUMS")
    shipped.recorded.cache_clear()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            read_influent(data / "bsm1" / "constinfluent.ascii")  # as shipped: no warning
        (data / "bsm1" / "constinfluent.ascii").write_text(original.replace("3.0000000e+01", "3.1000000e+01", 1))
        with pytest.warns(shipped.ShippedDataWarning, match=r"constinfluent\.ascii differs from the one whose"):
            read_influent(data / "bsm1" / "constinfluent.ascii")
    finally:
        shipped.recorded.cache_clear()


def _official_lines(bsm1_data, name="dryinfluent.ascii") -> list[str]:
    return (bsm1_data / name).read_text().splitlines()


def test_binary_content_names_the_file_and_line(tmp_path, bsm1_data):
    path = tmp_path / "influent.bin"
    path.write_bytes(("\n".join(_official_lines(bsm1_data)[:3]) + "\n").encode() + bytes(range(256)))
    with pytest.raises(InfluentFileError, match=r"influent\.bin:4: binary content"):
        read_influent(path)
    path.write_bytes(b"0 1 2 3 4 5 6 7 8 \xe9\n")
    with pytest.raises(InfluentFileError, match=r"influent\.bin:1: byte 0xe9 at column 19 is not plain text"):
        read_influent(path)


def test_an_overlong_line_is_refused_without_reading_it_whole(tmp_path):
    import tracemalloc
    path = tmp_path / "one_line.ascii"
    path.write_bytes(b"1 " * 25_000_000)                                 # a 50 MB single line
    tracemalloc.start()
    with pytest.raises(InfluentFileError, match=r"one_line\.ascii:1: line longer than 1000 characters"):
        read_influent(path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 1_000_000                                              # bytes: the line is never read whole


def test_a_time_grid_with_a_gap_or_jitter_is_refused_where_it_happens(tmp_path, bsm1_data):
    lines = _official_lines(bsm1_data)
    gap = lines[:100] + lines[101:]                                      # one 15-min sample missing
    path = tmp_path / "gap.ascii"
    path.write_text("\n".join(gap) + "\n")
    with pytest.raises(InfluentFileError, match=r"gap\.ascii:101: time step 0\.0208.* d .*differs from the "
                                                r"file's step 0\.0104.*expected a uniform time grid"):
        read_influent(path)
    jitter = list(lines)
    fields = jitter[500].split()
    fields[0] = f"{float(fields[0]) + 0.002:.7f}"                        # 3 min late
    jitter[500] = "\t".join(fields)
    path.write_text("\n".join(jitter) + "\n")
    with pytest.raises(InfluentFileError, match=r"gap\.ascii:501: time step"):
        read_influent(path)


def test_a_flow_below_the_waste_flow_is_warned_with_file_and_line(tmp_path, bsm1_data):
    lines = _official_lines(bsm1_data)
    for k in range(200, 392):                                            # two days without inflow
        f = lines[k].split()
        f[-1] = "0"
        lines[k] = "\t".join(f)
    path = tmp_path / "outage.ascii"
    path.write_text("\n".join(lines) + "\n")
    with pytest.warns(RuntimeWarning, match=r"outage\.ascii:201: influent flow Q = 0 m3/d is below the BSM1 "
                                            r"waste flow 385 m3/d \(192 rows\)"):
        read_influent(path)


def test_a_run_longer_than_its_influent_says_how_long_each_is(sim, bsm1_data):
    from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
    from plant.simulation.contract import FixedOperation
    from plant.simulation.loop import simulate
    short = read_influent(bsm1_data / "dryinfluent.ascii").slice(0, 96)
    with pytest.raises(ValueError, match=r"influent 'dryinfluent\.ascii' has 96 samples \(0\.989583 d from t = 0 d\); "
                                         r"the run needs 192 steps \(2 d\)"):
        simulate(sim, FixedOperation(DEFAULT_CLOSED_LOOP), short, np.zeros(149), n_steps=192)
