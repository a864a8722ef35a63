"""The noise mode: why the noisy plant is slower, and what integrating it differently would buy."""
from __future__ import annotations

import time

import numpy as np

from plant.operation import DEFAULT_CLOSED_LOOP
from plant.sensors import BSM1, BSM1_NOISE_FREE
from plant.simulator import Simulator
from plant.steady_state import steady_state

from .common import rel


def noise_levers(influent, n: int = 150, n_collocation: int = 10) -> dict:
    """Per 15-min interval of the BSM1 default closed loop on the plant with the BSM1 sensors (first ``n``
    intervals of ``influent`` from the steady state, seeded noise 0, pinned to one core): wall time [ms]
    and CVODES steps, and the largest relative state difference [-] from the plant's own integration at
    the end, for: the noise-free sensors; the plant as it integrates the noise (one integrator call per
    interval, the noise linear between its 1-min samples); the same with a 16-point output grid (CVODES
    stops at each sample); one call per 1-min noise segment (no kink inside a call, a cold restart at
    each); the same with the noise held over each minute (a loop reading its sensor once a minute); a
    restart at each knot inside one call (the noise a piecewise-constant control on the knot grid); a
    one-step method, which needs no restart (Radau IIA collocation of order 5, one element per 1-min noise
    segment, its steps counted as elements; over the first ``n_collocation`` intervals only, against the
    plant's own state there); and the plant's integration at rtol 1e-4 (ten times looser)."""
    import casadi as ca

    from plant import jit as plant_jit
    from plant.components import N_INFLUENT
    from plant.operation import N_OPERATION
    from plant.sensors import NOISE_KNOTS, NoiseSequence
    from plant.system import noise_inputs

    op = DEFAULT_CLOSED_LOOP.vector()
    sim = Simulator(instrumentation=BSM1)
    x0 = steady_state(sim, DEFAULT_CLOSED_LOOP, influent.data.mean(axis=0))
    noise, rows, K, dt = NoiseSequence(BSM1, 0), list(sim.functions.loop_noise_rows), NOISE_KNOTS, influent.dt_d
    knots = [noise.knots(k * dt, dt)[rows] for k in range(n)]
    jit = plant_jit.options(None) or {}
    base = sim.solver.cvodes_options()

    def timed(step_fn, stats_fn, count: int = n) -> tuple:
        x, steps = x0.copy(), 0.0
        t0 = time.perf_counter()
        for k in range(count):
            x = step_fn(x, k)
            steps += stats_fn()
        return x, 1e3 * (time.perf_counter() - t0) / count, steps / count

    def plant_stats(s):
        return lambda: s.integrator_stats()["nsteps"]

    out = {}
    quiet = Simulator(instrumentation=BSM1_NOISE_FREE)
    x_q, ms, st = timed(lambda x, k: quiet.step(x, op, influent.data[k], influent.data[k + 1], dt), plant_stats(quiet))
    out["noise-free sensors"] = {"ms": ms, "steps": st, "max_rel_diff": None}
    ref, ms, st = timed(lambda x, k: sim.step(x, op, influent.data[k], influent.data[k + 1], dt,
                                              noise_knots=knots[k]), plant_stats(sim))
    out["noise, as the plant integrates it"] = {"ms": ms, "steps": st, "max_rel_diff": 0.0}
    xs, o = ca.SX.sym("xs", sim.n_states), ca.SX.sym("op", N_OPERATION)
    d0, d1, h, tau = ca.SX.sym("d0", N_INFLUENT), ca.SX.sym("d1", N_INFLUENT), ca.SX.sym("dt"), ca.SX.sym("tau")
    d = d0 + tau * (d1 - d0)
    # 1. the plant's own integrand, with an output grid at the noise samples
    kn = ca.SX.sym("knots", len(rows) * (K + 1))
    e = noise_inputs(kn, tau, len(rows))
    dae = {"x": xs, "p": ca.vertcat(o, d0, d1, h, kn), "t": tau, "ode": h * sim.functions.fe(xs, o, d, ca.vertcat(*e))}
    with plant_jit.oracle_build():
        grid = ca.integrator("noise_grid", "cvodes", dae, 0.0, list(np.arange(1, K + 1) / K), {**base, **jit})

    def grid_step(x, k):
        r = grid(x0=x, p=np.r_[op, influent.data[k], influent.data[k + 1], dt, knots[k].ravel()])
        return np.asarray(r["xf"])[:, -1]

    x, ms, st = timed(grid_step, lambda: grid.stats()["nsteps"])
    out["16-point output grid"] = {"ms": ms, "steps": st, "max_rel_diff": rel(x, ref)}
    # 2. one call per noise segment, linear or held within it
    e0, e1 = ca.SX.sym("e0", len(rows)), ca.SX.sym("e1", len(rows))
    for label, held in (("one call per 1-min segment", False), ("... noise held over each minute", True)):
        seg = {"x": xs, "p": ca.vertcat(o, d0, d1, h, e0, e1), "t": tau,
               "ode": h * sim.functions.fe(xs, o, d, e0 if held else e0 + tau * (e1 - e0))}
        with plant_jit.oracle_build():
            integ = ca.integrator("noise_segment", "cvodes", seg, 0.0, 1.0, {**base, **jit})
        counted = [0.0]

        def seg_step(x, k, integ=integ, counted=counted):
            da, db = influent.data[k], influent.data[k + 1]
            counted[0] = 0.0
            for i in range(K):
                a, b = i / K, (i + 1) / K
                r = integ(x0=x, p=np.r_[op, da + a * (db - da), da + b * (db - da), dt / K, knots[k][:, i],
                                        knots[k][:, i + 1]])
                x = np.asarray(r["xf"]).ravel()
                counted[0] += integ.stats()["nsteps"]
            return x

        x, ms, st = timed(seg_step, lambda counted=counted: counted[0])
        out[label] = {"ms": ms, "steps": st, "max_rel_diff": rel(x, ref)}
    # 3. a cheap restart at each knot: the noise a piecewise-constant control on the knot grid, so CasADi
    # re-initialises CVODES at each knot within one call
    u = ca.SX.sym("u", 2 * len(rows) + 1)  # the segment's first and last noise, and its start tau
    ue = u[:len(rows)] + K * (tau - u[-1]) * (u[len(rows):2 * len(rows)] - u[:len(rows)])
    udae = {"x": xs, "p": ca.vertcat(o, d0, d1, h), "u": u, "t": tau, "ode": h * sim.functions.fe(xs, o, d, ue)}
    with plant_jit.oracle_build():
        ugrid = ca.integrator("noise_restart", "cvodes", udae, 0.0, list(np.arange(1, K + 1) / K), {**base, **jit})

    def restart_step(x, k):
        controls = np.vstack([knots[k][:, :-1], knots[k][:, 1:], np.arange(K) / K])
        r = ugrid(x0=x, p=np.r_[op, influent.data[k], influent.data[k + 1], dt], u=controls)
        return np.asarray(r["xf"])[:, -1]

    x, ms, st = timed(restart_step, lambda: ugrid.stats()["nsteps"])
    out["restart at each knot, one call"] = {"ms": ms, "steps": st, "max_rel_diff": rel(x, ref)}
    # 4. a one-step method needs no restart: Radau IIA collocation (order 5), one element per noise segment,
    # on the plant's own integrand; so slow that it runs the first n_collocation intervals only
    coll = ca.integrator("noise_radau", "collocation", dae, 0.0, 1.0,
                         {"number_of_finite_elements": K, "interpolation_order": 3, "collocation_scheme": "radau",
                          "rootfinder": "fast_newton",
                          "rootfinder_options": {"linear_solver": "csparse", "abstol": 1e-10}})
    m = min(n, n_collocation)
    x_c, ms, _ = timed(lambda x, k: np.asarray(coll(x0=x, p=np.r_[op, influent.data[k], influent.data[k + 1], dt,
                                                                  knots[k].ravel()])["xf"]).ravel(),
                       lambda: 0.0, m)
    x_p, _, _ = timed(lambda x, k: sim.step(x, op, influent.data[k], influent.data[k + 1], dt,
                                            noise_knots=knots[k]), lambda: 0.0, m)
    out[f"Radau IIA, an element per knot ({m})"] = {"ms": ms, "steps": float(K), "max_rel_diff": rel(x_c, x_p)}
    loose = Simulator(instrumentation=BSM1, rtol=sim.rtol * 10)
    x, ms, st = timed(lambda x, k: loose.step(x, op, influent.data[k], influent.data[k + 1], dt,
                                              noise_knots=knots[k]), plant_stats(loose))
    out[f"rtol {loose.rtol:g}"] = {"ms": ms, "steps": st, "max_rel_diff": rel(x, ref)}
    return out
