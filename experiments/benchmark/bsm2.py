"""The BSM2 mode: the wall and CPU time of the BSM2 over the dynamic influent (609 days by default) from
its steady state on the constant influent, pinned to one core: the open loop and the CL-IDEAL sheet's
closed loop (as the validation's units run them), and, where the package is installed, bsm2-python's
own closed loop (``BSM2CL``, without noise) over the same days: one run each.

bsm2-python steps its plant once a minute with its own solver and compiles its models with numba on
its first run; its time here includes that compilation, as a user's first run pays it."""
from __future__ import annotations

import time

from experiments.setups.bsm2 import influent_rows
from plant.bsm2.control import CL_IDEAL
from plant.bsm2.influent import CONSTANT, read_bsm2_influent
from plant.bsm2.simulation import integrate
from plant.bsm2.steady_state import closed_loop_steady_state, plant_steady_state, state_of
from plant.bsm2.system import build_bsm2_model

LOOPS = ("open", "closed")
"""The loops the mode times: the ring test's open loop and its CL-IDEAL closed loop."""


def _timed(run) -> dict:
    wall, cpu = time.perf_counter(), time.process_time()
    days = run()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return {"days": days, "wall_s": wall, "cpu_s": cpu, "days_per_s": days / wall}


def run_bsm2(days: float = 609.0, loop: str = "open") -> dict:
    """{'days', 'wall_s', 'cpu_s', 'days_per_s'} of one run of ``loop`` (``LOOPS``), its steady state included."""
    if loop not in LOOPS:
        raise ValueError(f"--bsm2-loop: expected one of {', '.join(LOOPS)}, got {loop!r}")

    def run():
        const = read_bsm2_influent(CONSTANT).row(0)
        control = CL_IDEAL if loop == "closed" else None
        if control is None:
            x0, z0 = state_of(plant_steady_state(const))
        else:
            x0, z0, _ = closed_loop_steady_state(const, control)
        inputs, t = influent_rows(days, control)
        integrate(build_bsm2_model(control=control), inputs, t, x0, z0)
        return days
    return _timed(run)


def run_bsm2_python(days: float) -> dict | None:
    """The same measure of bsm2-python's closed loop (``bsm2_python.bsm2_cl.BSM2CL``, no noise) over ``days``;
    None where bsm2-python is not installed."""
    try:
        from bsm2_python.bsm2_cl import BSM2CL
    except ImportError:
        return None

    def run():
        plant = BSM2CL(endtime=days, use_noise=0)
        plant.simulate()
        return days
    import contextlib
    import io
    with contextlib.redirect_stderr(io.StringIO()):  # its progress bar, one line per step
        return _timed(run)


__all__ = ["run_bsm2", "run_bsm2_python", "LOOPS"]
