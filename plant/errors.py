"""The failures of a plant's integration, shared by both plants."""
from __future__ import annotations

import numpy as np


class PlantError(RuntimeError):
    """The integrator failed; carries the time [d] and the state at which it happened."""

    def __init__(self, message: str, t_d: float, state: np.ndarray | None = None):
        self.t_d = t_d
        self.state = state
        super().__init__(message)


__all__ = ["PlantError"]
