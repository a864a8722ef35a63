"""Independent simulation jobs on the available cores, with one progress bar (ETA) over all of them."""
from __future__ import annotations

import multiprocessing
import os
import warnings
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

from plant.simulate import ProgressBar


def available_cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


class JobsProgress:
    """Collects (job, steps done) reports and draws one bar over the steps of all jobs."""

    def __init__(self, steps: dict, label: str, enabled: bool, weights: dict | None = None):
        self.total = steps
        self.weights = weights or dict.fromkeys(steps, 1.0)
        self.done = dict.fromkeys(steps, 0.0)
        self.bar = ProgressBar(max(1, int(sum(steps[j] * self.weights[j] for j in steps))), label, enabled)

    def put(self, item) -> None:
        job, n = item
        self.done[job] = min(n, self.total[job]) * self.weights[job]
        self.bar.update(int(sum(self.done.values())))


def run_jobs(fn, jobs: list, steps: dict, *, workers: int | None = None, label: str = "",
             progress: bool = True, weights: dict | None = None) -> dict:
    """{job: fn(*job, progress_queue=q)} for every job; fn reports (job, steps done) through q.

    ``weights``: the relative cost of one step of each job, for an ETA that means something.
    Runs in a process pool on ``workers`` (default: all cores) processes; one process runs the
    jobs in turn, with one warning when that is because only one core is available.
    """
    results: dict = {}
    if not jobs:
        return results
    bar = JobsProgress({j: steps[j] for j in jobs}, label, progress,
                       None if weights is None else {j: weights[j] for j in jobs})
    n = max(1, min(workers or available_cores(), len(jobs)))
    if n == 1:
        if workers is None and len(jobs) > 1:
            warnings.warn("one core available: the runs go one after another", RuntimeWarning)
        for j in jobs:
            results[j] = fn(*j, progress_queue=bar)
            bar.put((j, steps[j]))
        return results
    with multiprocessing.Manager() as manager, ProcessPoolExecutor(max_workers=n) as pool:
        queue = manager.Queue()
        futures = {pool.submit(fn, *j, progress_queue=queue): j for j in jobs}
        pending = set(futures)
        while pending:
            finished, pending = wait(pending, timeout=1.0, return_when=FIRST_COMPLETED)
            while not queue.empty():
                bar.put(queue.get())
            for f in finished:
                results[futures[f]] = f.result()
                bar.put((futures[f], steps[futures[f]]))
    return results


__all__ = ["run_jobs", "available_cores", "JobsProgress"]
