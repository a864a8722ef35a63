"""The errors every study shares: a run failed, some runs failed, a run a report needs is not stored."""
from __future__ import annotations

import math


class RunFailed(RuntimeError):
    """One run of a study failed: the message names the run (its label: arm and seed), its
    controller and its seed, and says what failed and when (the controller's or the plant's error,
    with its simulated time). ``label`` and ``t_d`` [d] (NaN where unknown) are kept as attributes."""

    def __init__(self, message: str, label: str = "", t_d: float = math.nan):
        super().__init__(message)
        self.label, self.t_d = label, t_d

    def __reduce__(self):  # crosses process boundaries with its fields
        return (type(self), (str(self), self.label, self.t_d))


class RunsFailed(RuntimeError):
    """Some runs of a study failed; the others finished and are stored. ``failures``: the
    ``RunFailed`` of each, in order; ``stored``: how many runs of the study are stored."""

    def __init__(self, failures: list, stored: int, total: int):
        self.failures, self.stored, self.total = list(failures), stored, total
        lines = "\n".join(f"  - {f}" for f in self.failures)
        super().__init__(f"{len(self.failures)} of {total} runs failed ({stored} stored, the failed ones not):\n"
                         f"{lines}\nfix the cause and run the same command again: only the runs not stored are made")


class MissingRunError(FileNotFoundError):
    """A run a report needs is not in the store: the message names the run and the command that makes it."""


__all__ = ["RunFailed", "RunsFailed", "MissingRunError"]
