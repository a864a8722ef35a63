"""The one simulation loop for every controller, and the result object it returns."""
from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .components import N_COMP, N_PLANT_STATES
from .control import Observation
from .evaluation import EvaluationInput, assess
from .influent import Influent
from .system import Operation, PlantError, Simulator


class ProgressBar:
    """A one-line text progress bar with an ETA, written to stderr."""

    def __init__(self, total: int, label: str = "", enabled: bool = True, every_s: float = 0.5):
        self.total, self.label, self.enabled, self.every_s = max(total, 1), label, enabled, every_s
        self.t0 = time.perf_counter()
        self._last = 0.0

    def update(self, done: int) -> None:
        now = time.perf_counter()
        if not self.enabled or (now - self._last < self.every_s and done < self.total):
            return
        self._last = now
        frac = done / self.total
        elapsed = now - self.t0
        eta = elapsed / frac - elapsed if frac > 0 else float("nan")
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r{self.label} [{bar:<30}] {100 * frac:5.1f}%  "
                         f"elapsed {elapsed:6.0f} s  ETA {eta:6.0f} s")
        if done >= self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


@dataclass
class SimulationResult:
    """Samples of a simulation at t_k = t_0 + k dt, k = 0..n.

    t_d (n+1,) [d]; states (n+1, 149) system states; operations (n+1, 16) operation vectors in
    effect from t_k; influent (n+1, 14); inputs (n+1, 8) plant inputs applied at t_k (Q_a, Q_r,
    Q_w [m3/d], KLa1..5 [1/d]); weather: labels per sample or None; infos: per-decision numeric
    info (e.g. solve_time_s), each an array of length n; meta: free-form description.
    """

    t_d: np.ndarray
    states: np.ndarray
    operations: np.ndarray
    influent: np.ndarray
    inputs: np.ndarray
    weather: tuple | None = None
    infos: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)

    @property
    def dt_d(self) -> float:
        return float(self.t_d[1] - self.t_d[0])

    @property
    def final_state(self) -> np.ndarray:
        return self.states[-1].copy()

    def index_of(self, t_d: float) -> int:
        """Sample index of time ``t_d`` [d] (nearest sample)."""
        k = int(round((t_d - self.t_d[0]) / self.dt_d))
        if not 0 <= k < self.t_d.size:
            raise ValueError(f"t = {t_d} d is outside the simulated span "
                             f"[{self.t_d[0]}, {self.t_d[-1]}] d")
        return k

    def save(self, path) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = dict(t_d=self.t_d, states=self.states, operations=self.operations,
                      influent=self.influent, inputs=self.inputs)
        arrays.update({f"info__{k}": v for k, v in self.infos.items()})
        meta = dict(self.meta, weather=list(self.weather) if self.weather is not None else None)
        tmp = path.with_suffix(".tmp.npz")
        np.savez_compressed(tmp, meta=np.array(json.dumps(meta)), **arrays)
        tmp.replace(path)

    @classmethod
    def load(cls, path) -> "SimulationResult":
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                infos = {k[len("info__"):]: z[k] for k in z.files if k.startswith("info__")}
                res = cls(z["t_d"], z["states"], z["operations"], z["influent"], z["inputs"],
                          None, infos, meta)
        except (OSError, KeyError, ValueError) as exc:
            raise ValueError(f"{path}: not a readable simulation result ({exc})") from None
        w = res.meta.pop("weather", None)
        res.weather = tuple(w) if w is not None else None
        n = res.t_d.size
        for name in ("states", "operations", "influent", "inputs"):
            if getattr(res, name).shape[0] != n:
                raise ValueError(f"{path}: field {name} has {getattr(res, name).shape[0]} rows, "
                                 f"expected {n}")
        return res


def simulate(sim: Simulator, controller, influent: Influent, x0: np.ndarray, *,
             n_steps: int | None = None, decision_every: int = 1, seed: int | None = None,
             progress: bool = False, label: str = "", step_summary=None) -> SimulationResult:
    """Run ``controller`` on the plant over ``influent`` from system state ``x0``.

    One step is one influent sample interval (15 min for BSM1 files). Every ``decision_every``
    steps the controller gets an Observation and returns the Operation for the next steps.
    ``step_summary(sim, x_prev, x_next, op, d0, d1, dt)``, if given, returns a dict passed to the
    controller as ``obs.last_step`` (e.g. the step's operation cost). The influent's last sample
    is held beyond its end; ``n_steps`` defaults to the number of influent samples.
    """
    if decision_every < 1:
        raise ValueError(f"simulate: decision_every must be >= 1, got {decision_every}")
    x0 = np.asarray(x0, float).ravel()
    if x0.size != sim.f.size1_in(0):
        raise ValueError(f"simulate: x0 must have {sim.f.size1_in(0)} entries (system state), got {x0.size}")
    dt = influent.dt_d
    n = len(influent) if n_steps is None else int(n_steps)
    if n < 1:
        raise ValueError(f"simulate: n_steps must be >= 1, got {n}")
    idx = np.minimum(np.arange(n + 1), len(influent) - 1)
    D = influent.data[idx]
    weather = None if influent.weather is None else tuple(influent.weather[i] for i in idx)
    t = influent.t_d[0] + dt * np.arange(n + 1)
    X = np.empty((n + 1, x0.size))
    OPS = np.empty((n + 1, 16))
    X[0] = x0
    infos: dict = {}
    controller.reset(seed=seed)
    bar = ProgressBar(n, label or getattr(controller, "name", ""), enabled=progress)
    op_vec, last = None, None
    for k in range(n):
        if k % decision_every == 0:
            obs = Observation(t[k], X[k], D[k], None if weather is None else weather[k], last)
            t0 = time.perf_counter()
            operation, info = controller.act(obs)
            elapsed = time.perf_counter() - t0
            if not isinstance(operation, Operation):
                raise TypeError(f"controller {controller.name!r} returned {type(operation).__name__}, "
                                "expected an Operation")
            op_vec = operation.vector()
            info = dict(info, decision_time_s=elapsed)
            for key, val in info.items():
                if isinstance(val, (int, float, bool, np.integer, np.floating, np.bool_)):
                    infos.setdefault(key, np.full(n, np.nan))[k] = float(val)
        OPS[k] = op_vec
        try:
            X[k + 1] = sim.step(X[k], op_vec, D[k], D[k + 1], dt, t_d=t[k])
        except PlantError as exc:
            exc.partial = _result(sim, t[:k + 1], X[:k + 1], OPS[:k + 1], D[:k + 1],
                                  None if weather is None else weather[:k + 1], infos, {})
            raise
        if step_summary is not None:
            last = step_summary(sim, X[k], X[k + 1], op_vec, D[k], D[k + 1], dt)
        bar.update(k + 1)
    OPS[n] = op_vec
    meta = {"controller": getattr(controller, "name", type(controller).__name__),
            "influent": influent.source, "interpolation": sim.interpolation,
            "rtol": sim.rtol, "atol": sim.atol}
    return _result(sim, t, X, OPS, D, weather, infos, meta)


def _result(sim, t, X, OPS, D, weather, infos, meta) -> SimulationResult:
    U = sim.applied_inputs(X, OPS, D)
    return SimulationResult(t, X, OPS, D, U, weather, infos, meta)


def stream_samples(sim: Simulator, result: SimulationResult, k0: int, k1: int):
    """Effluent and underflow compositions with flows at samples k0..k1-1 (each (n, 14))."""
    streams = sim.model.streams.map(k1 - k0)
    eff, und, _, _ = streams(result.states[k0:k1, :N_PLANT_STATES].T, result.inputs[k0:k1].T,
                             result.influent[k0:k1].T)
    return np.asarray(eff).T, np.asarray(und).T


def tss_inventory_kg(sim: Simulator, x: np.ndarray) -> float:
    """TSS mass [kg SS] in the reactors and the settler for plant/system state ``x``."""
    from .evaluation import tss
    p = sim.params
    c = x[:5 * N_COMP].reshape(5, N_COMP)
    reactors = float(np.sum(tss(c) * np.asarray(p.volumes_m3)))
    st = p.settler
    settler = float(np.sum(x[5 * N_COMP:5 * N_COMP + st.n_layers]) * st.area_m2 * st.layer_height_m)
    return (reactors + settler) / 1000.0


def evaluate(sim: Simulator, result: SimulationResult, t_start_d: float, t_end_d: float) -> dict:
    """BSM1 performance criteria over samples with t in [t_start_d, t_end_d)."""
    k0, k1 = result.index_of(t_start_d), result.index_of(t_end_d)
    if k1 <= k0:
        raise ValueError(f"evaluate: empty window [{t_start_d}, {t_end_d}) d")
    eff, und = stream_samples(sim, result, k0, k1)
    U = result.inputs[k0:k1]
    inp = EvaluationInput(
        effluent=eff[:, :N_COMP], underflow=und[:, :N_COMP], Q_e=eff[:, N_COMP],
        Q_w=U[:, 2], Q_r=U[:, 1], Q_a=U[:, 0], KLa=U[:, 3:8], influent=result.influent[k0:k1],
        tss_inventory_start_kg=tss_inventory_kg(sim, result.states[k0]),
        tss_inventory_end_kg=tss_inventory_kg(sim, result.states[k1]), dt=result.dt_d)
    return assess(inp, sim.params)


__all__ = ["simulate", "SimulationResult", "evaluate", "stream_samples", "tss_inventory_kg",
           "ProgressBar"]
