"""The handles of BSM1 a supervisory controller may set, and which of them an operation sets.

A handle is one quantity the supervisory layer manipulates: the DO set-point of an aerated tank (its
DO loop on, ``DO3``-``DO5``) or a tank's KLa directly (the loop off, ``KLa1``-``KLa5``), the tank-2
nitrate set-point (its loop on, ``NO2``) or the internal recycle directly (the loop off, ``Q_a``), the
return and the waste sludge flows (``Q_r``, ``Q_w``). A controller declares the handles it sets (its
``handles``, an optional member of the Controller protocol, default ``DEFAULT_HANDLES``: the tank-5 DO
set-point, as every controller of the ITPI paper has it); every handle it does not declare keeps the
BSM1 default (``plant.instrumentation.operation.DEFAULT_CLOSED_LOOP``: the DO loop of tank 5 at 2 g O2/m3,
KLa 240 1/d in tanks 3 and 4, the nitrate loop at 1 g N/m3, Q_r 18446 and Q_w 385 m3/d). The simulation loop refuses a
decision that moves a handle its controller did not declare (``plant.simulation.contract.checked_decision``), so a
table's "DO of tank 5 only" is a fact of the run, not a promise of its controller. Within a handle the
plant's actuator limits hold (``plant.bsm1.parameters.ActuatorLimits``).

The ammonium cascade (``Operation.NH_setpoint_g_m3``) sets the DO set-points of its tanks, so it counts
as those tanks' DO handles (their DO loops must be on).
"""
from __future__ import annotations

from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP, DO_TANKS, Operation

HANDLES = ("DO3", "DO4", "DO5", "KLa1", "KLa2", "KLa3", "KLa4", "KLa5", "NO2", "Q_a", "Q_r", "Q_w")
"""Every handle, by name."""
DEFAULT_HANDLES = ("DO5",)
"""The handles of a controller that declares none: the tank-5 DO set-point."""


def handles_of(operation: Operation, base: Operation = DEFAULT_CLOSED_LOOP) -> tuple:
    """The handles (in ``HANDLES`` order) where ``operation`` departs from ``base``: a DO set-point other
    than the base's (or a DO loop the base has off), a KLa set by hand where the base's differs or its
    DO loop is on, the nitrate set-point, a manual Q_a, Q_r, Q_w."""
    found = set()
    for k in range(5):
        tank = k + 1
        sp = operation.DO_setpoints_g_m3[DO_TANKS.index(tank)] if tank in DO_TANKS else None
        base_sp = base.DO_setpoints_g_m3[DO_TANKS.index(tank)] if tank in DO_TANKS else None
        if sp is not None:
            if base_sp is None or float(sp) != float(base_sp):
                found.add(f"DO{tank}")
        elif base_sp is not None or float(operation.KLa_d[k]) != float(base.KLa_d[k]):
            found.add(f"KLa{tank}")
    if operation.NH_setpoint_g_m3 is not None or operation.NH_feedforward:
        found.add("DO5")  # the cascade sets the tank-5 DO set-point (and its other tanks' as their DO handles)
    if operation.NO_setpoint_g_m3 is not None:
        if base.NO_setpoint_g_m3 is None or float(operation.NO_setpoint_g_m3) != float(base.NO_setpoint_g_m3):
            found.add("NO2")
    elif base.NO_setpoint_g_m3 is not None or float(operation.Q_a_m3_d) != float(base.Q_a_m3_d):
        found.add("Q_a")
    for name, value, default in (("Q_r", operation.Q_r_m3_d, base.Q_r_m3_d), ("Q_w", operation.Q_w_m3_d,
                                                                           base.Q_w_m3_d)):
        if float(value) != float(default):
            found.add(name)
    return tuple(h for h in HANDLES if h in found)


DO_TANK_SETS = ((5,), (3, 4, 5))
"""The aerated tanks a supervisory controller may hold the DO of: tank 5 alone, or every aerated tank."""


def check_do_tanks(tanks, where: str) -> tuple:
    """``tanks`` as one of ``DO_TANK_SETS`` (sorted, repeats dropped); anything else a ValueError naming
    ``where`` (the settings field)."""
    found = tuple(sorted(set(tanks))) if isinstance(tanks, (tuple, list)) else ()
    if found not in DO_TANK_SETS:
        raise ValueError(f"{where} must be (5,) or (3, 4, 5): tank 5, or every aerated tank; got {tanks!r}")
    return found


def decision_key(handle: str) -> str:
    """The decision-info key (with its unit) under which a controller reports the value it chose for
    ``handle``: ``decided_DO3_g_m3``, ``decided_Q_a_m3_d`` (not an operation slot's name: the slot holds
    the value in effect at every step, the info the decision's own). The tank-5 DO set-point keeps its
    older key, ``DO_setpoint_g_m3``."""
    return f"decided_{handle}_g_m3" if handle.startswith("DO") else f"decided_{handle}_m3_d"


def check_handles(names) -> tuple:
    """``names`` as a tuple of handles in ``HANDLES`` order; an unknown name is a ValueError listing them."""
    names = (names,) if isinstance(names, str) else tuple(names)
    bad = [n for n in names if n not in HANDLES]
    if bad or not names:
        raise ValueError(f"handles {bad or list(names)}: expected some of {', '.join(HANDLES)}")
    return tuple(h for h in HANDLES if h in names)


__all__ = ["HANDLES", "DEFAULT_HANDLES", "handles_of", "check_handles", "decision_key", "check_do_tanks",
           "DO_TANK_SETS"]
