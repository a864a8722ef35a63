"""Streams of the ASM1 components: a component of a concentration vector, TSS, and mixing.

One formula each, for numbers and for CasADi expressions alike: the plants, the separators, the
interfaces, the evaluation and the cost all read TSS and mix streams here.
"""
from __future__ import annotations

import numpy as np

from plant.units.components import IDX, TSS_COMPONENTS, X_TO_TSS


def component(c, name: str):
    """Component ``name`` of NumPy rows of 13 concentrations (last axis) or of a CasADi column vector."""
    i = IDX[name]
    return c[..., i] if isinstance(c, np.ndarray) else c[i]


def tss(c):
    """TSS [g SS/m3] of 13-component concentrations (NumPy rows or a CasADi vector): 0.75 x the
    particulate COD."""
    return X_TO_TSS * sum(component(c, n) for n in TSS_COMPONENTS)


def stream_tss(stream: dict):
    """A stream's TSS [g SS/m3] ({ASM1 name: g/m3}, numbers or CasADi expressions): its own ``TSS``
    when given, else 0.75 x its particulate COD."""
    if "TSS" in stream:
        return stream["TSS"]
    return X_TO_TSS * sum(stream[n] for n in TSS_COMPONENTS)


def mix(streams, keys) -> dict:
    """The flow-weighted mix of ``streams`` (dicts with ``Q`` [m3/d]; numbers or CasADi expressions):
    each of ``keys`` (concentrations, a temperature) weighted by flow, the flows summed."""
    q = sum(s["Q"] for s in streams)
    out = {k: sum(s[k] * s["Q"] for s in streams) / q for k in keys}
    out["Q"] = q
    return out


__all__ = ["component", "tss", "stream_tss", "mix"]
