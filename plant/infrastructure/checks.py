"""The range checks every settings dataclass of the plant applies to its fields."""
from __future__ import annotations

import math


def check_fields(obj, *, positive=(), nonnegative=(), fraction=()):
    """Raise ValueError naming the first field of ``obj`` outside its allowed range."""
    cls = type(obj).__name__
    for name in positive:
        v = getattr(obj, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{cls}.{name} must be a finite number > 0, got {v!r}")
    for name in nonnegative:
        v = getattr(obj, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise ValueError(f"{cls}.{name} must be a finite number >= 0, got {v!r}")
    for name in fraction:
        v = getattr(obj, name)
        if not (isinstance(v, (int, float)) and 0 <= v <= 1):
            raise ValueError(f"{cls}.{name} must be a number in [0, 1], got {v!r}")
