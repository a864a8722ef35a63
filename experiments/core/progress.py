"""The one progress bar of a study's runs (tqdm): weighted steps of every run, an ETA, and sparse
plain lines where stderr is not a terminal (a CI log); the workers' side of it (``Reporter``)."""
from __future__ import annotations

import heapq
import sys
import time

from tqdm import tqdm

from plant.inputs.influent import STEPS_PER_DAY


def step_weight(rs) -> float:
    """Relative cost of one plant step of the run ``rs`` for the ETA: 1, or for a controller whose settings
    give ``decision_cost_plant_steps`` (an NMPC decision costs hundreds of plant steps), that over the
    steps per decision."""
    try:
        cost = getattr(rs.controller.settings_object(), "decision_cost_plant_steps", None)
    except (AttributeError, TypeError, ValueError):  # a settings object that cannot be made: no weight
        cost = None
    return 1.0 if cost is None else max(1.0, float(cost) / rs.decision_every)


PROGRESS_EVERY_STEPS = STEPS_PER_DAY * 5  # a worker reports every 5 simulated days at most


def reports_due(k: int, n: int) -> bool:
    """Whether a worker reports its progress after step ``k`` of ``n``: every ``PROGRESS_EVERY_STEPS``
    steps, and at least 10 times in a run (a 3-day NMPC window of 288 steps runs for minutes and
    would otherwise move the bar only when it ends)."""
    return k % max(1, min(PROGRESS_EVERY_STEPS, n // 10)) == 0


class LineWriter:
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
    """One bar over the weighted steps of all runs (tqdm; sparse plain lines when not on a terminal).

    Its ETA counts each run at its own pace: a run's remaining steps over the rate it showed between its
    first and its latest report (so a finished run's rate is frozen at its end, not diluted by the time
    since), a run not started yet at the pace of all the runs seen so far together (their weighted steps
    over their time); the runs are then laid out on the ``workers`` as a pool takes them (the running
    ones where they run, each next one on the first worker free), and the ETA is when the last ends. A
    controller that takes seconds per decision so moves the ETA as soon as its run reports (every
    ``REPORT_EVERY_S`` of wall time). ``totals``: the weighted steps of each job (default: the whole
    ``total`` as one job)."""

    def __init__(self, total: float, label: str, enabled: bool = True, log_every_s: float = 30.0, *,
                 totals: dict | None = None, workers: int = 1, clock=time.monotonic):
        self.enabled = enabled
        tty = hasattr(sys.stderr, "isatty") and sys.stderr.isatty()
        self.bar = tqdm(total=max(total, 1.0), desc=label, unit="step", unit_scale=True, dynamic_ncols=True,
                        disable=not enabled, mininterval=0.5 if tty else log_every_s,
                        file=sys.stderr if tty else LineWriter(sys.stderr),
                        maxinterval=1e9 if not tty else 10.0, ascii=not tty,
                        bar_format="{desc}: {percentage:5.1f}% |{bar:30}| elapsed {elapsed}{postfix}")
        self.done: dict = {}
        self.totals = dict(totals) if totals is not None else {None: float(total)}
        self.workers = max(1, int(workers))
        self.clock = clock
        self.first: dict = {}  # job -> (time, value) of its first report
        self.latest: dict = {}  # job -> the time of its latest report that moved it
        if totals is None:  # one job, the whole of ``total``, started now (a loop reports it as it goes)
            self.first[None] = (clock(), 0.0)
        self.bar.set_postfix_str("ETA ?", refresh=False)  # tqdm puts ", " before it

    def report(self, job, value: float) -> None:
        """Job ``job`` (a key of ``totals``; None without them) has done ``value`` weighted steps."""
        if job not in self.totals:
            raise KeyError(f"Progress: job {job!r} is not one of its jobs {list(self.totals)[:5]}")
        old = self.done.get(job, 0.0)
        now = self.clock()
        if job not in self.first:
            self.first[job] = (now, old)
        if value > old:
            self.done[job] = value
            self.latest[job] = now
            self.bar.set_postfix_str(f"ETA {_clock_text(self.eta_s())}", refresh=False)
            self.bar.update(value - old)

    def _progress(self, job) -> tuple[float, float]:
        """(weighted steps, seconds) of ``job`` between its first and its latest report."""
        if job not in self.latest:
            return 0.0, 0.0
        t0, v0 = self.first[job]
        return self.done[job] - v0, self.latest[job] - t0

    def rate(self, job) -> float | None:
        """Job ``job``'s weighted steps per second between its first and its latest report, or None before it
        has moved."""
        dv, dt = self._progress(job)
        return dv / dt if dt > 0 and dv > 0 else None

    def eta_s(self) -> float | None:
        """Seconds left (see the class docstring), or None before any run has shown its pace."""
        rates = {j: r for j in self.totals if (r := self.rate(j)) is not None}
        if not rates:
            return None
        seen = [self._progress(j) for j in rates]
        pace = sum(dv for dv, _ in seen) / sum(dt for _, dt in seen)
        running, waiting = [], []
        for job, total in self.totals.items():
            remaining = max(0.0, total - self.done.get(job, 0.0))
            if remaining:
                (running if job in self.first else waiting).append(remaining / rates.get(job, pace))
        free = sorted(running)  # when each worker is free: the running runs' ends, the idle workers now
        free = free[-self.workers:] if len(free) > self.workers else free + [0.0] * (self.workers - len(free))
        heapq.heapify(free)
        for seconds in waiting:  # in the order a pool takes them, each on the first worker free
            heapq.heappush(free, heapq.heappop(free) + seconds)
        return max(free)

    def close(self) -> None:
        self.bar.close()


def _clock_text(seconds: float | None) -> str:
    if seconds is None:
        return "?"
    s = int(round(seconds))
    return f"{s // 3600:d}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60:02d}:{s % 60:02d}"


class Reporter:
    """``on_step`` of a worker: reports (job, weighted steps) when ``reports_due`` or when
    ``REPORT_EVERY_S`` of wall time have passed since the last report (a controller that takes seconds
    per decision moves the bar, and its ETA, as it goes)."""

    def __init__(self, queue, index, weight: float):
        self.queue, self.index, self.weight = queue, index, weight
        self.last = time.monotonic()

    def __call__(self, k, n) -> None:
        if self.queue is None:
            return
        now = time.monotonic()
        if reports_due(k, n) or now - self.last >= REPORT_EVERY_S:
            self.last = now
            self.queue.put((self.index, k * self.weight))


REPORT_EVERY_S = 2.0


__all__ = ["Progress", "Reporter", "step_weight", "LineWriter", "reports_due", "PROGRESS_EVERY_STEPS", "REPORT_EVERY_S"]
