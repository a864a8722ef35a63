"""Runs of a study on the available cores, stored as each finishes, with one progress bar (ETA).

``run_all(store, runs)`` makes every ``RunSettings`` that the store does not hold yet and stores it
the moment it finishes, so an interrupted study resumes where it stopped, losing at most the runs in
progress. The runs go to any ``concurrent.futures.Executor`` (default: a local process pool of
``workers`` processes; one worker runs them in this process).

Fail-safe:
- Ctrl-C (SIGINT to this process or its process group) or an error in one run cancels the queued
  runs and terminates the workers within seconds; finished runs stay stored;
- ``workers`` must be 1..cores (checked before any work);
- the bar is tqdm's: one line that updates in a terminal; when stderr is not a terminal (a CI log)
  it writes a plain line at most every ``log_every_s`` seconds instead of every update.
"""
from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import time
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from queue import Empty

from tqdm import tqdm

from plant.influent import STEPS_PER_DAY

from .runs import execute

PROGRESS_EVERY_STEPS = STEPS_PER_DAY * 5  # a worker reports every 5 simulated days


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


class _LineWriter:
    """tqdm's output for a log: each refresh as one plain line (tqdm redraws with carriage returns)."""

    def __init__(self, stream):
        self.stream = stream
        self.last = ""

    def write(self, text: str) -> None:
        text = text.replace("\r", "").strip()
        if text and text != self.last:  # closing redraws the last line: write it once
            self.stream.write(text + "\n")
            self.last = text

    def flush(self) -> None:
        self.stream.flush()


class Progress:
    """One bar over the weighted steps of all runs (tqdm; sparse plain lines when not on a terminal)."""

    def __init__(self, total: float, label: str, enabled: bool = True, log_every_s: float = 30.0):
        self.enabled = enabled
        tty = hasattr(sys.stderr, "isatty") and sys.stderr.isatty()
        self.bar = tqdm(total=max(total, 1.0), desc=label, unit="step", unit_scale=True, dynamic_ncols=True,
                        disable=not enabled, mininterval=0.5 if tty else log_every_s,
                        file=sys.stderr if tty else _LineWriter(sys.stderr),
                        maxinterval=1e9 if not tty else 10.0, ascii=not tty,
                        bar_format="{desc}: {percentage:5.1f}% |{bar:30}| elapsed {elapsed}, ETA {remaining}")
        self.done: dict = {}

    def report(self, job, value: float) -> None:
        old = self.done.get(job, 0.0)
        if value > old:
            self.done[job] = value
            self.bar.update(value - old)

    def close(self) -> None:
        self.bar.close()


_QUEUE = None  # in a worker of our own pool: where progress goes


def _init_worker(queue) -> None:
    """Worker start: progress goes to ``queue``; SIGINT is left to the main process, which stops the
    workers itself (so a Ctrl-C to the process group cannot leave a half-dead pool)."""
    global _QUEUE
    _QUEUE = queue
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class _Job:
    """Picklable: make one run and store it; reports (job index, weighted steps) through a queue."""

    def __init__(self, store, weight: float):
        self.store, self.weight = store, weight

    def __call__(self, index, rs, queue=None) -> int:
        queue = queue if queue is not None else _QUEUE

        def on_step(k, n):
            if queue is not None and (k % PROGRESS_EVERY_STEPS == 0):
                queue.put((index, k * self.weight))

        res = self.store.load(rs)
        if res is None:
            res = execute(rs, store=self.store, on_step=on_step)
            self.store.save(rs, res)
        return index


def _steps(rs) -> int:
    """The steps a run will take, for the progress bar (without building its influent)."""
    return int(round((rs.days if rs.days is not None else rs.scenario.duration_d) * STEPS_PER_DAY))


def run_all(store, runs: list, *, workers: int | None = None, executor: Executor | None = None,
            label: str = "runs", progress: bool = True, weights: dict | None = None) -> dict:
    """Make and store every run of ``runs`` not in ``store``; returns {run: stored path}.

    ``weights``: relative cost of one step per run (e.g. an NMPC step costs ~500 plant steps), for an
    ETA that means something. ``executor``: any Executor (e.g. a Dask client's); default a process
    pool of ``workers`` processes, or this process for one worker.
    """
    n_workers = check_workers(workers)
    store.check_writable()
    unique = list(dict.fromkeys(runs))
    todo = [rs for rs in unique if not store.has(rs)]
    out = {rs: store.path(rs) for rs in unique}
    if not todo:
        if progress:
            sys.stderr.write(f"{label}: all {len(unique)} runs are stored in {store.root}; nothing to run\n")
        return out
    w = [float((weights or {}).get(rs, 1.0)) for rs in todo]
    steps = [_steps(rs) for rs in todo]
    bar = Progress(sum(s * x for s, x in zip(steps, w, strict=True)), f"{label}: {len(todo)} to run, "
                   f"{len(unique) - len(todo)} stored", progress)
    try:
        if executor is None and (n_workers == 1 or len(todo) == 1):
            for i, rs in enumerate(todo):
                _Job(store, w[i])(i, rs, queue=_Direct(bar))
                bar.report(i, steps[i] * w[i])
            return out
        _pool_run(store, todo, w, steps, bar, executor, min(n_workers, len(todo)))
    finally:
        bar.close()
    return out


class _Direct:
    def __init__(self, bar):
        self.bar = bar

    def put(self, item):
        self.bar.report(*item)


def _pool_run(store, todo, w, steps, bar, executor, n_workers) -> None:
    own = executor is None
    queue = multiprocessing.get_context().Queue() if own else None
    pool = executor or ProcessPoolExecutor(max_workers=n_workers, initializer=_init_worker, initargs=(queue,))
    futures = {pool.submit(_Job(store, w[i]), i, rs): i for i, rs in enumerate(todo)}
    pending = set(futures)
    try:
        while pending:
            finished, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            while queue is not None:
                try:
                    bar.report(*queue.get_nowait())
                except Empty:
                    break
            for f in finished:
                i = futures[f]
                f.result()  # re-raises a run's error here: the finally below cancels the rest
                bar.report(i, steps[i] * w[i])
    except BaseException:
        for f in pending:
            f.cancel()
        if own:
            _terminate(pool)
        raise
    finally:
        if own:
            pool.shutdown(wait=True, cancel_futures=True)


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


__all__ = ["run_all", "available_cores", "check_workers", "Progress"]
