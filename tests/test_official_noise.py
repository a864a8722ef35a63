"""The official BSM1 noise file as a noise source: its reader, the column each sensor class reads, the
reading from each run's start, and the refusal of runs longer than the file.

The file's layout is the one its README records (``plant/data/bsm1/README.md``): variable
``SENSORNOISE``, 20161 x 26, column 1 the time 0..14 d in 1-min steps, class A column 2, classes B0
and B1 column 3, class C0 column 4."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.io

from plant.instrumentation.noise import (
    OFFICIAL_NOISE_FILE,
    NoiseSequence,
    OfficialNoise,
    noise_for_run,
    official_noise_table,
    read_noise_file,
)
from plant.instrumentation.sensors import BSM1, BSM1_OFFICIAL_NOISE, Instrumentation, Sensor


@pytest.fixture(scope="module")
def table():
    return official_noise_table()


def _write(tmp_path, array, name="SENSORNOISE", file="noise.mat"):
    path = tmp_path / file
    scipy.io.savemat(path, {name: array})
    return path


def _good(rows=20161):
    t = np.arange(rows) / 1440.0
    return np.column_stack([t, np.random.default_rng(0).standard_normal((rows, 25))])


def test_the_shipped_noise_file_is_14_days_of_standard_normal_columns(table):
    assert table.shape == (20161, 26)
    assert table[0, 0] == 0.0 and table[-1, 0] == pytest.approx(14.0, abs=1e-12)
    assert np.abs(np.diff(table[:, 0]) - 1 / 1440).max() < 1e-12
    sd = table[:, 1:].std(axis=0)
    assert np.all(np.abs(sd - 1) < 0.02) and np.all(np.abs(table[:, 1:].mean(axis=0)) < 0.05)
    assert official_noise_table() is table  # read once per process
    assert not table.flags.writeable


def test_each_sensor_reads_the_file_column_of_its_class_from_the_runs_start(table):
    """DO (A), TSS (A) and flow (A) read column 2, nitrate and NH4 (B0) column 3, a class-C0 sensor
    column 4; time t of a run starting at t0 reads the row of t - t0, linearly between rows."""
    inst = BSM1_OFFICIAL_NOISE.with_sensor(Sensor("tank3.S_NH", "C0", 0.0, 20.0))
    columns = {"A": 1, "B0": 2, "C0": 3}  # 0-based: column 1 is the time
    for t0 in (0.0, 14.0, 3.25):
        noise = OfficialNoise(inst, t0)
        k = np.array([0, 1, 777, 20159, 20160])
        e = noise.at(t0 + k / 1440.0)
        for j, sen in enumerate(inst.stateful_sensors):
            np.testing.assert_allclose(e[j], table[k, columns[sen.sensor_class]], rtol=0, atol=1e-9)
        mid = noise.at(t0 + 100.25 / 1440.0)
        for j, sen in enumerate(inst.stateful_sensors):
            c = columns[sen.sensor_class]
            assert mid[j] == pytest.approx(0.75 * table[100, c] + 0.25 * table[101, c], abs=1e-9)
    knots = OfficialNoise(inst, 0.0).knots(15 / 1440, 15 / 1440)
    np.testing.assert_allclose(knots[0], table[15:31, 1], atol=1e-9)  # one knot a minute


def test_official_noise_before_the_start_or_after_14_days_is_refused():
    noise = OfficialNoise(BSM1_OFFICIAL_NOISE, 2.0)
    with pytest.raises(ValueError, match="covers 14 d from the run's start t0 = 2 d"):
        noise.at(16.01)
    with pytest.raises(ValueError, match="covers 14 d"):
        noise.at(1.99)


def test_a_run_longer_than_the_noise_file_is_refused_in_one_line_and_the_seeded_source_takes_it():
    with pytest.raises(ValueError, match="the run lasts 14.0104 d but the official BSM1 noise file covers 14 d") as exc:
        noise_for_run(BSM1_OFFICIAL_NOISE, 0, 0.0, 1345, 1 / 96)
    assert "\n" not in str(exc.value) and "noise_source='seeded'" in str(exc.value)
    assert isinstance(noise_for_run(BSM1_OFFICIAL_NOISE, 0, 5.0, 1344, 1 / 96), OfficialNoise)
    assert isinstance(noise_for_run(BSM1, 0, 0.0, 100 * 96, 1 / 96), NoiseSequence)
    # with the noise off there is nothing to read: any length
    quiet = dataclasses.replace(BSM1_OFFICIAL_NOISE, noise=False)
    assert not noise_for_run(quiet, 0, 0.0, 100 * 96, 1 / 96).at(50.0).any()


def test_the_default_noise_source_is_the_seeded_generator():
    assert Instrumentation().noise_source == "seeded" and BSM1.noise_source == "seeded"
    assert BSM1_OFFICIAL_NOISE == dataclasses.replace(BSM1, noise_source="official")
    assert "official BSM1 noise file" in BSM1_OFFICIAL_NOISE.describe()
    assert "official" not in BSM1.describe()


def test_an_unknown_noise_source_is_named():
    with pytest.raises(ValueError, match=r"Instrumentation.noise_source must be one of \['seeded', 'official'\], "
                                         r"got 'file'"):
        dataclasses.replace(BSM1, noise_source="file")


def test_a_good_noise_file_reads_back(tmp_path):
    a = _good()
    np.testing.assert_array_equal(read_noise_file(_write(tmp_path, a)), a)
    np.testing.assert_array_equal(read_noise_file(OFFICIAL_NOISE_FILE), official_noise_table())


def test_a_missing_or_unreadable_noise_file_is_named(tmp_path):
    with pytest.raises(ValueError, match=r"nowhere\.mat: noise file not found; expected a MAT-file with the "
                                         r"variable 'SENSORNOISE', 20161 x 26 doubles"):
        read_noise_file(tmp_path / "nowhere.mat")
    bad = tmp_path / "text.mat"
    bad.write_text("t, noise\n0, 1.0\n")
    with pytest.raises(ValueError, match=r"text\.mat: not a readable MAT-file .*expected a MAT-file"):
        read_noise_file(bad)


def test_a_noise_file_with_another_variable_name_is_named(tmp_path):
    path = _write(tmp_path, _good(), name="NOISE")
    with pytest.raises(ValueError, match=rf"{path.name}: no variable 'SENSORNOISE' \(found \['NOISE'\]\)"):
        read_noise_file(path)


@pytest.mark.parametrize("shape", [(20161, 25), (20160, 26), (26, 20161)])
def test_a_noise_file_of_the_wrong_shape_is_named(tmp_path, shape):
    a = _good() if shape != (26, 20161) else _good().T
    a = a[:shape[0], :shape[1]]
    path = _write(tmp_path, a)
    with pytest.raises(ValueError, match=rf"{path.name}: SENSORNOISE is {shape[0]} x {shape[1]} float64; "
                                         r"expected .*20161 x 26 doubles, column 1 the time 0..14 d in steps of 1 min"):
        read_noise_file(path)


def test_a_noise_file_on_another_time_grid_is_named_with_the_row(tmp_path):
    a = _good()
    a[:, 0] *= 2  # 2-min steps, 28 days
    with pytest.raises(ValueError, match=r"row 2 has time 0.00138.* d, expected 0.000694.* d \(column 1 must be "
                                         r"0..14 d in steps of 1 min\)"):
        read_noise_file(_write(tmp_path, a))
    a = _good()
    a[5000, 0] += 1e-6  # one sample off the grid by 0.09 s
    with pytest.raises(ValueError, match="row 5001 has time"):
        read_noise_file(_write(tmp_path, a))


def test_a_noise_file_with_a_non_finite_value_is_named_with_row_and_column(tmp_path):
    a = _good()
    a[123, 2] = np.nan
    with pytest.raises(ValueError, match=r"SENSORNOISE row 124, column 3 is nan; expected finite noise values"):
        read_noise_file(_write(tmp_path, a))


@pytest.fixture(scope="module")
def official_sim():
    from plant.bsm1.simulator import Simulator
    return Simulator(instrumentation=BSM1_OFFICIAL_NOISE)


def test_a_simulation_reads_the_official_noise_from_its_own_start(official_sim, table, bsm1_data):
    """What the controller reads at sample k of a run starting at t0 = 5 d is the noise-free reading plus
    sd x the file's row 15 k (the 15-min samples are every 15th row), each sensor its class's column."""
    from plant.inputs.influent import Influent, read_influent
    from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
    from plant.simulation.contract import FixedOperation
    from plant.simulation.loop import Stepping
    dry = read_influent(bsm1_data / "dryinfluent.ascii").slice(0, 8)
    later = Influent(dry.t_d + 5.0, dry.data, dry.weather, dry.source, dry.meta)
    run = Stepping(official_sim, later, official_sim.initial_guess(), n_steps=4)
    op = FixedOperation(DEFAULT_CLOSED_LOOP).act(run.observation())[0]
    run.advance(op)
    run.advance(op)
    columns = {"A": 1, "B0": 2}
    for k in (1, 2):
        m, y = run.measurements(k), official_sim.read_sensors(run.X[k], run.D[k])
        for sen, clean in zip(BSM1_OFFICIAL_NOISE.sensors, y, strict=True):
            e = table[15 * k, columns[sen.sensor_class]]
            if sen.range_min < clean + sen.noise_sd * e < sen.range_max:
                # abs: the influent file's 15-min step, rounded to 1e-9 d, puts sample k 1e-6 min off the noise grid
                assert m[sen.signal] == pytest.approx(clean + sen.noise_sd * e, rel=0, abs=1e-5 * sen.noise_sd), \
                    (k, sen.signal)


def test_a_simulation_longer_than_the_noise_file_is_refused_before_any_step(official_sim, bsm1_data):
    from plant.inputs.influent import Influent, read_influent
    from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
    from plant.simulation.contract import FixedOperation
    from plant.simulation.loop import simulate
    dry = read_influent(bsm1_data / "dryinfluent.ascii")
    long = Influent.concatenate([dry, dry])
    with pytest.raises(ValueError, match="the run lasts 14.0104 d but the official BSM1 noise file covers 14 d"):
        simulate(official_sim, FixedOperation(DEFAULT_CLOSED_LOOP), long, official_sim.initial_guess(), n_steps=1345)


def test_a_report_says_where_the_noise_comes_from():
    from experiments.core.pages import sensor_line
    official = sensor_line(BSM1_OFFICIAL_NOISE, "the loops")
    assert "the official BSM1 noise file" in official and "read from each run's start" in official
    assert "seeded by the run's seed" in sensor_line(BSM1, "the loops") and "official" not in sensor_line(BSM1, "x")
