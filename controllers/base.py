"""The controller interface (re-exported from ``plant.control``, where the plant's simulation loop
and every controller can import it downward)."""
from __future__ import annotations

from plant.control import Controller, FixedOperation, Observation

__all__ = ["Controller", "FixedOperation", "Observation"]
