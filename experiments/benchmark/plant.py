"""The plant mode: simulated days per second of the 14-day closed-loop dry run, where the time goes, the
loop around the plant and the sensors' cost."""
from __future__ import annotations

import contextlib
import os
import platform
import time

import numpy as np

from controllers.registry import make
from experiments.core.runs import one_blas_thread
from plant.bsm1.simulator import Simulator
from plant.bsm1.steady_state import steady_state
from plant.economics.cost import StepCost
from plant.inputs.builtin_influent import builtin_influent
from plant.inputs.influent import STEPS_PER_DAY, Influent, read_influent
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
from plant.instrumentation.sensors import BSM1, BSM1_NOISE_FREE, IDEAL
from plant.simulation.contract import FixedOperation
from plant.simulation.loop import simulate

from .common import pin_one_core


def _profile(sim: Simulator, influent, x0, n: int = 200) -> dict:
    """CVODES counters and the time spent in the right-hand side and its Jacobian per interval."""
    op = DEFAULT_CLOSED_LOOP.vector()
    per_step = ("nsteps", "nfevals", "nlinsetups", "nniters")  # CVODES' counters of the last step
    running = ("n_call_jacF", "t_wall_daeF", "t_wall_jacF")    # added up over the steps
    acc = dict.fromkeys(per_step + running, 0.0)
    x = sim.step(x0, op, influent.data[0], influent.data[1], influent.dt_d)
    start = sim.integrator_stats()
    t0 = time.perf_counter()
    for k in range(n):
        x = sim.step(x, op, influent.data[k], influent.data[k + 1], influent.dt_d)
        st = sim.integrator_stats()
        for key in per_step:
            acc[key] += st[key]
    wall = time.perf_counter() - t0
    for key in running:
        acc[key] = st[key] - start[key]
    out = {k: v / n for k, v in acc.items()}
    out["wall_per_interval_s"] = wall / n
    return out


def run(repeat: int = 3, influent_file=None) -> dict:
    one_blas_thread()  # as every study run (runs.execute)
    pin = pin_one_core()
    if influent_file is None:
        influent = builtin_influent(["dry"] * 14)
    else:
        influent = read_influent(influent_file)
    results = {"machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, {pin}",
               "influent": influent.source}
    for jit in (True, False):
        sim = Simulator(jit=jit)
        label = "JIT-compiled" if sim.jit_used else "interpreted"
        x0 = steady_state(sim, DEFAULT_CLOSED_LOOP, influent.data.mean(axis=0))
        controller = FixedOperation(DEFAULT_CLOSED_LOOP)
        walls = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            simulate(sim, controller, influent, x0)
            walls.append(time.perf_counter() - t0)
        best = min(walls)
        prof = _profile(sim, influent, x0)
        results[label] = {"days_per_s": 14.0 / best, "wall_s": best, "median_wall_s": float(np.median(walls)),
                          "profile": prof}
        if not sim.jit_used and jit:
            break
    results["loops"] = loop_overhead(influent, repeat)
    results["sensors"] = sensor_speeds(influent, repeat)
    return results


def sensor_speeds(influent, repeat: int = 3) -> dict:
    """Simulated days per second of the bare plant (default PI loops, fixed operation) with ideal
    sensors, with the BSM1 sensors and KLa5 actuator without noise, and with the noise (seed 0)."""
    days = len(influent) / STEPS_PER_DAY
    out = {}
    for name, inst in (("ideal sensors", IDEAL), ("BSM1 sensors, no noise", BSM1_NOISE_FREE),
                       ("BSM1 sensors and noise", BSM1)):
        sim = Simulator(instrumentation=inst)
        x0 = steady_state(sim, DEFAULT_CLOSED_LOOP, influent.data.mean(axis=0))
        walls = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            simulate(sim, FixedOperation(DEFAULT_CLOSED_LOOP), influent, x0, seed=0)
            walls.append(time.perf_counter() - t0)
        out[name] = {"wall_s": min(walls), "days_per_s": days / min(walls), "n_states": sim.n_states}
    return out


def loop_overhead(influent, repeat: int = 3) -> dict:
    """Best-of-``repeat`` wall time [s] of the 14-day run: the bare plant (a fixed operation, no step
    summary) and the closed loops with the step cost (fixed operation, operator, ITPI agent learning
    from the start), and each one's ratio to the bare plant."""
    sim = Simulator()
    x0 = steady_state(sim, DEFAULT_CLOSED_LOOP, influent.data.mean(axis=0))
    if influent.weather is None:  # the operator needs labels: a 14-day dry file is dry weather
        influent = Influent(influent.t_d, influent.data, ("dry",) * len(influent), influent.source)
    cases = {"bare plant": (lambda: FixedOperation(DEFAULT_CLOSED_LOOP), None),
             "fixed operation + cost": (lambda: FixedOperation(DEFAULT_CLOSED_LOOP), StepCost),
             "operator + cost": (lambda: make("operator"), StepCost),
             "ITPI agent + cost": (lambda: make("itpi"), StepCost)}
    out = {}
    for name, (controller, summary) in cases.items():
        walls, plants = [], []
        for _ in range(repeat):
            ctrl, step_summary = controller(), (summary() if summary else None)
            with timed_steps(sim) as plant_s:
                t0 = time.perf_counter()
                simulate(sim, ctrl, influent, x0, seed=0, step_summary=step_summary)
                walls.append(time.perf_counter() - t0)
            plants.append(plant_s[0])
        best = int(np.argmin(walls))
        out[name] = {"wall_s": walls[best], "plant_s": plants[best],
                     "ratio": walls[best] / out["bare plant"]["wall_s"] if out else 1.0,
                     "outside_plant": (walls[best] - plants[best]) / plants[best]}
    return out


@contextlib.contextmanager
def timed_steps(sim):
    """Adds the wall time [s] spent in ``sim.step`` (the integrator and its checks) to the yielded
    one-element list. A controller that moves the set-point makes the plant itself work harder (CVODES
    takes more steps after each change): the loop's own cost is the time outside the plant steps."""
    spent = [0.0]

    def step(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return Simulator.step(sim, *args, **kwargs)
        finally:
            spent[0] += time.perf_counter() - t0

    sim.step = step
    try:
        yield spent
    finally:
        del sim.step
