"""``check_controller``: does an object follow the ``Controller`` contract, in the spirit of
Gymnasium's ``check_env``.

The checks, each failure one line of the ``ContractError``:
- a non-empty ``name`` (str), ``reset(*, seed)`` and ``act(obs)``;
- every decision of a short run is a pair (``Operation``, dict of numbers) within the plant's
  actuator limits (``plant.simulation.contract.checked_decision``): the run is the one simulation loop's, on the
  plant's sensors (the true state only for a controller that declares ``reads_true_state``);
- the same seed gives the same decisions (a learning controller is put back to its state before the
  first run with ``set_state``, so that what it learned does not count as randomness);
- ``get_state()`` (where offered) is plain JSON data, and ``set_state(get_state())`` gives it back;
- the optional members (``plant.simulation.contract.OPTIONAL_MEMBERS``) have their declared types.

It takes a controller object, or a registered name or import path (built by ``controllers.make`` with
the run's context). The run: the built-in rain day on the BSM1 plant (or ``setup``), ``steps`` 15-min
decisions from the steady state of the BSM1 default control, with the
operation cost as each decision's ``last_step`` (``plant.economics.cost.StepCost``), as in every study.
"""
from __future__ import annotations

import json

import numpy as np

from plant.bsm1.simulator import PlantSetup
from plant.bsm1.steady_state import steady_state
from plant.economics.cost import StepCost
from plant.inputs.builtin_influent import builtin_influent
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
from plant.simulation.contract import OPTIONAL_MEMBERS, ControllerError, optional
from plant.simulation.loop import simulate


class ContractError(TypeError):
    """An object does not follow the Controller contract; the message lists every finding."""


def check_controller(controller, *, steps: int = 8, seed: int = 3, setup: PlantSetup | None = None,
                     influent=None, settings: dict | None = None, sim=None) -> dict:
    """Check ``controller`` (an object, a registered name or an import path with ``settings``) against
    the contract, on the plant ``setup`` (or the simulator ``sim``; default the BSM1 plant); returns what
    was checked ({check: detail}) or raises ``ContractError`` listing every failure."""
    from .registry import ControllerContext, make
    setup = setup or PlantSetup()
    sim = sim or setup.simulator()
    influent = influent if influent is not None else builtin_influent(["rain"])
    if isinstance(controller, str):
        controller = make(controller, context=ControllerContext.of_run(sim, influent, plant=setup), **(settings or {}))
    problems, done = [], {}
    name = getattr(controller, "name", None)
    if not (isinstance(name, str) and name):
        problems.append(f"name: expected a non-empty str, got {name!r}")
    for method in ("reset", "act"):
        if not callable(getattr(controller, method, None)):
            problems.append(f"{method}: missing (a Controller has reset(*, seed) and act(obs))")
    for member in OPTIONAL_MEMBERS:
        value = optional(controller, member)
        if member == "reads_true_state" and not isinstance(value, (bool, np.bool_)):
            problems.append(f"reads_true_state: expected True or False, got {value!r}")
        elif member in ("failures",) and not isinstance(value, (list, tuple)):
            problems.append(f"failures: expected a list of (t_d, what, detail), got {type(value).__name__}")
        elif member == "n_fallbacks" and not isinstance(value, (int, np.integer)):
            problems.append(f"n_fallbacks: expected an int, got {value!r}")
        elif member in ("get_state", "set_state") and value is not None and not callable(value):
            problems.append(f"{member}: expected a method, got {type(value).__name__}")
    if problems:
        raise ContractError(_message(controller, problems))
    get_state, set_state = optional(controller, "get_state"), optional(controller, "set_state")
    if (get_state is None) != (set_state is None):
        problems.append("get_state and set_state: offer both or neither")
        raise ContractError(_message(controller, problems))
    state0 = None
    if get_state is not None:
        state0 = get_state()
        try:
            json.dumps(state0)
        except (TypeError, ValueError) as exc:
            problems.append(f"get_state(): not plain JSON data ({exc})")
    x0 = steady_state(sim, DEFAULT_CLOSED_LOOP, influent.data.mean(axis=0))
    oracle = bool(optional(controller, "reads_true_state"))
    runs = []
    for attempt in range(2):
        if attempt and state0 is not None and not problems:
            set_state(state0)
        try:
            runs.append(simulate(sim, controller, influent, x0, n_steps=steps, seed=seed, oracle=oracle,
                                 step_summary=StepCost()))
        except ControllerError as exc:
            problems.append(f"a run of {steps} decisions: {exc}")
            break
    if len(runs) == 2:
        done["decisions"] = f"{steps} decisions, each an (Operation, dict of numbers) within the actuator limits"
        if not np.array_equal(runs[0].operations, runs[1].operations):
            k = int(np.flatnonzero((runs[0].operations != runs[1].operations).any(axis=1))[0])
            problems.append(f"seed {seed}: two runs with the same seed differ from decision {k} on "
                            "(seed every random choice in reset(seed=...))")
        else:
            done["reproducible"] = f"the same decisions twice with seed {seed}"
    if get_state is not None and not problems:
        state = get_state()
        set_state(state)
        if get_state() != state:
            problems.append("set_state(get_state()) does not give the same state back")
        else:
            done["state"] = "get_state() is JSON data and set_state restores it"
    if problems:
        raise ContractError(_message(controller, problems))
    return done


def _message(controller, problems: list) -> str:
    who = getattr(controller, "name", type(controller).__name__)
    return f"controller {who!r} does not follow the Controller contract:\n" + "\n".join(f"  - {p}" for p in problems)


__all__ = ["check_controller", "ContractError"]
