"""The contract between the plant and any supervisory controller, in the spirit of Gymnasium's ``Env``.

Every decision interval the simulation loop (``plant.simulate.simulate``) hands the controller an
``Observation`` and gets back the ``Operation`` for the next interval (set-points of the local PI
loops, manual values) and an ``info`` dict of numbers (solver status, solve time [s], ...).

It lives in ``plant/`` so that the plant's simulation loop and every controller import it downward;
``controllers.base`` re-exports it for controller authors.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .system import SYSTEM_STATE_INDEX, Operation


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

    @classmethod
    def from_state(cls, t_d: float, state, influent, weather: str | None = None, last_step: dict | None = None,
                   instrumentation=None) -> Observation:
        """An observation of a known true state (an oracle) with ideal readings of the signals of
        ``instrumentation`` (default the ideal one): for tests, analyses and hand-made decisions."""
        from .sensors import IDEAL
        from .system import true_signal

        x, d = np.asarray(state, float), np.asarray(influent, float)
        m = {s.signal: float(true_signal(s.signal, x, d)) for s in (instrumentation or IDEAL).sensors}
        return cls(t_d, x, d, weather, last_step, m)

    def measured(self, name: str) -> float:
        """A measured signal by name, e.g. ``obs.measured('tank5.S_O')`` [g O2/m3]: what the plant's
        sensor on it reads now (filtered, noisy and saturated for a non-ideal sensor)."""
        m = self.measurements or {}
        if name not in m:
            raise KeyError(f"no sensor measures {name!r}; the measured signals are {sorted(m)} (add a "
                           "plant.sensors.Sensor to the plant's Instrumentation to measure more)")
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
    Controllers that learn also offer ``get_state() -> dict`` and ``set_state(dict)`` (plain
    JSON-able data) so that a trained controller can be stored and restored.
    """

    name: str

    def reset(self, *, seed: int | None = None) -> None:
        """Start a new episode (clear episode state; seed any randomness)."""

    def act(self, obs: Observation) -> tuple[Operation, dict]:
        """The operation for the next decision interval and an info dict of numbers."""


class FixedOperation:
    """A controller that always returns the same operation (open loop, BSM1 default PI, ...)."""

    def __init__(self, operation: Operation, name: str = "fixed"):
        self.operation = operation
        self.name = name

    def reset(self, *, seed: int | None = None) -> None:
        pass

    def act(self, obs: Observation) -> tuple[Operation, dict]:
        return self.operation, {}


__all__ = ["Observation", "Controller", "FixedOperation"]
