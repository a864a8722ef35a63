"""Runs of a study on the available cores or a Dask cluster, stored as each finishes, with one
progress bar (ETA).

``run_all(store, runs)`` makes every ``RunSettings`` that the store does not hold yet and stores it
the moment it finishes, so an interrupted study resumes where it stopped, losing at most the runs in
progress. The runs go to any ``concurrent.futures.Executor`` (default: a local process pool of
``workers`` processes; one worker runs them in this process), e.g. ``DaskExecutor`` (a Dask cluster).

Who writes the store:
- our own process pool: each worker writes its run into the store (all on this machine);
- an executor given by the caller (Dask, or any other): the worker *returns* the run's result and
  this process writes it into the store. Workers on other machines so need no shared folder, only
  the same installed package; the runs a run builds on (its start state ``FromRun``, its teacher
  ``trained_by``) are read from the store here and sent with it, and any of those not stored yet is
  made in the worker's memory, never written on the worker's machine.

Progress: workers of our own pool report through a multiprocessing queue; an executor may offer
``progress_channel()`` -> a channel with ``sink`` (picklable: workers ``sink.put((job, steps))``),
``drain()`` (the reports so far, collected here) and ``close()``; ``DaskExecutor`` does, through
Dask's event topics (fire-and-forget messages: a report never blocks a run). Without one the bar
moves per finished run. A Dask worker runs one run at a time per process (a lock), since one process's
simulator is not shared between threads: start workers with ``--nthreads 1``.

Fail-safe:
- a run that fails (its controller raises or returns what the plant cannot take, the plant's solver
  fails) is that run's failure only: the other runs, those in flight included, finish and are stored,
  and ``run_all`` then raises ``RunsFailed`` naming each failed run (label, controller, seed, error
  and simulated time); a rerun makes only the runs not stored;
- a finished run the store cannot take (a full disk: the error names the file) is kept: tried once
  more, then written to a fallback folder (or kept in memory) and named in one ``StoreError`` at the
  end; the runs go on meanwhile;
- Ctrl-C (SIGINT to this process or its process group), or a failure of the pool itself (a worker
  process killed), cancels the queued runs and terminates the workers within seconds; finished runs
  stay stored;
- ``workers`` must be 1..cores (checked before any work);
- the bar is tqdm's: one line that updates in a terminal; when stderr is not a terminal (a CI log)
  it writes a plain line at most every ``log_every_s`` seconds instead of every update.
"""
from __future__ import annotations

import math
import multiprocessing
import os
import signal
import sys
import tempfile
import threading
import time
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from pathlib import Path
from queue import Empty

from plant.inputs.influent import STEPS_PER_DAY

from .errors import RunFailed, RunsFailed
from .progress import Progress, Reporter, step_weight
from .runs import FromRun, execute
from .store import Store, StoreError, settings_key


def available_cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def check_workers(workers: int | None) -> int:
    """The number of worker processes: ``workers`` if in 1..cores, default all cores."""
    cores = available_cores()
    if workers is None:
        return cores
    if not (isinstance(workers, int) and 1 <= workers <= cores):
        raise ValueError(f"workers must be an integer from 1 to {cores} (the cores of this machine), "
                         f"got {workers!r}")
    return workers


_QUEUE = None  # in a worker of our own pool: where progress goes


PARENT_WATCH_S = 0.5
"""How often a pool worker looks whether the process that started it is still there [s]."""


def _init_worker(queue) -> None:
    """Worker start: progress goes to ``queue``; SIGINT is left to the main process, which stops the
    workers itself (so a Ctrl-C to the process group cannot leave a half-dead pool); and the worker ends
    itself when the main process is gone (killed with SIGKILL, say, which no handler sees), rather than
    go on writing into the store (``watch_parent``)."""
    global _QUEUE
    _QUEUE = queue
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    watch_parent()


def watch_parent(every_s: float = PARENT_WATCH_S) -> threading.Thread:
    """A daemon thread that ends this process (exit status 70) once its parent process is gone: its
    parent id then changes (to the process that adopts orphans)."""
    parent = os.getppid()

    def watch():
        while os.getppid() == parent:
            time.sleep(every_s)
        os._exit(70)

    thread = threading.Thread(target=watch, name="watch-parent", daemon=True)
    thread.start()
    return thread


def failed_run(rs, exc: BaseException) -> RunFailed:
    """``exc`` raised by the run ``rs`` as a ``RunFailed`` naming the run, its controller and seed."""
    if isinstance(exc, RunFailed):
        return exc
    label = rs.label or "run"
    return RunFailed(f"run {label} (controller {rs.controller.describe()}, seed {rs.seed}) failed: "
                     f"{type(exc).__name__}: {exc}", label, float(getattr(exc, "t_d", math.nan)))


class _Job:
    """Picklable: make one run and store it; reports (job index, weighted steps) through a queue.
    A run that fails raises ``RunFailed`` (naming the run); a failure to store it is a ``StoreError``."""

    def __init__(self, store, weight: float):
        self.store, self.weight = store, weight

    def __call__(self, index, rs, queue=None) -> int:
        queue = queue if queue is not None else _QUEUE
        res = self.store.load(rs)
        if res is None:
            try:
                res = execute(rs, store=self.store, on_step=Reporter(queue, index, self.weight))
            except Exception as exc:
                raise failed_run(rs, exc) from exc
            try:
                self.store.save(rs, res)
            except StoreError as exc:  # a full disk, say: the result goes back to be kept, not lost
                return _Unsaved(res, str(exc))
        return None


class _Unsaved:
    """A finished run's result that could not be stored, with the reason."""

    def __init__(self, result, reason: str):
        self.result, self.reason = result, reason


class _Keeper:
    """The results the store could not take: tried once more, then written to a fallback folder (or
    kept in memory) and named in one ``StoreError`` at the end, so that nothing computed is lost."""

    def __init__(self, store):
        self.store, self.unsaved = store, []

    def keep(self, rs, result, reason: str) -> None:
        try:
            self.store.save(rs, result)
        except StoreError as exc:
            self.unsaved.append((rs, result, str(exc) or reason))

    def raise_if_any(self) -> None:
        if not self.unsaved:
            return
        fallback = Path(tempfile.gettempdir()) / "wwtp-bench-unsaved" / self.store.root.name
        written, results = [], {rs: res for rs, res, _ in self.unsaved}
        try:
            spare = Store(fallback)
            for rs, res, _ in self.unsaved:
                written.append(spare.save(rs, res))
            where = (f"they were written to {fallback}: move those files into {self.store.root} once it can take "
                     "them (their names are their keys), and the study goes on from them")
        except (StoreError, OSError) as exc:
            where = (f"nor could they be written to {fallback} ({exc}); they are kept in this error's .results "
                     "for a caller of run_all, and a command line loses them: free some space and run the same "
                     "command again (the runs stored before are kept)")
        names = ", ".join(rs.label or type(rs).__name__ for rs, _, _ in self.unsaved)
        err = StoreError(f"{len(self.unsaved)} finished run(s) could not be stored ({names}): "
                         f"{self.unsaved[0][2]}; {where}")
        err.results, err.fallback_files = results, written
        raise err


class _Given:
    """The store as a worker away from it sees it: the runs sent with the job (by key); any other
    run asked for is made here, kept in memory for this job, never written."""

    def __init__(self, results: dict):
        self.results = dict(results)

    def load(self, settings):
        return self.results.get(settings_key(settings))

    def has(self, settings) -> bool:
        return settings_key(settings) in self.results

    def get_or_run(self, settings, run, **kwargs):
        key = settings_key(settings)
        if key not in self.results:
            self.results[key] = run(settings, **kwargs)
        return self.results[key]


_RUN_LOCK = threading.Lock()  # one run at a time per worker process (threads would share its simulator)


class _RemoteJob:
    """Picklable: make one run on an executor's worker and return (job index, result) to the caller,
    who stores it. ``given``: {key: result} of the runs it builds on."""

    def __init__(self, weight: float, given: dict):
        self.weight, self.given = weight, given

    def __call__(self, index, rs, queue=None):
        with _RUN_LOCK:
            try:
                return index, execute(rs, store=_Given(self.given), on_step=Reporter(queue, index, self.weight))
            except Exception as exc:
                raise failed_run(rs, exc) from exc


def _prerequisites(store, rs, out: dict) -> dict:
    """{key: stored result} of the runs ``rs`` builds on (its start run, its teacher), read from the
    store; for one not stored, the runs it builds on in turn (the worker makes it)."""
    prior_runs = (rs.start.run if isinstance(rs.start, FromRun) else None, rs.trained_by,
                  rs.estimator_start.run if isinstance(rs.estimator_start, FromRun) else None)
    for prior in prior_runs:
        if prior is None or settings_key(prior) in out:
            continue
        res = store.load(prior)
        if res is not None:
            out[settings_key(prior)] = res
        else:
            _prerequisites(store, prior, out)
    return out


def _donors_first(todo: list) -> list:
    """The runs in the order that lets replays find their tapes: first the runs another run replays
    (``RunSettings.replay_from``), then the others, the replaying runs last; otherwise as given."""
    donors = {settings_key(rs.replay_from) for rs in todo if getattr(rs, "replay_from", None) is not None}

    def rank(rs) -> int:
        if getattr(rs, "replay_from", None) is not None:
            return 2
        return 0 if donors and settings_key(rs) in donors else 1

    return sorted(todo, key=rank) if donors else todo


def _steps(rs) -> int:
    """The steps a run will take, for the progress bar (without building its influent)."""
    return int(round((rs.days if rs.days is not None else rs.scenario.duration_d) * STEPS_PER_DAY))


def run_all(store, runs: list, *, workers: int | None = None, executor: Executor | None = None,
            label: str = "runs", progress: bool = True, weights: dict | None = None) -> dict:
    """Make and store every run of ``runs`` not in ``store``; returns {run: stored path}.

    ``weights``: relative cost of one step per run, for an ETA that means something (default
    ``experiments.core.progress.step_weight``: an NMPC step costs ~500 plant steps). ``executor``: any
    Executor (e.g. ``experiments.core.dask_backend.DaskExecutor``), whose workers return the results to
    be stored here; default a process pool of ``workers`` processes (they store the runs themselves), or
    this process for one worker.
    """
    n_workers = check_workers(workers)
    store.check_writable()
    unique = list(dict.fromkeys(runs))
    todo = _donors_first([rs for rs in unique if not store.has(rs)])
    out = {rs: store.path(rs) for rs in unique}
    if not todo:
        if progress:
            sys.stderr.write(f"{label}: all {len(unique)} runs are stored in {store.root}; nothing to run\n")
        return out
    w = [float(weights[rs]) if weights is not None and rs in weights else step_weight(rs) for rs in todo]
    steps = [_steps(rs) for rs in todo]
    bar = Progress(sum(s * x for s, x in zip(steps, w, strict=True)), f"{label}: {len(todo)} to run, "
                   f"{len(unique) - len(todo)} stored", progress,
                   totals={i: steps[i] * w[i] for i in range(len(todo))},
                   workers=1 if executor is None and n_workers == 1 else min(n_workers, len(todo)))
    failures: list = []
    keeper = _Keeper(store)
    try:
        if executor is None and (n_workers == 1 or len(todo) == 1):
            for i, rs in enumerate(todo):
                try:
                    kept = _Job(store, w[i])(i, rs, queue=_Direct(bar))
                except RunFailed as exc:
                    failures.append(exc)
                else:
                    if isinstance(kept, _Unsaved):
                        keeper.keep(rs, kept.result, kept.reason)
                bar.report(i, steps[i] * w[i])
        else:
            failures = _pool_run(store, todo, w, steps, bar, executor, min(n_workers, len(todo)), keeper)
    finally:
        bar.close()
    keeper.raise_if_any()
    if failures:
        raise RunsFailed(failures, len(unique) - len(failures), len(unique))
    return out


class _Direct:
    def __init__(self, bar):
        self.bar = bar

    def put(self, item):
        self.bar.report(*item)


def _pool_run(store, todo, w, steps, bar, executor, n_workers, keeper) -> list:
    own = executor is None
    queue = multiprocessing.get_context().Queue() if own else None
    if own:
        pool = ProcessPoolExecutor(max_workers=n_workers, initializer=_init_worker, initargs=(queue,))
        futures = {pool.submit(_Job(store, w[i]), i, rs): i for i, rs in enumerate(todo)}
        channel = drain = None
    else:
        pool = executor
        open_channel = getattr(executor, "progress_channel", None)
        channel = open_channel() if callable(open_channel) else None
        drain = channel.drain if channel is not None else None
        futures = {pool.submit(_RemoteJob(w[i], _prerequisites(store, rs, {})), i, rs,
                               channel.sink if channel is not None else None): i for i, rs in enumerate(todo)}
    pending = set(futures)
    failures: list = []
    try:
        while pending:
            finished, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            while queue is not None:
                try:
                    bar.report(*queue.get_nowait())
                except Empty:
                    break
            for item in drain() if drain is not None else ():
                bar.report(*item)
            for f in sorted(finished, key=futures.get):
                i = futures[f]
                exc = f.exception()
                if isinstance(exc, RunFailed):  # that run's failure only: the others go on
                    failures.append(exc)
                elif exc is not None:  # the pool itself broke (a worker died, a store error): stop
                    raise exc
                elif not own:  # the worker returned the result: stored (and signed) here, now
                    result = f.result()[1]
                    result.meta["made_on"] = f"a worker of {pool!r} (signed here on arrival)"
                    keeper.keep(todo[i], result, "")
                elif isinstance(f.result(), _Unsaved):
                    keeper.keep(todo[i], f.result().result, f.result().reason)
                bar.report(i, steps[i] * w[i])
        return failures
    except BaseException:
        for f in pending:
            f.cancel()
        if own:
            _terminate(pool)
        raise
    finally:
        if own:
            pool.shutdown(wait=True, cancel_futures=True)
        elif channel is not None:
            channel.close()


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Stop the worker processes now (a run in progress is lost; stored runs are kept)."""
    procs = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    deadline = time.monotonic() + 5.0
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()))


__all__ = ["run_all", "available_cores", "check_workers", "failed_run"]
