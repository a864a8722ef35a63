"""The main-job mode: the main job from an empty store, its wall and CPU time and peak memory."""
from __future__ import annotations

import os
import time


def tree_rss_bytes(root: int) -> tuple[int, int]:
    """(sum, largest) resident memory [bytes] of process ``root`` and all its descendants, from /proc
    (Linux); (0, 0) where /proc cannot be read."""
    rss, parent = {}, {}
    try:
        pids = [int(p) for p in os.listdir("/proc") if p.isdigit()]
    except OSError:
        return 0, 0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
            parent[pid] = int(fields[1])
            rss[pid] = int(fields[21]) * os.sysconf("SC_PAGE_SIZE")
        except (OSError, IndexError, ValueError):  # a process that ended while we read
            continue
    tree, frontier = {root}, [root]
    while frontier:
        p = frontier.pop()
        kids = [c for c, pp in parent.items() if pp == p and c not in tree]
        tree.update(kids)
        frontier += kids
    sizes = [rss.get(p, 0) for p in tree]
    return sum(sizes), max(sizes)


def run_main_job(workers: int | None = None, sample_s: float = 0.5) -> dict:
    """The main job (``python -m experiments.instruction_time``, its defaults) from an empty store in a
    temporary folder: wall time [s], CPU time of the job and its workers [s], and the peak resident
    memory [bytes] of the whole process tree (sampled every ``sample_s`` s) and of its largest process."""
    import resource
    import subprocess
    import sys
    import tempfile

    with tempfile.TemporaryDirectory(prefix="wwtp_bench_main_job_") as tmp:
        cmd = [sys.executable, "-m", "experiments.instruction_time", "--store", os.path.join(tmp, "store"),
               "--out", os.path.join(tmp, "out"), "--no-progress"]
        if workers is not None:
            cmd += ["--workers", str(workers)]
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        peak_sum = peak_one = 0
        while proc.poll() is None:
            total, largest = tree_rss_bytes(proc.pid)
            peak_sum, peak_one = max(peak_sum, total), max(peak_one, largest)
            time.sleep(sample_s)
        wall = time.perf_counter() - t0
        err = proc.stderr.read()
        if proc.returncode != 0:
            raise RuntimeError(f"the main job failed (exit {proc.returncode}): {err.strip()[-2000:]}")
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)  # the job and the workers it waited for
        pages = sorted(os.listdir(os.path.join(tmp, "out")))
    return {"wall_s": wall, "cpu_s": usage.ru_utime + usage.ru_stime, "peak_tree_rss_bytes": peak_sum,
            "peak_process_rss_bytes": max(peak_one, usage.ru_maxrss * 1024), "command": " ".join(cmd[1:3]),
            "outputs": pages}
