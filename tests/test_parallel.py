"""The job runner: runs stored as they finish, Ctrl-C and errors stop a study fast, bad workers refused."""
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from controllers.registry import spec
from experiments.core.errors import RunsFailed
from experiments.core.parallel import available_cores, check_workers, run_all
from experiments.core.progress import Progress
from experiments.core.runs import RunSettings, SteadyStart
from experiments.core.store import Store
from plant.bsm1.simulator import PlantSetup
from plant.inputs.scenarios import RandomWeather


def _runs(n, days, controller=None):
    return [RunSettings(PlantSetup(), RandomWeather(days, s), controller or spec("fixed", do_setpoint_g_m3=1.5),
                        start=SteadyStart(1.5), seed=s, label=f"fixed_seed{s}") for s in range(n)]


@pytest.mark.parametrize("bad", [0, -1, 1000, 2.5, "2"])
def test_workers_outside_1_to_cores_are_refused(bad):
    with pytest.raises(ValueError, match=f"from 1 to {available_cores()}"):
        check_workers(bad)


def test_runs_are_stored_once_and_reused(tmp_path):
    store = Store(tmp_path)
    runs = _runs(2, 1)
    out = run_all(store, runs + runs[:1], workers=1, progress=False)       # a duplicate runs once
    assert set(out) == set(runs) and all(p.exists() for p in out.values())
    stamps = {p: p.stat().st_mtime_ns for p in out.values()}
    run_all(store, runs, workers=1, progress=False)
    assert {p: p.stat().st_mtime_ns for p in out.values()} == stamps        # nothing recomputed


def test_the_pool_gives_the_same_numbers_as_one_process(tmp_path):
    runs = _runs(2, 1)
    one, two = Store(tmp_path / "one"), Store(tmp_path / "two")
    run_all(one, runs, workers=1, progress=False)
    run_all(two, runs, workers=2, progress=False)
    for rs in runs:
        assert (one.load(rs).steps["cost_EUR"] == two.load(rs).steps["cost_EUR"]).all()


def test_a_failing_run_fails_alone_the_runs_in_flight_are_stored_and_a_rerun_makes_only_it(tmp_path):
    store = Store(tmp_path / "store")
    good = _runs(2, 1)
    bad = _runs(1, 30, spec("tests.failing:FailsLater"))[0]
    bad = RunSettings(bad.plant, bad.scenario, bad.controller, start=bad.start, seed=4, label="mine_seed4")
    with pytest.raises(RunsFailed) as exc:
        run_all(store, [bad, *good], workers=2, progress=False)
    message = str(exc.value)
    assert "1 of 3 runs failed (2 stored" in message
    assert re.search(r"run mine_seed4 \(controller tests\.failing:FailsLater\(\), seed 4\) failed: ControllerError: "
                     r"controller 'fails later' at t = 0\.0521 d: act\(\) raised RuntimeError: deliberate", message)
    assert [f.label for f in exc.value.failures] == ["mine_seed4"]
    assert exc.value.failures[0].t_d == pytest.approx(5 / 96)
    assert all(store.has(rs) for rs in good) and not store.has(bad)        # the run in flight finished
    stamps = {rs: store.path(rs).stat().st_mtime_ns for rs in good}
    with pytest.raises(RunsFailed, match="1 of 3 runs failed"):            # a rerun makes only the failed one
        run_all(store, [bad, *good], workers=2, progress=False)
    assert {rs: store.path(rs).stat().st_mtime_ns for rs in good} == stamps
    fixed = RunSettings(bad.plant, bad.scenario, spec("tests.failing:FailsLater", after_d=100.0), start=bad.start,
                        seed=4, days=1, label="mine_seed4")
    run_all(store, [fixed, *good], workers=1, progress=False)
    assert store.has(fixed)


def test_a_failure_in_one_process_is_named_as_in_the_pool(tmp_path):
    bad = _runs(1, 3, spec("tests.failing:FailsLater"))
    with pytest.raises(RunsFailed, match=r"run fixed_seed0 \(controller tests\.failing:FailsLater\(\), seed 0\)"):
        run_all(Store(tmp_path), bad + _runs(1, 1), workers=1, progress=False)
    assert Store(tmp_path).has(_runs(1, 1)[0])


def test_a_leftover_temporary_file_neither_counts_nor_blocks(tmp_path):
    """A save interrupted between writing and renaming leaves a temporary file: it is not a stored run,
    and the run is made and stored normally."""
    store = Store(tmp_path)
    (rs,) = _runs(1, 1)
    final = store.path(rs)
    leftover = final.with_name(f".{final.name}.12345.tmp.npz")
    leftover.write_bytes(b"half written")
    assert not store.has(rs)
    run_all(store, [rs], workers=1, progress=False)
    assert store.has(rs) and final.exists()


def test_ctrl_c_stops_a_study_within_seconds_and_keeps_finished_runs(tmp_path):
    """SIGINT to the process group of a running 2-worker study: it exits quickly, no worker survives."""
    script = tmp_path / "study.py"
    # a terminal delivers Ctrl-C; a test run started as a background job inherits SIGINT ignored, which
    # this process would inherit too: give it the terminal's default handler
    script.write_text(textwrap.dedent(f'''
        import signal
        import sys
        signal.signal(signal.SIGINT, signal.default_int_handler)
        sys.path.insert(0, {str(os.getcwd())!r})
        from tests.test_parallel import _runs
        from experiments.core.parallel import run_all
        from experiments.core.store import Store
        store = Store({str(tmp_path / "store")!r})
        run_all(store, _runs(1, 1), workers=1, progress=False)
        print("first stored", flush=True)
        run_all(store, _runs(6, 60)[1:], workers=2, progress=False)
    '''))
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        assert proc.stdout.readline().strip() == "first stored"
        time.sleep(3.0)                                                      # the pool is busy now
        t0 = time.monotonic()
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=20)
        assert time.monotonic() - t0 < 10
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode != 0 and "KeyboardInterrupt" in proc.stderr.read()
    left = subprocess.run(["pgrep", "-g", str(proc.pid)], capture_output=True, text=True).stdout.split()
    assert left == []                                                        # no worker left behind
    store = Store(tmp_path / "store")
    assert store.has(_runs(1, 1)[0])                                         # the finished run kept


def test_progress_bar_counts_weighted_steps(capsys):
    bar = Progress(100.0, "label", enabled=True, totals={"a": 50.0, "b": 50.0})
    bar.report("a", 30.0)
    bar.report("a", 20.0)                                                    # never goes back
    bar.report("b", 50.0)
    assert bar.bar.n == pytest.approx(80.0)
    bar.close()


def test_every_run_uses_one_blas_thread_so_its_numbers_do_not_depend_on_the_cores(tmp_path, monkeypatch):
    """IPOPT's and the EKF's linear algebra round differently on 1 and 2 OpenBLAS threads (the NMPC's
    set-points moved by 6e-15 in 12 decisions): every run sets one thread, even where the user asked
    for more, so one process and two workers give the same numbers to the last bit."""
    from threadpoolctl import threadpool_info
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    nmpc = spec("nmpc", forecast="perfect", horizon_d=0.25)
    runs = [RunSettings(PlantSetup(), RandomWeather(2, s), nmpc, start=SteadyStart(1.5), seed=s, days=0.1,
                        label=f"nmpc_seed{s}") for s in range(2)]
    one, two = Store(tmp_path / "one"), Store(tmp_path / "two")
    run_all(one, runs, workers=1, progress=False)
    assert {i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"} == {1}
    run_all(two, runs, workers=2, progress=False)
    for rs in runs:
        a, b = one.load(rs), two.load(rs)
        assert a.trace("DO5_setpoint_g_m3").tobytes() == b.trace("DO5_setpoint_g_m3").tobytes()
        assert a.steps["cost_EUR"].tobytes() == b.steps["cost_EUR"].tobytes()


def test_a_finished_run_the_store_cannot_take_is_kept_named_and_written_elsewhere(tmp_path, monkeypatch):
    import errno
    import tempfile

    import numpy as np

    from experiments.core.store import StoreError
    store = Store(tmp_path / "full")
    real = np.savez_compressed

    def savez(file, *args, **kwargs):  # the store's disk is full; the fallback's is not
        if str(file).startswith(str(store.root)):
            raise OSError(errno.EFBIG, "File too large")
        return real(file, *args, **kwargs)
    monkeypatch.setattr(np, "savez_compressed", savez)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    runs = _runs(2, 1)
    with pytest.raises(StoreError, match=r"2 finished run\(s\) could not be stored \(fixed_seed0, fixed_seed1\): "
                                         r"store: .*full/fixed_seed0-.*\.npz "
                                         r"could not be written \(OSError: File too large\).*written to "
                                         r".*wwtp-bench-unsaved/full") as exc:
        run_all(store, runs, workers=1, progress=False)
    assert set(exc.value.results) == set(runs) and len(exc.value.fallback_files) == 2
    assert not list(store.root.glob("*.npz")) and not list(store.root.glob(".*tmp*"))  # nothing half-written
    monkeypatch.setattr(np, "savez_compressed", real)
    for f in exc.value.fallback_files:  # moved into the store as the message says: the study goes on from them
        f.rename(store.root / f.name)
    assert all(store.has(rs) for rs in runs)


def test_a_stale_temporary_of_a_killed_write_is_removed_when_the_store_opens(tmp_path):
    store = Store(tmp_path)
    dead = tmp_path / ".fixed_seed0-0123.npz.999999999.tmp.npz"   # no process has this id
    mine = tmp_path / f".fixed_seed0-0123.npz.{os.getpid()}.tmp.npz"  # a write in progress
    dead.write_bytes(b"half"), mine.write_bytes(b"half")
    Store(store.root)
    assert not dead.exists() and mine.exists()


def test_a_slow_controller_moves_the_bar_by_wall_time_so_its_eta_counts_its_decisions(monkeypatch):
    """A controller taking seconds per decision reports every REPORT_EVERY_S of wall time, not only
    every PROGRESS_EVERY_STEPS steps, so the bar (and its ETA) sees its rate while it runs."""
    from experiments.core import progress
    clock = [0.0]
    monkeypatch.setattr(progress.time, "monotonic", lambda: clock[0])
    sent = []

    class Queue:
        def put(self, item):
            sent.append(item)

    report = progress.Reporter(Queue(), 7, 2.0)
    n = 96 * 30                                      # a 30-day run: reports_due every 5 days
    for k in range(1, 11):                           # ten 15-min steps of 5 s each
        clock[0] += 5.0
        report(k, n)
    assert sent == [(7, 2.0 * k) for k in range(1, 11)]
    sent.clear()
    for k in range(11, 21):                          # fast steps: only when due
        report(k, n)
    assert sent == []


def test_pool_workers_end_when_the_main_process_is_killed(tmp_path):
    """Before: killing a study's main process with SIGKILL (no handler runs) left its pool workers alive,
    still writing into the store. A worker now ends itself once its parent is gone."""
    import os
    import signal
    import subprocess
    import sys
    import time
    script = tmp_path / "main.py"
    pids = tmp_path / "pids.txt"
    script.write_text(
        "import os, sys, time\n"
        "from concurrent.futures import ProcessPoolExecutor\n"
        "from experiments.core.parallel import _init_worker\n"
        "def job(path):\n"
        "    with open(path, 'a') as f:\n"
        "        f.write(f'{os.getpid()}\\n')\n"
        "    time.sleep(60)\n"
        "if __name__ == '__main__':\n"
        "    pool = ProcessPoolExecutor(2, initializer=_init_worker, initargs=(None,))\n"
        "    [pool.submit(job, sys.argv[1]) for _ in range(2)]\n"
        "    time.sleep(60)\n")
    main = subprocess.Popen([sys.executable, str(script), str(pids)], cwd=str(tmp_path),
                            env=dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1])))
    deadline = time.time() + 30
    while time.time() < deadline and (not pids.exists() or len(pids.read_text().split()) < 2):
        time.sleep(0.1)
    workers = [int(p) for p in pids.read_text().split()]
    assert len(workers) == 2
    main.send_signal(signal.SIGKILL)
    main.wait()

    def alive(pid):  # a process that exited and waits to be reaped (a zombie) counts as ended
        try:
            state = Path(f"/proc/{pid}/status").read_text()
        except OSError:
            return False
        return "State:\tZ" not in state

    deadline = time.time() + 5
    while time.time() < deadline and any(alive(p) for p in workers):
        time.sleep(0.1)
    assert not any(alive(p) for p in workers)
