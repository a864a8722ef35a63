"""The contract between the plant and any supervisory controller, in the spirit of Gymnasium's ``Env``.

Every decision interval the simulation loop (``plant.simulation.loop.simulate``) hands the controller an
``Observation`` and gets back the ``Operation`` for the next interval (set-points of the local PI
loops, manual values) and an ``info`` dict of numbers (solver status, solve time [s], ...).

It lives in ``plant/`` so that the plant's simulation loop and every controller import it downward:
``from plant.simulation.contract import Controller, Observation`` is the one import path of the contract
(``controllers.check_controller`` checks an object against it).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from plant.bsm1.system import SYSTEM_STATE_INDEX
from plant.instrumentation.handles import DEFAULT_HANDLES, check_handles, handles_of
from plant.instrumentation.operation import Operation


class ObservationWriteError(TypeError):
    """A controller tried to change what it observes; the plant's own arrays are never handed out."""


def _refuse_write(field: str, copy: str = "np.array"):
    raise ObservationWriteError(
        f"Observation.{field} is read-only: a controller sees the plant, it cannot change it "
        f"(copy it first, e.g. {copy}(obs.{field}), to compute with a changed value)")


class ReadOnlyArray(np.ndarray):
    """A read-only copy of a plant array inside an ``Observation``: item assignment and in-place
    arithmetic raise ``ObservationWriteError`` naming the field; any computation gives a plain array."""

    def __array_finalize__(self, obj):
        self._field = getattr(obj, "_field", "array")

    def __setitem__(self, key, value):
        _refuse_write(self._field)

    def __array_ufunc__(self, ufunc, method, *inputs, out=None, **kwargs):
        if out is not None:
            for o in out:
                if isinstance(o, ReadOnlyArray):
                    _refuse_write(o._field)
            kwargs["out"] = out
        plain = tuple(i.view(np.ndarray) if isinstance(i, ReadOnlyArray) else i for i in inputs)
        return getattr(ufunc, method)(*plain, **kwargs)

    def __reduce__(self):  # pickles as a plain array
        return np.array(self.view(np.ndarray)).__reduce__()


def read_only_copy(array, field: str) -> ReadOnlyArray:
    """A read-only float copy of ``array`` that names ``field`` when written to."""
    a = np.array(array, dtype=float, copy=True).view(ReadOnlyArray)
    a._field = field
    a.flags.writeable = False
    return a


class ReadOnlyDict(dict):
    """A dict of numbers inside an ``Observation`` (measurements, last_step): changing it raises
    ``ObservationWriteError`` naming the field."""

    def __init__(self, data, field: str):
        super().__init__(data)
        self._field = field

    def _refuse(self, *args, **kwargs):
        _refuse_write(self._field, "dict")

    __setitem__ = __delitem__ = update = pop = popitem = clear = setdefault = __ior__ = _refuse

    def __reduce__(self):
        return (ReadOnlyDict, (dict(self), self._field))


@dataclass(frozen=True)
class Observation:
    """What a controller sees at a decision time.

    t_d: time [d]; state: the true integrated system state (plant 145, loop integrals 4, then any
    sensor and actuator states, then the ammonium cascade's integral where the plant has one), or None
    where the run gives the controller no oracle;
    influent: the current influent sample (13 concentrations [g/m3], Q [m3/d]), the forecast's start;
    weather: the weather label of the current sample ('dry', 'rain', 'storm') or None;
    last_step: summary of the interval just finished (e.g. its cost), or None at the start;
    measurements: the measured signals by name (``measured``), in their units (g/m3, m3/d).
    """

    t_d: float
    state: np.ndarray | None
    influent: np.ndarray
    weather: str | None = None
    last_step: dict | None = None
    measurements: dict | None = None

    def __post_init__(self):
        # copies, read-only: nothing a controller does to its observation reaches the plant
        object.__setattr__(self, "influent", read_only_copy(self.influent, "influent"))
        if self.state is not None:
            object.__setattr__(self, "state", read_only_copy(self.state, "state"))
        for name in ("last_step", "measurements"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, ReadOnlyDict(value, name))

    @classmethod
    def from_state(cls, t_d: float, state, influent, weather: str | None = None, last_step: dict | None = None,
                   instrumentation=None) -> Observation:
        """An observation of a known true state (an oracle) with ideal readings of the signals of
        ``instrumentation`` (default the ideal one): for tests, analyses and hand-made decisions."""
        from plant.bsm1.system import true_signal
        from plant.instrumentation.sensors import IDEAL

        x, d = np.asarray(state, float), np.asarray(influent, float)
        m = {s.signal: float(true_signal(s.signal, x, d)) for s in (instrumentation or IDEAL).sensors}
        return cls(t_d, x, d, weather, last_step, m)

    def measured(self, name: str) -> float:
        """A measured signal by name, e.g. ``obs.measured('tank5.S_O')`` [g O2/m3]: what the plant's
        sensor on it reads now (filtered, noisy and saturated for a non-ideal sensor)."""
        m = self.measurements or {}
        if name not in m:
            raise KeyError(f"no sensor measures {name!r}; the measured signals are {sorted(m)} (add a "
                           "plant.instrumentation.sensors.Sensor to the plant's Instrumentation to measure more)")
        return float(m[name])

    def get(self, name: str) -> float:
        """A true system state by name, e.g. ``obs.get('tank5.S_NH')`` [g N/m3] or ``'loop.I_NO2'``:
        only where the run allows an oracle (otherwise ``measured``)."""
        if self.state is None:
            raise ValueError(f"obs.get({name!r}): this run gives the controller no true state (no oracle); "
                             "read a sensor with obs.measured(name), or run with oracle=True")
        try:
            return float(self.state[SYSTEM_STATE_INDEX[name]])
        except KeyError:
            raise KeyError(f"unknown state name {name!r}; expected e.g. 'tank5.S_O', "
                           "'settler.layer1.TSS' or 'loop.I_NO2'") from None


@runtime_checkable
class Controller(Protocol):
    """A supervisory controller.

    ``reset`` starts an episode (a run); what a learning controller has learned survives it.

    Optional members, which the studies ask of a controller when it has them (``OPTIONAL_MEMBERS``
    with their defaults; read them with ``optional(controller, name)``, never with a bare getattr):
    - ``reads_true_state: bool`` (default False): it plans from the true plant state, an oracle; it
      is then only run with ``oracle=True`` and named an oracle in every table;
    - ``failures: list`` (default empty): (t_d, what, detail) of every fallback or refused reading,
      kept with the run; ``n_fallbacks: int`` (default 0): how often it fell back to a safe decision;
    - ``get_state() -> dict`` and ``set_state(dict)`` (plain JSON-able data): a learning controller's
      state, so that a trained one can be stored and restored (``RunSettings.trained_by``);
    - ``handles: tuple`` (default ``plant.instrumentation.handles.DEFAULT_HANDLES``, the tank-5 DO set-point): the
      handles of the plant it sets; every other keeps the BSM1 default, and a decision that moves one
      it does not declare is refused (``plant.instrumentation.handles``).
    The decision interval is the run's (``RunSettings.decision_every`` steps of 15 min), not the
    controller's: ``act`` is called once per decision.
    """

    name: str

    def reset(self, *, seed: int | None = None) -> None:
        """Start a new episode (clear episode state; seed any randomness)."""

    def act(self, obs: Observation) -> tuple[Operation, dict]:
        """The operation for the next decision interval and an info dict of numbers."""


OPTIONAL_MEMBERS = {"reads_true_state": False, "failures": (), "n_fallbacks": 0, "get_state": None,
                    "set_state": None, "handles": DEFAULT_HANDLES}
"""The optional members of the ``Controller`` protocol and their values where a controller lacks them."""


def optional(controller, name: str):
    """An optional member of ``controller`` (``OPTIONAL_MEMBERS``), or its default where it has none."""
    if name not in OPTIONAL_MEMBERS:
        raise KeyError(f"{name!r} is not an optional member of the Controller protocol; "
                       f"they are {', '.join(OPTIONAL_MEMBERS)}")
    return getattr(controller, name, OPTIONAL_MEMBERS[name])


class ControllerError(RuntimeError):
    """A controller raised, or returned what the plant cannot take: the message names the controller
    and the simulated time; ``controller`` (its name) and ``t_d`` [d] are kept as attributes."""

    def __init__(self, message: str, controller: str = "", t_d: float = math.nan):
        super().__init__(message)
        self.controller, self.t_d = controller, t_d

    def __reduce__(self):  # crosses process boundaries (a pool worker's failure) with its fields
        return (type(self), (str(self), self.controller, self.t_d))


def controller_name(controller) -> str:
    return str(getattr(controller, "name", type(controller).__name__))


def checked_decision(decision, controller, t_d: float, limits=None, checked=None,
                     declared: tuple | None = None) -> tuple[Operation, dict]:
    """``decision`` (what ``controller.act`` returned at time ``t_d`` [d]) as (Operation, info), or a
    ``ControllerError`` naming the controller, the time and what is wrong: not an (Operation, dict)
    pair, an operation outside ``limits`` (``plant.bsm1.parameters.ActuatorLimits``), an info value that is
    not a finite number (bool, int, float; a key left out means 'not computed'). ``checked``: an
    Operation already found within the limits; the same object is not checked again (an Operation is
    frozen). ``declared``: the handles the controller declared when the run began (``simulate`` reads them
    once); a controller whose ``handles`` differ now is refused, naming both."""
    def refuse(what: str):
        name = controller_name(controller)
        return ControllerError(f"controller {name!r} at t = {t_d:.4f} d: {what}", name, t_d)

    if isinstance(decision, Operation):
        raise refuse("act() returned a bare Operation; return (operation, info), e.g. (operation, {})")
    if not (isinstance(decision, tuple) and len(decision) == 2):
        raise refuse(f"act() returned {type(decision).__name__}; expected the pair (Operation, dict of numbers)")
    operation, info = decision
    if not isinstance(operation, Operation):
        raise refuse(f"act() returned {type(operation).__name__} as its operation; expected a "
                     "plant.instrumentation.operation.Operation")
    if info is None:
        info = {}
    if not isinstance(info, dict):
        raise refuse(f"act() returned {type(info).__name__} as its info; expected a dict of numbers")
    for key, value in info.items():
        if not isinstance(key, str) or isinstance(value, (str, bytes)) or not isinstance(
                value, (bool, int, float, np.integer, np.floating, np.bool_)) or not math.isfinite(float(value)):
            raise refuse(f"info[{key!r}] = {value!r}; info values must be finite numbers (bool, int, float), keyed "
                         "by name (leave a key out where it was not computed)")
    now = check_handles(optional(controller, "handles"))
    if declared is not None and tuple(now) != tuple(declared):
        raise refuse(f"its handles changed during the run, from ({', '.join(declared)}) to ({', '.join(now)}); a "
                     "controller declares the handles it sets once, before the run (plant.instrumentation.handles)")
    declared = now
    if operation is not checked:
        moved = [h for h in handles_of(operation) if h not in declared]
        if moved:
            raise refuse(f"the operation sets {', '.join(moved)}, which the controller does not declare among its "
                         f"handles ({', '.join(declared)}); a handle it does not declare keeps the BSM1 default "
                         "(declare it in the controller's handles, plant.instrumentation.handles)")
    bad = limits.violations(operation) if limits is not None and operation is not checked else []
    if bad:
        raise refuse(f"the operation is outside the plant's actuator limits (plant.bsm1.parameters.ActuatorLimits): "
                     f"{'; '.join(bad)}")
    return operation, info


class FixedOperation:
    """A controller that always returns the same operation (open loop, BSM1 default PI, ...)."""

    def __init__(self, operation: Operation, name: str = "fixed"):
        self.operation = operation
        self.name = name
        self.handles = handles_of(operation) or DEFAULT_HANDLES

    def reset(self, *, seed: int | None = None) -> None:
        pass

    def act(self, obs: Observation) -> tuple[Operation, dict]:
        return self.operation, {}


__all__ = ["Observation", "Controller", "FixedOperation", "ControllerError", "OPTIONAL_MEMBERS", "optional",
           "ObservationWriteError", "ReadOnlyArray", "ReadOnlyDict", "checked_decision", "controller_name",
           "read_only_copy"]
