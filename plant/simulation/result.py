"""The result of a simulation: samples of a run, saved and loaded as one file."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from plant.bsm1.model import INPUT_NAMES
from plant.bsm1.system import SYSTEM_STATE_NAMES
from plant.infrastructure.files import arrays_sha256, atomic_write
from plant.instrumentation.operation import OP


@dataclass
class SimulationResult:
    """Samples of a simulation at t_k = t_0 + k dt, k = 0..n.

    t_d (n+1,) [d]; states (n+1, 149) system states; operations (n+1, 19) operation vectors in
    effect from t_k (slots ``plant.instrumentation.operation.OPERATION_SLOTS``); influent (n+1, 14); inputs (n+1, 8)
    plant inputs applied at t_k (``plant.bsm1.model.INPUT_NAMES``: Q_a, Q_r, Q_w [m3/d], KLa1..5 [1/d]);
    weather: labels per sample or None; infos: per-decision numeric info (e.g. solve_time_s), each an
    array of length n; steps: per-step values of the step summary (e.g. cost_EUR), each of length n;
    traces: named series kept by ``compact`` (length n+1 for samples, n for steps); meta: JSON-able
    description (settings, evaluation, controller state).

    A compact result (``compact``) drops the full arrays (states etc. are None) and keeps the named
    traces and the final state; ``trace(name)`` reads either kind by name.
    """

    t_d: np.ndarray
    states: np.ndarray | None
    operations: np.ndarray | None
    influent: np.ndarray | None
    inputs: np.ndarray | None
    weather: tuple | None = None
    infos: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    steps: dict = field(default_factory=dict)
    traces: dict = field(default_factory=dict)
    end_state: np.ndarray | None = None

    ARRAYS = ("t_d", "states", "operations", "influent", "inputs", "end_state")

    @property
    def n_steps(self) -> int:
        return int(self.t_d.size - 1)

    @property
    def dt_d(self) -> float:
        return float(self.t_d[1] - self.t_d[0])

    @property
    def final_state(self) -> np.ndarray:
        """The system state at the last sample (149,)."""
        if self.end_state is not None:
            return np.array(self.end_state, float)
        return self.states[-1].copy()

    def index_of(self, t_d: float) -> int:
        """Sample index of time ``t_d`` [d] (nearest sample)."""
        k = int(round((t_d - self.t_d[0]) / self.dt_d))
        if not 0 <= k < self.t_d.size:
            raise ValueError(f"t = {t_d} d is outside the simulated span "
                             f"[{self.t_d[0]}, {self.t_d[-1]}] d")
        return k

    def trace(self, name: str) -> np.ndarray:
        """A named series: a kept trace, a step value ('cost_EUR'), a decision info, a system state
        ('tank5.S_NH'), an operation slot ('DO5_setpoint_g_m3') or a plant input ('KLa5')."""
        if name in self.traces:
            return self.traces[name]
        if name in self.steps:
            return self.steps[name]
        if name in self.infos:
            return self.infos[name]
        index = self.meta.get("state_names") or SYSTEM_STATE_NAMES
        if self.states is not None and name in index:
            return self.states[:, index.index(name)]
        if self.operations is not None and name in OP:
            return self.operations[:, OP[name]]
        if self.inputs is not None and name in INPUT_NAMES:
            return self.inputs[:, INPUT_NAMES.index(name)]
        avail = sorted(self.traces) + sorted(self.steps) + sorted(self.infos)
        if self.states is not None:
            avail += ["<system state name, e.g. tank5.S_NH>", "<operation slot, e.g. DO5_setpoint_g_m3>",
                      "<input, e.g. KLa5>"]
        raise KeyError(f"no trace {name!r} in this result; available: {avail}")

    def compact(self, names=()) -> SimulationResult:
        """A result without the full arrays: the step values, infos, the named traces and the final state."""
        traces = {n: np.asarray(self.trace(n)) for n in names}
        return SimulationResult(self.t_d.copy(), None, None, None, None, self.weather, dict(self.infos),
                                dict(self.meta), dict(self.steps), traces, self.final_state)

    def arrays(self) -> dict:
        """{name: array} of everything ``save`` writes but the metadata (the states and the like, the
        infos, steps and traces under their prefixes)."""
        arrays = {k: getattr(self, k) for k in self.ARRAYS if getattr(self, k) is not None}
        arrays.update({f"info__{k}": v for k, v in self.infos.items()})
        arrays.update({f"step__{k}": v for k, v in self.steps.items()})
        arrays.update({f"trace__{k}": v for k, v in self.traces.items()})
        return arrays

    def content_sha256(self) -> str:
        """The SHA-256 of the result's numbers (``arrays``: names, dtypes, shapes and bytes, in name order)
        and its weather labels: what a stored run's file carries and is checked against on loading."""
        return arrays_sha256(self.arrays(), json.dumps(list(self.weather) if self.weather is not None
                                                       else None).encode())

    def save(self, path) -> None:
        """Write one compressed .npz atomically (``plant.infrastructure.files.atomic_write``); a failed write raises
        ``FileWriteError`` naming the file."""
        path = Path(path)
        arrays = self.arrays()
        meta = dict(self.meta, weather=list(self.weather) if self.weather is not None else None)
        atomic_write(path, lambda tmp: np.savez_compressed(tmp, meta=np.array(json.dumps(meta)), **arrays))

    @classmethod
    def load(cls, path) -> SimulationResult:
        """Read a saved result; any unreadable, truncated or inconsistent file raises ValueError naming it."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                parts = {pre: {k[len(pre):]: z[k] for k in z.files if k.startswith(pre)}
                         for pre in ("info__", "step__", "trace__")}
                arrays = {k: (z[k] if k in z.files else None) for k in cls.ARRAYS}
        except Exception as exc:  # zipfile, zlib, OSError, JSON, missing keys: all mean "not readable"
            raise ValueError(f"{path}: not a readable simulation result ({type(exc).__name__}: {exc})") from None
        if arrays["t_d"] is None:
            raise ValueError(f"{path}: not a simulation result (no t_d)")
        w = meta.pop("weather", None)
        res = cls(arrays["t_d"], arrays["states"], arrays["operations"], arrays["influent"], arrays["inputs"],
                  tuple(w) if w is not None else None, parts["info__"], meta, parts["step__"], parts["trace__"],
                  arrays["end_state"])
        n = res.t_d.size
        for name in ("states", "operations", "influent", "inputs"):
            a = getattr(res, name)
            if a is not None and a.shape[0] != n:
                raise ValueError(f"{path}: field {name} has {a.shape[0]} rows, expected {n}")
        for kind, group in (("info", res.infos), ("step", res.steps)):
            for k, v in group.items():
                if v.shape[0] != n - 1:
                    raise ValueError(f"{path}: {kind} {k!r} has {v.shape[0]} values, expected {n - 1}")
        if res.weather is not None and len(res.weather) != n:
            raise ValueError(f"{path}: {len(res.weather)} weather labels for {n} samples")
        return res


__all__ = ["SimulationResult"]
