"""The noise mode: the noisy plant against the ideal one with each integration method, the closed loop's
time per interval split into the integrator and the rest, and the Gymnasium environment's steps per
second.

CVODES resolves every 1-min knot of the sensors' noise with its own steps (about nine times the
noise-free ones); a fixed-step method takes the same steps whatever the noise
(``plant.simulation.solver.FixedStep``). The measurements behind the choice of RK4 for the studies
(``experiments.setups.presets.STUDY_SOLVER``) are these.
"""
from __future__ import annotations

import time

import numpy as np

from controllers.registry import make
from experiments.setups.presets import AUTHORS_SENSORS, STUDY_SOLVER
from plant.bsm1.simulator import Simulator
from plant.bsm1.steady_state import steady_state
from plant.economics.cost import StepCost
from plant.inputs.influent import STEPS_PER_DAY, Influent
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
from plant.instrumentation.sensors import BSM1, BSM1_NOISE_FREE, IDEAL
from plant.simulation.contract import FixedOperation
from plant.simulation.loop import simulate
from plant.simulation.solver import SolverSettings

from .plant import timed_steps

METHODS = {"cvodes": SolverSettings(), "rk4 x 90": STUDY_SOLVER}
"""The integration methods measured, by their tables' names."""
SENSOR_CASES = (("ideal sensors", IDEAL), ("BSM1 sensors, no noise", BSM1_NOISE_FREE), ("BSM1 sensors and noise", BSM1))


def plant_speeds(influent: Influent, repeat: int = 3) -> dict:
    """{method: {sensor case: {days_per_s, ms_per_interval}}}: the bare plant (the BSM1 default PI loops,
    a fixed operation, seeded noise 0) over ``influent``, best of ``repeat``; and per method the noisy
    plant's speed as a share of the ideal plant's ('noisy_over_ideal')."""
    days = len(influent) / STEPS_PER_DAY
    out = {}
    for method, solver in METHODS.items():
        out[method] = {}
        for name, inst in SENSOR_CASES:
            sim = Simulator(instrumentation=inst, solver=solver)
            x0 = steady_state(sim, DEFAULT_CLOSED_LOOP, influent.data.mean(axis=0))
            best = min(_wall(lambda sim=sim, x0=x0: simulate(sim, FixedOperation(DEFAULT_CLOSED_LOOP), influent, x0,
                                                                 seed=0)) for _ in range(repeat))
            out[method][name] = {"days_per_s": days / best, "ms_per_interval": 1e3 * best / len(influent)}
        speeds = out[method]
        out[method]["noisy_over_ideal"] = (speeds["BSM1 sensors and noise"]["days_per_s"]
                                           / speeds["ideal sensors"]["days_per_s"])
    return out


def loop_split(influent: Influent, repeat: int = 3) -> dict:
    """{method: {ms_per_interval, integrator_ms, rest_ms}}: the ITPI agent learning from the start with the
    step cost on the authors' plant (the main job's), best of ``repeat``: the time in the plant's steps
    (``timed_steps``) and the rest of the loop (sensor reads, the agent, the cost, the records)."""
    if influent.weather is None:
        influent = Influent(influent.t_d, influent.data, ("dry",) * len(influent), influent.source)
    out = {}
    for method, solver in METHODS.items():
        sim = Simulator(instrumentation=AUTHORS_SENSORS, solver=solver)
        x0 = steady_state(sim, DEFAULT_CLOSED_LOOP.with_do_setpoint(1.2), influent.data.mean(axis=0))
        best = None
        for _ in range(repeat):
            with timed_steps(sim) as plant_s:
                wall = _wall(lambda sim=sim, x0=x0: simulate(sim, make("itpi"), influent, x0, seed=0,
                                                             step_summary=StepCost()))
            if best is None or wall < best[0]:
                best = (wall, plant_s[0])
        n = len(influent)
        out[method] = {"ms_per_interval": 1e3 * best[0] / n, "integrator_ms": 1e3 * best[1] / n,
                       "rest_ms": 1e3 * (best[0] - best[1]) / n}
    return out


def env_speed(days: int = 2, repeat: int = 3) -> dict:
    """Steps per second of the Gymnasium environment of the ``paper`` preset (random DO set-points, seed
    0) for ``days`` of decisions, best of ``repeat``, and its plant's method."""
    import gymnasium as gym
    env = gym.make("experiments.gym:wwtp_bench/BSM1-v0", preset="paper", days=days, disable_env_checker=True)
    best = np.inf
    for rep in range(repeat):
        env.reset(seed=rep)
        env.action_space.seed(rep)
        steps, t0 = 0, time.perf_counter()
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            steps += 1
            done = terminated or truncated
        best = min(best, (time.perf_counter() - t0) / steps)
    plant = env.unwrapped.study.plant.solver.fixed_step
    env.close()
    return {"steps_per_s": 1.0 / best, "method": "cvodes" if plant is None else
            f"{plant.method} x {plant.steps_per_interval}"}


def _wall(run) -> float:
    t0 = time.perf_counter()
    run()
    return time.perf_counter() - t0


__all__ = ["METHODS", "plant_speeds", "loop_split", "env_speed"]
