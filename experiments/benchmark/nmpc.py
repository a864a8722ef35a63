"""The NMPC mode: the economic NMPC's solve and decision times."""
from __future__ import annotations

import os
import platform
import time

import numpy as np

from controllers.nmpc import EconomicNMPC, NMPCSettings, PerfectForecast
from controllers.registry import ControllerContext, spec
from experiments.core.runs import one_blas_thread
from plant.bsm1.simulator import PlantSetup, Simulator
from plant.bsm1.steady_state import steady_state
from plant.economics.cost import StepCost
from plant.inputs.builtin_influent import builtin_influent
from plant.inputs.influent import STEPS_PER_DAY
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
from plant.instrumentation.sensors import BSM1
from plant.simulation.loop import simulate

from .common import pin_one_core


def run_nmpc(days: int = 1) -> dict:
    """Solve times of the NMPC over ``days`` closed-loop built-in dry days, per JIT setting; and, where
    there are two cores, the NMPC in two pool workers at once (``nmpc_workers``)."""
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    # first, before this process pins itself or solves anything: OpenBLAS sizes its thread pool at its
    # first threaded call from the cores it may use, and forked workers inherit a pool made here
    workers = nmpc_workers(cores) if cores and len(cores) >= 2 else None
    one_blas_thread()  # as every study run (runs.execute): the EKF's and IPOPT's linear algebra on one thread
    pin = pin_one_core()
    influent = builtin_influent(["dry"] * (days + 1))
    out = {"machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, {pin}"}
    sim = Simulator()
    x0 = steady_state(sim, DEFAULT_CLOSED_LOOP, influent.data[:STEPS_PER_DAY].mean(axis=0))
    setpoints = {}
    for jit, expand in ((False, False), (True, False), (False, True)):
        t0 = time.perf_counter()
        ctrl = EconomicNMPC(sim.model, NMPCSettings(forecast="perfect"), forecast=PerfectForecast(influent), jit=jit,
                            expand=expand)
        build = time.perf_counter() - t0
        res = simulate(sim, ctrl, influent, x0, n_steps=STEPS_PER_DAY * days, step_summary=StepCost(), oracle=True)
        label = "expanded (SX) NLP" if expand else "JIT-compiled NLP" if ctrl.jit_used else "interpreted NLP"
        out[label] = _solve_stats(res, ctrl, build)
        setpoints[label] = res.trace("DO_setpoint_g_m3")
    out["expanded (SX) NLP"]["setpoint_max_diff_g_m3"] = float(np.max(np.abs(
        setpoints["expanded (SX) NLP"] - setpoints["interpreted NLP"])))
    # planning from the EKF of the measured signals, on the plant with the BSM1 sensors and noise
    setup = PlantSetup(instrumentation=BSM1)
    noisy = setup.simulator()
    x0 = steady_state(noisy, DEFAULT_CLOSED_LOOP, influent.data[:STEPS_PER_DAY].mean(axis=0))
    t0 = time.perf_counter()
    ctrl = spec("nmpc", forecast="perfect", state_source="ekf").build(
        ControllerContext.of_run(noisy, influent, plant=setup))
    build = time.perf_counter() - t0
    res = simulate(noisy, ctrl, influent, x0, n_steps=STEPS_PER_DAY * days, step_summary=StepCost(), seed=0)
    dt = res.trace("decision_time_s")
    out[f"EKF, {'JIT-compiled' if ctrl.jit_used else 'interpreted'} NLP"] = {
        **_solve_stats(res, ctrl, build), "decision_median_s": float(np.median(dt)),
        "decision_p95_s": float(np.percentile(dt, 95))}
    return out, workers


def _nmpc_worker_run(decisions: int) -> tuple[float, int]:
    """In a pool worker: the interpreted NMPC over ``decisions`` built-in dry decisions; (median solve
    [s], involuntary context switches of this process)."""
    import resource
    influent = builtin_influent(["dry"] * 2)
    sim = Simulator()
    x0 = steady_state(sim, DEFAULT_CLOSED_LOOP, influent.data[:STEPS_PER_DAY].mean(axis=0))
    ctrl = EconomicNMPC(sim.model, NMPCSettings(forecast="perfect"), forecast=PerfectForecast(influent), jit=False)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_nivcsw
    res = simulate(sim, ctrl, influent, x0, n_steps=decisions, step_summary=StepCost(), oracle=True)
    return float(np.median(res.trace("solve_time_s"))), resource.getrusage(resource.RUSAGE_SELF).ru_nivcsw - before


def _worker_init(cores, one_thread: bool) -> None:
    """A benchmark pool worker: on ``cores`` (the benchmark itself is pinned to one), with OpenBLAS's
    default threads or with the one thread every study run sets (``runs.one_blas_thread``)."""
    if cores and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, cores)
    os.environ.pop("OPENBLAS_NUM_THREADS", None)
    if one_thread:
        one_blas_thread()


def nmpc_workers(cores, decisions: int = 40, workers: int = 2) -> dict:
    """The NMPC in ``workers`` pool processes at once, as a study runs it, with OpenBLAS's default
    threads and with one thread per worker (what every study run sets): median solve [s] per worker
    and involuntary context switches."""
    from concurrent.futures import ProcessPoolExecutor
    out = {}
    for label, one in (("OpenBLAS default threads", False), ("one OpenBLAS thread", True)):
        with ProcessPoolExecutor(max_workers=workers, initializer=_worker_init, initargs=(cores, one)) as pool:
            got = list(pool.map(_nmpc_worker_run, [decisions] * workers))
        out[label] = {"median_s": [g[0] for g in got], "involuntary_switches": [g[1] for g in got]}
    return out


def _solve_stats(res, ctrl, build_s: float) -> dict:
    """The IPOPT solve times [s] of an NMPC run: median, 95th percentile, max; iterations, fallbacks."""
    st = res.trace("solve_time_s")
    return {"build_s": build_s, "median_s": float(np.median(st)), "p95_s": float(np.percentile(st, 95)),
            "max_s": float(np.max(st)), "median_iterations": float(np.median(res.trace("iterations"))),
            "fallbacks": ctrl.n_fallbacks, "decisions": len(st)}
