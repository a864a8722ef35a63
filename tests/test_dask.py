"""Studies on a Dask cluster: the same stored numbers as the process pool, progress from the workers,
resume and errors as with the pool, an unreachable scheduler refused within seconds."""
import argparse
import time
from pathlib import Path

import distributed
import numpy as np
import pytest

from controllers.registry import spec
from experiments.core import parallel
from experiments.core.cli import add_store_options, executor_from_args
from experiments.core.dask_backend import DaskExecutor
from experiments.core.parallel import run_all
from experiments.core.runs import RunSettings, SteadyStart
from experiments.core.store import Store
from experiments.instruction_time.run import run as run_study
from experiments.setups.itpi import ITPIStudySettings, arm_specs
from plant.bsm1.simulator import PlantSetup
from plant.inputs.scenarios import RandomWeather

UNREACHABLE = "tcp://127.0.0.1:9"  # the discard port: nothing listens there


@pytest.fixture(scope="module")
def dask():
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=":0") as cluster:
        with distributed.Client(cluster) as client:
            yield DaskExecutor(client)


def _fixed_runs(n, days):
    return [RunSettings(PlantSetup(), RandomWeather(days, s), spec("fixed", do_setpoint_g_m3=1.5),
                        start=SteadyStart(1.5), seed=s, label=f"fixed_seed{s}") for s in range(n)]


def _same(a, b) -> None:
    assert a.steps.keys() == b.steps.keys() and a.traces.keys() == b.traces.keys()
    for k in a.steps:
        assert np.array_equal(a.steps[k], b.steps[k]), k
    for k in a.traces:
        assert np.array_equal(a.traces[k], b.traces[k]), k
    assert np.array_equal(a.final_state, b.final_state)
    for k in ("evaluation", "controller_state", "settings", "key"):
        assert a.meta.get(k) == b.meta.get(k), k


def test_a_study_on_a_dask_cluster_stores_the_same_numbers_as_the_process_pool(tmp_path, dask):
    settings = ITPIStudySettings(days=2, seeds=1, arms=arm_specs(("operator", "fixed_1.20", "itpi_0d")))
    pool, cluster = Store(tmp_path / "pool"), Store(tmp_path / "dask")
    run_study(settings, pool, workers=2, progress=False)
    run_study(settings, cluster, executor=dask, progress=False)
    runs = settings.all_runs()
    assert len(runs) == 3
    for rs in runs:
        _same(pool.load(rs), cluster.load(rs))


def test_progress_of_dask_workers_reaches_the_bar_before_the_run_ends(tmp_path, dask, monkeypatch):
    reports = []

    class Recording(parallel.Progress):
        def report(self, job, value):
            reports.append((job, value))
            super().report(job, value)

    monkeypatch.setattr(parallel, "Progress", Recording)
    (rs,) = _fixed_runs(1, 6)  # a report every 5 simulated days
    run_all(Store(tmp_path), [rs], executor=dask, progress=False)
    total = 6 * 96
    assert any(0 < value < total for _, value in reports) and reports[-1] == (0, total)


def test_dask_resumes_a_study_and_an_error_keeps_what_is_stored(tmp_path, dask):
    store = Store(tmp_path)
    first, second = _fixed_runs(2, 1)
    run_all(store, [first], workers=1, progress=False)
    stamp = store.path(first).stat().st_mtime_ns
    run_all(store, [first, second], executor=dask, progress=False)                 # only the missing one
    assert store.path(first).stat().st_mtime_ns == stamp and store.has(second)
    bad = RunSettings(PlantSetup(), RandomWeather(20, 0), spec("tests.failing:FailsLater"), start=SteadyStart(1.5),
                      label="bad")
    files = {p: p.stat().st_mtime_ns for p in tmp_path.iterdir()}
    t0 = time.monotonic()
    with pytest.raises(RuntimeError, match="deliberate failure"):
        run_all(store, [first, second, bad], executor=dask, progress=False)
    assert time.monotonic() - t0 < 30
    assert {p: p.stat().st_mtime_ns for p in tmp_path.iterdir()} == files and not store.has(bad)


def _args(*argv):
    ap = argparse.ArgumentParser()
    add_store_options(ap, default_store=Path("store"))
    return ap.parse_args(list(argv))


def test_an_unreachable_dask_address_fails_within_seconds_naming_it(tmp_path):
    t0 = time.monotonic()
    with pytest.raises(ValueError, match=f"--dask {UNREACHABLE}: no Dask scheduler answered at {UNREACHABLE}"):
        executor_from_args(_args("--dask", UNREACHABLE), connect_timeout_s=2.0)
    assert time.monotonic() - t0 < 10


def test_a_study_command_with_an_unreachable_dask_address_stops_before_touching_the_store(tmp_path, capsys):
    from experiments.controller_comparison.cli import main
    store = Store(tmp_path / "store")
    (rs,) = _fixed_runs(1, 1)
    run_all(store, [rs], workers=1, progress=False)
    before = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in store.root.iterdir()}
    t0 = time.monotonic()
    with pytest.raises(SystemExit) as exc:
        main(["--dask", UNREACHABLE, "--store", str(store.root), "--out", str(tmp_path / "out"), "--days", "1",
              "--scenarios", "dry", "--controllers", "fixed_2.0,operator", "--no-progress"])
    assert exc.value.code == 2 and time.monotonic() - t0 < 20
    assert UNREACHABLE in capsys.readouterr().err
    assert {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in store.root.iterdir()} == before


def test_workers_with_a_dask_address_are_refused_naming_the_option():
    with pytest.raises(ValueError, match="--workers 2"):
        executor_from_args(_args("--dask", UNREACHABLE, "--workers", "2"))


def test_dask_local_starts_a_cluster_of_one_thread_workers_and_runs_a_study(tmp_path):
    executor = executor_from_args(_args("--dask", "local", "--workers", "1"))
    try:
        assert list(executor.threads_per_worker().values()) == [1]
        (rs,) = _fixed_runs(1, 1)
        run_all(Store(tmp_path), [rs], executor=executor, progress=False)
        assert Store(tmp_path).has(rs)
    finally:
        executor.close()
