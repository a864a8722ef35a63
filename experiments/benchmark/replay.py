"""The replay mode: what replaying the operator's stored run saves an instructed ITPI arm of the main job."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .common import pin_one_core


def run_replay(seed: int = 0, arm: str | None = None) -> dict:
    """What replaying the operator's run saves an instructed ITPI arm of the main job (the ``paper``
    preset): the operator arm's run of ``seed`` made first, with its tape, in a temporary store (not
    timed); then the arm (default: the longest instruction) made twice, pinned to one core, once
    replaying that tape over its instruction and once simulating every day: wall and CPU time [s] of
    each, the replayed steps, and whether the two runs' step costs and traces agree to the last bit."""
    import dataclasses
    import tempfile

    from experiments.core.runs import execute, tape_of
    from experiments.core.store import Store
    from experiments.setups.presets import PRESETS

    study = PRESETS["paper"]
    if arm is None:
        arm = max(study.arm_names, key=study.instruction_d)
    rs = study.run_settings(arm, seed)
    if rs.replay_from is None:
        raise ValueError(f"--replay: arm {arm!r} has no instruction by the operator, so nothing to replay")
    pin = pin_one_core()
    out = {"arm": arm, "seed": seed, "days": study.days, "instruction_d": study.instruction_d(arm), "pin": pin}
    results = {}
    with tempfile.TemporaryDirectory(prefix="wwtp_bench_replay_") as tmp:
        store = Store(Path(tmp) / "store")
        execute(rs.replay_from, store)  # the operator's run keeps its tape in the store
        if tape_of(rs.replay_from, store) is None:
            raise RuntimeError(f"--replay: the operator's run of seed {seed} left no tape in {store.root}")
        for label, run in (("replaying", rs), ("simulating", dataclasses.replace(rs, replay_from=None))):
            t0, c0 = time.perf_counter(), time.process_time()
            results[label] = execute(run, store)
            out[label] = {"wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
                          "replayed_steps": int(results[label].meta.get("replayed_steps", 0))}
    a, b = results["replaying"], results["simulating"]
    out["same_numbers"] = bool(all(np.array_equal(a.steps[k], b.steps[k]) for k in b.steps)
                               and all(np.array_equal(a.trace(n), b.trace(n)) for n in rs.traces))
    out["steps"] = int(len(b.t_d) - 1)
    return out
