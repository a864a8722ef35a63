"""The BSM2 plant in time: its DAE (``plant.bsm2.system``) integrated with IDAS over an influent, one
call per day, the outputs at every 15-min sample.

The integration is set by the ``SolverSettings`` both plants take (``plant.simulation.solver``):
its ``rtol``, ``atol`` and ``linear_solver`` are IDAS's; ``BSM2_REFERENCE_SOLVER`` is the ring
test's set-up. The influent is linear between its samples (``interpolation='linear'``, the only one
offered); the fixed-step methods of BSM1 are not offered for the BSM2 DAE, whose algebraic states
(the digester's pH and S_h2) a fixed explicit step cannot carry.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from plant.bsm2.layout import INFLUENT_ROW, N_ALGEBRAIC, OUTPUT_NAMES
from plant.bsm2.system import BSM2Model
from plant.errors import PlantError
from plant.instrumentation.noise import NOISE_SAMPLE_MIN
from plant.simulation.solver import SolverSettings
from plant.units.components import COMPONENTS


@dataclass(frozen=True)
class Samples:
    """A BSM2 run sampled every 15 min (one row per sample time ``t_d``).

    Attributes:
        t_d: Sample times [d].
        influent: The influent rows (``INFLUENT_ROW``: g/m3, m3/d, deg C).
        effluent: The effluent (13 components g/m3, Q m3/d, T deg C), the bypass included.
        sludge: The sludge for disposal (13 components, Q m3/d, TSS g/m3).
        named: The ``output_names`` columns.
        x_end: The final differential state (``STATE_LAYOUT``).
        z_end: The final algebraic state (the digester's pH and ln S_h2).
        output_names: The names of ``named``'s columns (``plant.bsm2.layout.OUTPUT_NAMES``, then the
            closed loop's).
    """

    t_d: np.ndarray
    influent: np.ndarray
    effluent: np.ndarray
    sludge: np.ndarray
    named: np.ndarray
    x_end: np.ndarray
    z_end: np.ndarray
    output_names: tuple = OUTPUT_NAMES

    def column(self, name: str) -> np.ndarray:
        return self.named[:, self.output_names.index(name)]


BSM2_REFERENCE_SOLVER = SolverSettings(rtol=1e-6, atol=1e-8)
"""IDAS as the BSM2 open loop is validated with (``experiments.bsm2_validation``)."""
IDAS_MAX_STEPS = 100000
"""IDAS's internal steps per call (one day of influent) before it gives up."""


def check_solver(solver: SolverSettings) -> None:
    """Refuse, naming the field, what of ``solver`` the BSM2 integration does not offer."""
    if solver.fixed_step is not None:
        raise ValueError(f"SolverSettings.fixed_step = {solver.fixed_step!r}: the BSM2 plant is integrated with IDAS "
                         "only (its DAE has algebraic states); leave fixed_step None")
    if solver.interpolation != "linear":
        raise ValueError(f"SolverSettings.interpolation = {solver.interpolation!r}: the BSM2 influent is read linearly "
                         "between its samples; use 'linear'")


def integrate(model: BSM2Model, rows: np.ndarray, t_d: np.ndarray, x0, z0, *,
              solver: SolverSettings = BSM2_REFERENCE_SOLVER, steps_per_call: int = 96, progress=None,
              fine: np.ndarray | None = None) -> Samples:
    """Integrate the plant over the input ``rows`` (the ``model.input_names`` but its ``fine_inputs``, as
    columns at times ``t_d``, a uniform grid: the influent, then the closed loop's inputs), linear between
    samples but for ``model.held_inputs`` (held at each call's first value: they may change only where a
    call starts), and ``fine`` (the ``fine_inputs`` as columns once a minute from ``t_d[0]``, linear between
    them), from ``x0, z0``; one IDAS call per ``steps_per_call`` samples, the outputs at every sample.
    ``progress(done, total)`` is called after each call. Raises ``PlantError`` with the time and state
    where IDAS fails."""
    check_solver(solver)
    rows, t_d = np.asarray(rows, float), np.asarray(t_d, float)
    n_fine = len(model.fine_inputs)
    n_in = len(model.input_names) - n_fine
    if rows.ndim != 2 or rows.shape[1] != n_in:
        raise ValueError(f"BSM2 inputs: expected {n_in} columns ({', '.join(model.input_names[:n_in])}), got array "
                         f"of shape {rows.shape}")
    dt = float(t_d[1] - t_d[0])
    if not np.allclose(np.diff(t_d), dt, atol=2e-5):
        raise ValueError("BSM2 influent: the samples must be on a uniform grid")
    K = steps_per_call
    held = [model.input_names.index(n) for n in model.held_inputs]
    _check_held(rows, t_d, held, K, model.input_names)
    per_sample = int(round(dt * 24 * 60 / NOISE_SAMPLE_MIN))  # fine samples per influent sample
    Kf = K * per_sample if n_fine else 0
    fine = _check_fine(fine, n_fine, (len(t_d) - 1) * per_sample + 1, model.fine_inputs)
    xs, zs, tau = ca.SX.sym("x", model.n_states), ca.SX.sym("z", N_ALGEBRAIC), ca.SX.sym("t")
    p = ca.SX.sym("p", (K + 1) * n_in + (Kf + 1) * n_fine)
    P = ca.reshape(p[:(K + 1) * n_in], n_in, K + 1)
    knots = ca.DM(np.arange(K + 1) / K)
    d = [P[i, 0] if i in held else ca.pw_lin(tau, knots, P[i, :].T) for i in range(n_in)]
    if n_fine:
        PF = ca.reshape(p[(K + 1) * n_in:], n_fine, Kf + 1)
        fine_knots = ca.DM(np.arange(Kf + 1) / Kf)
        d += [ca.pw_lin(tau, fine_knots, PF[i, :].T) for i in range(n_fine)]
    ode, alg = model.dae(xs, zs, ca.vertcat(*d))
    grid = list(np.arange(1, K + 1) / K)
    F = ca.integrator("bsm2", "idas", {"x": xs, "z": zs, "p": p, "t": tau, "ode": K * dt * ode, "alg": alg},
                      0.0, grid, {"abstol": solver.atol, "reltol": solver.rtol, "max_num_steps": IDAS_MAX_STEPS,
                                  "linear_solver": solver.linear_solver})
    n = len(t_d)
    eff, sl, nm = (np.zeros((n, k)) for k in (len(COMPONENTS) + 2, len(COMPONENTS) + 2, len(model.output_names)))
    x, z = np.asarray(x0, float), np.asarray(z0, float)

    def record(k, xk, zk):
        d_k = rows[k] if not n_fine else np.r_[rows[k], fine[k * per_sample]]
        e, s_, m = model.outputs(xk, zk, d_k)
        eff[k], sl[k], nm[k] = (np.asarray(v).ravel() for v in (e, s_, m))

    record(0, x, z)
    k = 0
    calls = (n - 1 + K - 1) // K
    for c in range(calls):
        m = min(K, n - 1 - k)
        block = rows[k:k + m + 1]
        if m < K:  # the last call: pad with the last sample (only the first m outputs are used)
            block = np.vstack([block, np.repeat(block[-1:], K - m, axis=0)])
        p_call = block.ravel()
        if n_fine:
            fb = fine[k * per_sample:(k + m) * per_sample + 1]
            fb = np.vstack([fb, np.repeat(fb[-1:], Kf + 1 - len(fb), axis=0)])
            p_call = np.r_[p_call, fb.ravel()]
        try:
            sol = F(x0=x, z0=z, p=p_call)
        except RuntimeError as err:
            raise PlantError(f"BSM2: IDAS failed between t = {t_d[k]:g} and {t_d[k + m]:g} d: {err}",
                             float(t_d[k]), x) from err
        xf, zf = np.asarray(sol["xf"]), np.asarray(sol["zf"])
        for j in range(m):
            record(k + j + 1, xf[:, j], zf[:, j])
        x, z = xf[:, m - 1], zf[:, m - 1]
        k += m
        if progress is not None:
            progress(c + 1, calls)
    return Samples(t_d=t_d, influent=rows[:, :len(INFLUENT_ROW)], effluent=eff, sludge=sl, named=nm, x_end=x, z_end=z,
                   output_names=model.output_names)


def _check_fine(fine, n_fine: int, n_samples: int, names: tuple):
    """The fine inputs as an (n_samples, n_fine) array, or a ValueError naming what is wrong."""
    if not n_fine:
        if fine is not None:
            raise ValueError("BSM2 inputs: fine= given, but the model has no input sampled once a minute")
        return None
    if fine is None:
        raise ValueError(f"BSM2 inputs: the model reads {', '.join(names)} once a minute; give fine=")
    fine = np.asarray(fine, float).reshape(len(fine), -1)
    if fine.shape[0] < n_samples or fine.shape[1] != n_fine or not np.all(np.isfinite(fine[:n_samples])):
        raise ValueError(f"BSM2 inputs: fine= must be {n_samples} finite rows (once a minute over the run) of "
                         f"{n_fine} column(s) ({', '.join(names)}), got shape {fine.shape}")
    return fine[:n_samples]


def _check_held(rows: np.ndarray, t_d: np.ndarray, held: list, K: int, names: tuple) -> None:
    """Refuse a held input that changes inside an integration call (naming it and the time)."""
    for i in held:
        for k0 in range(0, len(t_d) - 1, K):
            block = rows[k0:min(k0 + K, len(t_d) - 1), i]
            if np.any(block != block[0]):
                j = k0 + int(np.argmax(block != block[0]))
                raise ValueError(f"BSM2 inputs: {names[i]} changes at t = {t_d[j]:g} d, inside the integration "
                                 f"call from {t_d[k0]:g} d; it may change only where a call starts (every "
                                 f"{K} samples from the run's start)")


__all__ = ["Samples", "BSM2_REFERENCE_SOLVER", "check_solver", "integrate"]
