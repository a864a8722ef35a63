"""The job runner: results per job, progress reports, serial and process-pool paths."""
import pytest

from experiments.parallel import JobsProgress, run_jobs


def _square(x, tag, progress_queue=None):
    for k in range(1, 4):
        if progress_queue is not None:
            progress_queue.put(((x, tag), k))
    return x * x


@pytest.mark.parametrize("workers", [1, 2])
def test_every_job_runs_once_with_its_result(workers):
    jobs = [(k, "a") for k in range(5)]
    out = run_jobs(_square, jobs, {j: 3 for j in jobs}, workers=workers, progress=False)
    assert out == {(k, "a"): k * k for k in range(5)}


def test_progress_is_weighted_and_capped():
    p = JobsProgress({"a": 10, "b": 10}, "", enabled=False, weights={"a": 1.0, "b": 9.0})
    p.put(("b", 5))
    p.put(("a", 50))  # more than its total: capped
    assert p.done == {"a": 10.0, "b": 45.0} and p.bar.total == 100
