"""Calling CasADi Functions on NumPy arrays without per-call conversions."""
from __future__ import annotations

import casadi as ca
import numpy as np

MAP_CHUNK = 4096
"""Samples per call of a mapped CasADi function: mapping a two-year run at once needs about 1 GB."""


def function_buffer(fn: ca.Function, inputs: list, output: int) -> tuple:
    """(*input arrays, output array, buffer, evaluate) of a CasADi FunctionBuffer of ``fn`` on
    preallocated NumPy arrays (inputs and output by index): fill the inputs, call ``evaluate()``,
    read the output. The same numbers as calling ``fn``, without its DM conversions."""
    ins = [np.zeros(fn.size1_in(i)) for i in inputs]
    out = np.zeros(fn.size1_out(output))
    buffer, evaluate = fn.buffer()
    for i, arr in zip(inputs, ins, strict=True):
        buffer.set_arg(i, memoryview(arr))
    buffer.set_res(output, memoryview(out))
    return (*ins, out, buffer, evaluate)


def map_rows(fn: ca.Function, *rows: np.ndarray, outputs=(0,)) -> list:
    """The column outputs ``outputs`` (indices) of ``fn`` on rows of its inputs (each (n, size), or one
    row for all), evaluated in chunks of ``MAP_CHUNK`` samples; one (n, size) array per output."""
    n = max(r.shape[0] for r in rows)
    for i in outputs:
        if fn.size2_out(i) != 1:
            raise ValueError(f"map_rows: output {fn.name_out(i)!r} of {fn.name()} is not a column")
    outs = [np.empty((n, fn.size1_out(i))) for i in outputs]
    mapped: dict = {}
    for a in range(0, n, MAP_CHUNK):
        b = min(n, a + MAP_CHUNK)
        if b - a not in mapped:
            mapped[b - a] = fn.map(b - a)
        res = mapped[b - a](*[(r if r.shape[0] == 1 else r[a:b]).T for r in rows])
        res = res if isinstance(res, (list, tuple)) else [res]
        for out, i in zip(outs, outputs, strict=True):
            out[a:b] = np.asarray(res[i]).T
    return outs


__all__ = ["MAP_CHUNK", "function_buffer", "map_rows"]
