"""What every benchmark mode shares: pinning to one core, the machine's description, and the table each mode
writes for the documentation's speed page."""
from __future__ import annotations

import io
import os
import platform
from pathlib import Path

from experiments.core.pages import git_commit
from experiments.core.paths import DATA


def pin_one_core() -> str:
    if hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
            return "pinned to one core"
        except OSError:
            pass
    return "not pinned"


def machine() -> str:
    """The processor and its cores, as the tables print them."""
    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores"


class Tee(io.StringIO):
    """What the benchmark prints, kept as well: it becomes the documentation's speed table."""

    def __init__(self, stream):
        super().__init__()
        self.stream = stream

    def write(self, text):
        self.stream.write(text)
        return super().write(text)


def write_docs(mode: str, command: str, text: str, out_dir: Path = DATA / "benchmark") -> Path:
    """``<out_dir>/<mode>.md``: this machine's output of ``command``, then ``table.md``, every mode's
    latest output, which the speed page of the documentation shows."""
    from plant.infrastructure.files import atomic_write_text
    part = atomic_write_text(out_dir / f"{mode}.md", f"`{command}` at commit {git_commit()}:\n\n```\n"
                             + text.rstrip() + "\n```\n")
    parts = [(out_dir / f"{m}.md") for m in BENCHMARK_MODES if (out_dir / f"{m}.md").is_file()]
    atomic_write_text(out_dir / "table.md", "\n".join(q.read_text() for q in parts))
    return part


BENCHMARK_MODES = ("plant", "noise", "stability", "nmpc", "main_job", "replay", "rl", "bsm2")
"""The modes, one table each (``<mode>.md``), in the order of the speed page."""


def rel(x, ref) -> float:
    """The largest relative difference [-] of two system states (1e-3 added to each magnitude)."""
    import numpy as np
    return float(np.max(np.abs(x - ref) / (np.abs(ref) + 1e-3)))


__all__ = ["pin_one_core", "machine", "Tee", "write_docs", "BENCHMARK_MODES", "rel"]
