"""The BSM2 mode: the wall and CPU time of the BSM2 open loop over the dynamic influent (609 days by
default) from the steady state of the constant influent, pinned to one core, from an empty store."""
from __future__ import annotations

import tempfile
import time
from pathlib import Path


def run_bsm2(days: float = 609.0) -> dict:
    """{'days', 'wall_s', 'cpu_s', 'days_per_s'} of one open-loop run (the steady state included)."""
    from experiments.bsm2_validation.dynamic import OpenLoopSettings, load_or_run

    settings = OpenLoopSettings(days=days, t_start_d=0.0)
    with tempfile.TemporaryDirectory() as tmp:
        wall, cpu = time.perf_counter(), time.process_time()
        load_or_run(settings, Path(tmp))
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return {"days": days, "wall_s": wall, "cpu_s": cpu, "days_per_s": days / wall}


__all__ = ["run_bsm2"]
