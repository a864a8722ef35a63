"""The one progress bar of a study's runs (tqdm): weighted steps of every run, an ETA, and sparse
plain lines where stderr is not a terminal (a CI log); the workers' side of it (``Reporter``)."""
from __future__ import annotations

import sys
import time

from tqdm import tqdm

from plant.influent import STEPS_PER_DAY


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
    """One bar over the weighted steps of all runs (tqdm; sparse plain lines when not on a terminal)."""

    def __init__(self, total: float, label: str, enabled: bool = True, log_every_s: float = 30.0):
        self.enabled = enabled
        tty = hasattr(sys.stderr, "isatty") and sys.stderr.isatty()
        self.bar = tqdm(total=max(total, 1.0), desc=label, unit="step", unit_scale=True, dynamic_ncols=True,
                        disable=not enabled, mininterval=0.5 if tty else log_every_s,
                        file=sys.stderr if tty else LineWriter(sys.stderr),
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
