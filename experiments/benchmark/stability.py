"""The stability mode: how stiff the plant is over the BSM1 protocol's runs, and where RK4's steps leave
its stability region (``plant.bsm1.stiffness``): the measurement behind ``FixedStep``'s default step count."""
from __future__ import annotations

from experiments.setups.protocol import dry_run, run_dynamic
from plant.bsm1.simulator import Simulator
from plant.bsm1.steady_state import steady_state
from plant.bsm1.stiffness import step_stability
from plant.inputs.influent import OFFICIAL_DATA_DIR, WEATHERS, read_influent
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP, OPEN_LOOP
from plant.instrumentation.sensors import BSM1, IDEAL
from plant.simulation.solver import FixedStep, SolverSettings

STEP_COUNTS = (45, 48, 60, 75, 90)
"""The steps per 15-min interval measured."""


def protocol_stiffness(every: int = 8, steps=STEP_COUNTS) -> dict:
    """{(plant, loop, weather): ``plant.bsm1.stiffness.step_stability``} over the states of the protocol's
    weather runs (open and closed loop, ideal sensors and the BSM1 sensors with seeded noise, every
    ``every``-th 15-min sample), each run integrated with RK4 at the default step count."""
    solver = SolverSettings(fixed_step=FixedStep())
    const = read_influent(OFFICIAL_DATA_DIR / "constinfluent.ascii").data[0]
    out = {}
    for plant, inst in (("ideal", IDEAL), ("BSM1 sensors and noise", BSM1)):
        sim = Simulator(instrumentation=inst, solver=solver)
        for loop, op in (("open loop", OPEN_LOOP), ("closed loop", DEFAULT_CLOSED_LOOP)):
            x_ss = steady_state(sim, op, const)
            x_dry = dry_run(sim, op, x_ss, OFFICIAL_DATA_DIR)
            for w in WEATHERS:
                res = run_dynamic(sim, op, x_ss, OFFICIAL_DATA_DIR, w, x_dry)[1]
                rows = slice(0, None, every)
                out[(plant, loop, w)] = step_stability(sim, res.states[rows], res.operations[rows],
                                                       res.influent[rows], res.dt_d, steps)
    return out


__all__ = ["protocol_stiffness", "STEP_COUNTS"]
