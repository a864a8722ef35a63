"""Speed benchmark: simulated days per wall-clock second of the 14-day closed-loop dry run.

    python -m experiments.benchmark [--repeat 3] [--nmpc]

Runs the BSM1 default PI control (DO 2 g/m3 in tank 5, nitrate 1 g N/m3 in tank 2) over 14 dry
days of the built-in influent, one 15-min interval per integrator call (the way supervisory
controllers drive it), pinned to one core where the OS allows, with the right-hand side
JIT-compiled and interpreted. Prints the speed and where the time goes (CVODES statistics), then
the same run as a closed loop around the plant: a fixed operation with the step cost, the operator
and the ITPI agent (each with the step cost), against the bare plant (``loop_overhead``); and the
bare plant with the BSM1 sensors and KLa5 actuator, without and with the measurement noise
(``sensor_speeds``).
With ``--noise``: why the noisy plant is slower, and what integrating it differently would buy: the
CVODES steps and time per 15-min interval of the plant with the BSM1 sensors, without noise, with it as
the plant integrates it (one call per interval, the noise a piecewise-linear input with a kink each
minute), and with the levers measured against it (``noise_levers``).
With ``--replay``: what replaying the operator's stored run saves an instructed ITPI arm of the main
job (``run_replay``).
With ``--nmpc``: the economic NMPC's solve times over one closed-loop built-in dry day (96
decisions, perfect forecast), median and 95th percentile, with the NLP JIT-compiled and not; and the
NMPC planning from the EKF on the plant with the BSM1 sensors and noise: its solve and its whole
decision (the filter's update included).
"""
from __future__ import annotations

import argparse
import contextlib
import io
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from controllers.nmpc import EconomicNMPC, NMPCSettings, PerfectForecast
from controllers.registry import ControllerContext, make, spec
from experiments.core.pages import git_commit
from experiments.core.paths import DATA
from experiments.core.runs import one_blas_thread
from plant.builtin_influent import builtin_influent
from plant.control import FixedOperation
from plant.cost import StepCost
from plant.influent import STEPS_PER_DAY, Influent, read_influent
from plant.operation import DEFAULT_CLOSED_LOOP
from plant.sensors import BSM1, BSM1_NOISE_FREE, IDEAL
from plant.simulate import simulate
from plant.simulator import PlantSetup, Simulator
from plant.steady_state import steady_state


def _pin_one_core() -> str:
    if hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
            return "pinned to one core"
        except OSError:
            pass
    return "not pinned"


def _profile(sim: Simulator, influent, x0, n: int = 200) -> dict:
    """CVODES counters and the time spent in the right-hand side and its Jacobian per interval."""
    op = DEFAULT_CLOSED_LOOP.vector()
    per_step = ("nsteps", "nfevals", "nlinsetups", "nniters")  # CVODES' counters of the last step
    running = ("n_call_jacF", "t_wall_daeF", "t_wall_jacF")    # added up over the steps
    acc = dict.fromkeys(per_step + running, 0.0)
    x = sim.step(x0, op, influent.data[0], influent.data[1], influent.dt_d)
    start = sim.integrator_stats()
    t0 = time.perf_counter()
    for k in range(n):
        x = sim.step(x, op, influent.data[k], influent.data[k + 1], influent.dt_d)
        st = sim.integrator_stats()
        for key in per_step:
            acc[key] += st[key]
    wall = time.perf_counter() - t0
    for key in running:
        acc[key] = st[key] - start[key]
    out = {k: v / n for k, v in acc.items()}
    out["wall_per_interval_s"] = wall / n
    return out


def run(repeat: int = 3, influent_file=None) -> dict:
    one_blas_thread()  # as every study run (runs.execute)
    pin = _pin_one_core()
    if influent_file is None:
        influent = builtin_influent(["dry"] * 14)
    else:
        influent = read_influent(influent_file)
    results = {"machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, {pin}",
               "influent": influent.source}
    for jit in (True, False):
        sim = Simulator(jit=jit)
        label = "JIT-compiled" if sim.jit_used else "interpreted"
        x0 = steady_state(sim, DEFAULT_CLOSED_LOOP, influent.data.mean(axis=0))
        controller = FixedOperation(DEFAULT_CLOSED_LOOP)
        walls = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            simulate(sim, controller, influent, x0)
            walls.append(time.perf_counter() - t0)
        best = min(walls)
        prof = _profile(sim, influent, x0)
        results[label] = {"days_per_s": 14.0 / best, "wall_s": best, "median_wall_s": float(np.median(walls)),
                          "profile": prof}
        if not sim.jit_used and jit:
            break
    results["loops"] = loop_overhead(influent, repeat)
    results["sensors"] = sensor_speeds(influent, repeat)
    return results


def sensor_speeds(influent, repeat: int = 3) -> dict:
    """Simulated days per second of the bare plant (default PI loops, fixed operation) with ideal
    sensors, with the BSM1 sensors and KLa5 actuator without noise, and with the noise (seed 0)."""
    days = len(influent) / STEPS_PER_DAY
    out = {}
    for name, inst in (("ideal sensors", IDEAL), ("BSM1 sensors, no noise", BSM1_NOISE_FREE),
                       ("BSM1 sensors and noise", BSM1)):
        sim = Simulator(instrumentation=inst)
        x0 = steady_state(sim, DEFAULT_CLOSED_LOOP, influent.data.mean(axis=0))
        walls = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            simulate(sim, FixedOperation(DEFAULT_CLOSED_LOOP), influent, x0, seed=0)
            walls.append(time.perf_counter() - t0)
        out[name] = {"wall_s": min(walls), "days_per_s": days / min(walls), "n_states": sim.n_states}
    return out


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
    out["16-point output grid"] = {"ms": ms, "steps": st, "max_rel_diff": _rel(x, ref)}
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
        out[label] = {"ms": ms, "steps": st, "max_rel_diff": _rel(x, ref)}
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
    out["restart at each knot, one call"] = {"ms": ms, "steps": st, "max_rel_diff": _rel(x, ref)}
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
    out[f"Radau IIA, an element per knot ({m})"] = {"ms": ms, "steps": float(K), "max_rel_diff": _rel(x_c, x_p)}
    loose = Simulator(instrumentation=BSM1, rtol=sim.rtol * 10)
    x, ms, st = timed(lambda x, k: loose.step(x, op, influent.data[k], influent.data[k + 1], dt,
                                              noise_knots=knots[k]), plant_stats(loose))
    out[f"rtol {loose.rtol:g}"] = {"ms": ms, "steps": st, "max_rel_diff": _rel(x, ref)}
    return out


def _rel(x: np.ndarray, ref: np.ndarray) -> float:
    """The largest relative difference [-] of two system states (1e-3 added to each magnitude)."""
    return float(np.max(np.abs(x - ref) / (np.abs(ref) + 1e-3)))


def loop_overhead(influent, repeat: int = 3) -> dict:
    """Best-of-``repeat`` wall time [s] of the 14-day run: the bare plant (a fixed operation, no step
    summary) and the closed loops with the step cost (fixed operation, operator, ITPI agent learning
    from the start), and each one's ratio to the bare plant."""
    sim = Simulator()
    x0 = steady_state(sim, DEFAULT_CLOSED_LOOP, influent.data.mean(axis=0))
    if influent.weather is None:  # the operator needs labels: a 14-day dry file is dry weather
        influent = Influent(influent.t_d, influent.data, ("dry",) * len(influent), influent.source)
    cases = {"bare plant": (lambda: FixedOperation(DEFAULT_CLOSED_LOOP), None),
             "fixed operation + cost": (lambda: FixedOperation(DEFAULT_CLOSED_LOOP), StepCost),
             "operator + cost": (lambda: make("operator"), StepCost),
             "ITPI agent + cost": (lambda: make("itpi"), StepCost)}
    out = {}
    for name, (controller, summary) in cases.items():
        walls, plants = [], []
        for _ in range(repeat):
            ctrl, step_summary = controller(), (summary() if summary else None)
            with _timed_steps(sim) as plant_s:
                t0 = time.perf_counter()
                simulate(sim, ctrl, influent, x0, seed=0, step_summary=step_summary)
                walls.append(time.perf_counter() - t0)
            plants.append(plant_s[0])
        best = int(np.argmin(walls))
        out[name] = {"wall_s": walls[best], "plant_s": plants[best],
                     "ratio": walls[best] / out["bare plant"]["wall_s"] if out else 1.0,
                     "outside_plant": (walls[best] - plants[best]) / plants[best]}
    return out


@contextlib.contextmanager
def _timed_steps(sim):
    """Adds the wall time [s] spent in ``sim.step`` (the integrator and its checks) to the yielded
    one-element list. A controller that moves the set-point makes the plant itself work harder (CVODES
    takes more steps after each change): the loop's own cost is the time outside the plant steps."""
    spent = [0.0]

    def step(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return Simulator.step(sim, *args, **kwargs)
        finally:
            spent[0] += time.perf_counter() - t0

    sim.step = step
    try:
        yield spent
    finally:
        del sim.step


def run_nmpc(days: int = 1) -> dict:
    """Solve times of the NMPC over ``days`` closed-loop built-in dry days, per JIT setting; and, where
    there are two cores, the NMPC in two pool workers at once (``nmpc_workers``)."""
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    # first, before this process pins itself or solves anything: OpenBLAS sizes its thread pool at its
    # first threaded call from the cores it may use, and forked workers inherit a pool made here
    workers = nmpc_workers(cores) if cores and len(cores) >= 2 else None
    one_blas_thread()  # as every study run (runs.execute): the EKF's and IPOPT's linear algebra on one thread
    pin = _pin_one_core()
    influent = builtin_influent(["dry"] * (days + 1))
    out = {"machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, {pin}"}
    sim = Simulator()
    x0 = steady_state(sim, DEFAULT_CLOSED_LOOP, influent.data[:STEPS_PER_DAY].mean(axis=0))
    setpoints = {}
    for jit, expand in ((False, False), (True, False), (False, True)):
        t0 = time.perf_counter()
        ctrl = EconomicNMPC(sim.model, NMPCSettings(forecast="perfect"), forecast=PerfectForecast(influent), jit=jit,
                            expand=expand)
        build = time.perf_counter() - t0
        res = simulate(sim, ctrl, influent, x0, n_steps=STEPS_PER_DAY * days, step_summary=StepCost(), oracle=True)
        label = "expanded (SX) NLP" if expand else "JIT-compiled NLP" if ctrl.jit_used else "interpreted NLP"
        out[label] = _solve_stats(res, ctrl, build)
        setpoints[label] = res.trace("DO_setpoint_g_m3")
    out["expanded (SX) NLP"]["setpoint_max_diff_g_m3"] = float(np.max(np.abs(
        setpoints["expanded (SX) NLP"] - setpoints["interpreted NLP"])))
    # planning from the EKF of the measured signals, on the plant with the BSM1 sensors and noise
    setup = PlantSetup(instrumentation=BSM1)
    noisy = setup.simulator()
    x0 = steady_state(noisy, DEFAULT_CLOSED_LOOP, influent.data[:STEPS_PER_DAY].mean(axis=0))
    t0 = time.perf_counter()
    ctrl = spec("nmpc", forecast="perfect", state_source="ekf").build(
        ControllerContext.of_run(noisy, influent, plant=setup))
    build = time.perf_counter() - t0
    res = simulate(noisy, ctrl, influent, x0, n_steps=STEPS_PER_DAY * days, step_summary=StepCost(), seed=0)
    dt = res.trace("decision_time_s")
    out[f"EKF, {'JIT-compiled' if ctrl.jit_used else 'interpreted'} NLP"] = {
        **_solve_stats(res, ctrl, build), "decision_median_s": float(np.median(dt)),
        "decision_p95_s": float(np.percentile(dt, 95))}
    return out, workers


def _tree_rss_bytes(root: int) -> tuple[int, int]:
    """(sum, largest) resident memory [bytes] of process ``root`` and all its descendants, from /proc
    (Linux); (0, 0) where /proc cannot be read."""
    rss, parent = {}, {}
    try:
        pids = [int(p) for p in os.listdir("/proc") if p.isdigit()]
    except OSError:
        return 0, 0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
            parent[pid] = int(fields[1])
            rss[pid] = int(fields[21]) * os.sysconf("SC_PAGE_SIZE")
        except (OSError, IndexError, ValueError):  # a process that ended while we read
            continue
    tree, frontier = {root}, [root]
    while frontier:
        p = frontier.pop()
        kids = [c for c, pp in parent.items() if pp == p and c not in tree]
        tree.update(kids)
        frontier += kids
    sizes = [rss.get(p, 0) for p in tree]
    return sum(sizes), max(sizes)


def run_replay(seed: int = 0, arm: str | None = None) -> dict:
    """What replaying the operator's run saves an instructed ITPI arm of the main job (the ``paper``
    preset): the operator arm's run of ``seed`` made first, with its tape, in a temporary store (not
    timed); then the arm (default: the longest instruction) made twice, pinned to one core, once
    replaying that tape over its instruction and once simulating every day: wall and CPU time [s] of
    each, the replayed steps, and whether the two runs' step costs and traces agree to the last bit."""
    import dataclasses
    import tempfile

    from experiments.core.presets import PRESETS
    from experiments.core.runs import execute, tape_of
    from experiments.core.store import Store

    study = PRESETS["paper"]
    if arm is None:
        arm = max(study.arm_names, key=study.instruction_d)
    rs = study.run_settings(arm, seed)
    if rs.replay_from is None:
        raise ValueError(f"--replay: arm {arm!r} has no instruction by the operator, so nothing to replay")
    pin = _pin_one_core()
    out = {"arm": arm, "seed": seed, "days": study.days, "instruction_d": study.instruction_d(arm), "pin": pin}
    results = {}
    with tempfile.TemporaryDirectory(prefix="wwtp_bench_replay_") as tmp:
        store = Store(Path(tmp) / "store")
        execute(rs.replay_from, store)  # the operator's run keeps its tape in the store
        if tape_of(rs.replay_from, store) is None:
            raise RuntimeError(f"--replay: the operator's run of seed {seed} left no tape in {store.root}")
        for label, run in (("replaying", rs), ("simulating", dataclasses.replace(rs, replay_from=None))):
            t0, c0 = time.perf_counter(), time.process_time()
            results[label] = execute(run, store)
            out[label] = {"wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
                          "replayed_steps": int(results[label].meta.get("replayed_steps", 0))}
    a, b = results["replaying"], results["simulating"]
    out["same_numbers"] = bool(all(np.array_equal(a.steps[k], b.steps[k]) for k in b.steps)
                               and all(np.array_equal(a.trace(n), b.trace(n)) for n in rs.traces))
    out["steps"] = int(len(b.t_d) - 1)
    return out


def run_main_job(workers: int | None = None, sample_s: float = 0.5) -> dict:
    """The main job (``python -m experiments.instruction_time``, its defaults) from an empty store in a
    temporary folder: wall time [s], CPU time of the job and its workers [s], and the peak resident
    memory [bytes] of the whole process tree (sampled every ``sample_s`` s) and of its largest process."""
    import resource
    import subprocess
    import sys
    import tempfile

    with tempfile.TemporaryDirectory(prefix="wwtp_bench_main_job_") as tmp:
        cmd = [sys.executable, "-m", "experiments.instruction_time", "--store", os.path.join(tmp, "store"),
               "--out", os.path.join(tmp, "out"), "--no-progress"]
        if workers is not None:
            cmd += ["--workers", str(workers)]
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        peak_sum = peak_one = 0
        while proc.poll() is None:
            total, largest = _tree_rss_bytes(proc.pid)
            peak_sum, peak_one = max(peak_sum, total), max(peak_one, largest)
            time.sleep(sample_s)
        wall = time.perf_counter() - t0
        err = proc.stderr.read()
        if proc.returncode != 0:
            raise RuntimeError(f"the main job failed (exit {proc.returncode}): {err.strip()[-2000:]}")
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)  # the job and the workers it waited for
        pages = sorted(os.listdir(os.path.join(tmp, "out")))
    return {"wall_s": wall, "cpu_s": usage.ru_utime + usage.ru_stime, "peak_tree_rss_bytes": peak_sum,
            "peak_process_rss_bytes": max(peak_one, usage.ru_maxrss * 1024), "command": " ".join(cmd[1:3]),
            "outputs": pages}


def _nmpc_worker_run(decisions: int) -> tuple[float, int]:
    """In a pool worker: the interpreted NMPC over ``decisions`` built-in dry decisions; (median solve
    [s], involuntary context switches of this process)."""
    import resource
    influent = builtin_influent(["dry"] * 2)
    sim = Simulator()
    x0 = steady_state(sim, DEFAULT_CLOSED_LOOP, influent.data[:STEPS_PER_DAY].mean(axis=0))
    ctrl = EconomicNMPC(sim.model, NMPCSettings(forecast="perfect"), forecast=PerfectForecast(influent), jit=False)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_nivcsw
    res = simulate(sim, ctrl, influent, x0, n_steps=decisions, step_summary=StepCost(), oracle=True)
    return float(np.median(res.trace("solve_time_s"))), resource.getrusage(resource.RUSAGE_SELF).ru_nivcsw - before


def _worker_init(cores, one_thread: bool) -> None:
    """A benchmark pool worker: on ``cores`` (the benchmark itself is pinned to one), with OpenBLAS's
    default threads or with the one thread every study run sets (``runs.one_blas_thread``)."""
    if cores and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, cores)
    os.environ.pop("OPENBLAS_NUM_THREADS", None)
    if one_thread:
        one_blas_thread()


def nmpc_workers(cores, decisions: int = 40, workers: int = 2) -> dict:
    """The NMPC in ``workers`` pool processes at once, as a study runs it, with OpenBLAS's default
    threads and with one thread per worker (what every study run sets): median solve [s] per worker
    and involuntary context switches."""
    from concurrent.futures import ProcessPoolExecutor
    out = {}
    for label, one in (("OpenBLAS default threads", False), ("one OpenBLAS thread", True)):
        with ProcessPoolExecutor(max_workers=workers, initializer=_worker_init, initargs=(cores, one)) as pool:
            got = list(pool.map(_nmpc_worker_run, [decisions] * workers))
        out[label] = {"median_s": [g[0] for g in got], "involuntary_switches": [g[1] for g in got]}
    return out


def _solve_stats(res, ctrl, build_s: float) -> dict:
    """The IPOPT solve times [s] of an NMPC run: median, 95th percentile, max; iterations, fallbacks."""
    st = res.trace("solve_time_s")
    return {"build_s": build_s, "median_s": float(np.median(st)), "p95_s": float(np.percentile(st, 95)),
            "max_s": float(np.max(st)), "median_iterations": float(np.median(res.trace("iterations"))),
            "fallbacks": ctrl.n_fallbacks, "decisions": len(st)}


class _Tee(io.StringIO):
    """What the benchmark prints, kept as well: it becomes the documentation's speed table."""

    def __init__(self, stream):
        super().__init__()
        self.stream = stream

    def write(self, text):
        self.stream.write(text)
        return super().write(text)


def write_docs(mode: str, command: str, text: str, out_dir: Path = DATA / "benchmark") -> Path:
    """``<out_dir>/<mode>.md``: this machine's output of ``command``, then ``table.md``, every mode's
    latest output, which the speed page of the documentation shows."""
    from plant.files import atomic_write_text
    part = atomic_write_text(out_dir / f"{mode}.md", f"`{command}` at commit {git_commit()}:\n\n```\n"
                             + text.rstrip() + "\n```\n")
    parts = [(out_dir / f"{m}.md") for m in BENCHMARK_MODES if (out_dir / f"{m}.md").is_file()]
    atomic_write_text(out_dir / "table.md", "\n".join(q.read_text() for q in parts))
    return part


BENCHMARK_MODES = ("plant", "noise", "nmpc", "main_job", "replay")


def main(argv=None):
    tee = _Tee(sys.stdout)
    with contextlib.redirect_stdout(tee):
        mode, command = _main(argv)
    write_docs(mode, command, tee.getvalue())


def _main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m experiments.benchmark", description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--influent", default=None,
                    help="a 14-day BSM1 influent file (e.g. ../shared/data/bsm1/dryinfluent.ascii); "
                         "default: 14 dry days of the built-in influent")
    mode = ap.add_mutually_exclusive_group()  # one benchmark per call: its table is written under its mode
    mode.add_argument("--nmpc", action="store_true", help="benchmark the NMPC solve times instead")
    mode.add_argument("--noise", action="store_true",
                      help="measure the noisy plant's integration and the levers against its slowdown instead")
    mode.add_argument("--main-job", action="store_true",
                      help="time the main job (python -m experiments.instruction_time) from an empty temporary "
                           "store instead: wall time, CPU time and peak memory (as long as the main job itself)")
    ap.add_argument("--workers", type=int, default=None, help="--main-job: worker processes (default: all cores)")
    mode.add_argument("--replay", action="store_true",
                      help="time an instructed ITPI arm of the main job replaying the operator's stored run over its "
                           "instruction against simulating it (three two-year runs, a few minutes)")
    args = ap.parse_args(argv)
    command = " ".join([ap.prog, *(sys.argv[1:] if argv is None else argv)])
    if args.main_job:
        r = run_main_job(args.workers)
        print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; the main job "
              f"({r['command']}, its defaults) from an empty store: {r['wall_s'] / 60:.1f} min wall, "
              f"{r['cpu_s'] / 60:.1f} min CPU; peak memory {r['peak_tree_rss_bytes'] / 2**20:.0f} MB for the "
              f"whole job (all its processes at once), {r['peak_process_rss_bytes'] / 2**20:.0f} MB its largest "
              f"process; wrote {', '.join(r['outputs'])}")
        return "main_job", command
    if args.replay:
        r = run_replay()
        rep, sim = r["replaying"], r["simulating"]
        print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, {r['pin']}; the main "
              f"job's {r['arm']} arm, seed {r['seed']} ({r['days']} d, {r['instruction_d']:g} d of instruction by "
              f"the operator), made twice:")
        for label, t in (("replaying the operator's tape", rep), ("simulating every day", sim)):
            print(f"  {label:30s}: {t['wall_s']:6.1f} s wall, {t['cpu_s']:6.1f} s CPU, {t['replayed_steps']} of "
                  f"{r['steps']} steps replayed")
        saved = sim["wall_s"] - rep["wall_s"]
        print(f"  saved: {saved:.1f} s wall ({100 * saved / sim['wall_s']:.0f} %); "
              f"the two runs' numbers {'agree to the last bit' if r['same_numbers'] else 'DIFFER'}")
        return "replay", command
    if args.noise:
        one_blas_thread()
        pin = _pin_one_core()
        influent = builtin_influent(["dry"] * 2) if args.influent is None else read_influent(args.influent)
        res = noise_levers(influent)
        print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, {pin}; the BSM1 "
              "default closed loop, plant with the BSM1 sensors, 150 intervals of 15 min from the steady state:")
        for label, r in res.items():
            diff = "" if r["max_rel_diff"] is None else f", state {r['max_rel_diff']:.1e} from the plant's own"
            print(f"  {label:36s}: {r['ms']:6.2f} ms and {r['steps']:5.0f} steps per interval{diff}")
        return "noise", command
    if args.nmpc:
        res, workers = run_nmpc()
        print(f"machine: {res.pop('machine')}; NMPC, 24-h horizon, 1-h moves, one built-in dry day")
        for label, r in res.items():
            print(f"{label:17s}: median {r['median_s']:.3f} s, 95th percentile {r['p95_s']:.3f} s, max "
                  f"{r['max_s']:.3f} s per solve ({r['median_iterations']:.0f} IPOPT iterations median, "
                  f"{r['fallbacks']} fallbacks in {r['decisions']} decisions; set-up {r['build_s']:.1f} s)")
            if "setpoint_max_diff_g_m3" in r:
                print(f"{'':17s}  its DO set-points differ from the interpreted NLP's by at most "
                      f"{r['setpoint_max_diff_g_m3']:.1e} g/m3")
            if "decision_median_s" in r:
                print(f"{'':17s}  with the EKF's update (BSM1 sensors and noise): median "
                      f"{r['decision_median_s']:.3f} s, 95th percentile {r['decision_p95_s']:.3f} s per decision")
        if workers:
            print("two pool workers at once (not pinned), the interpreted NLP, 40 decisions each:")
            for label, r in workers.items():
                print(f"  {label:25s}: median {', '.join(f'{m:.3f}' for m in r['median_s'])} s per solve, "
                      f"{', '.join(str(n) for n in r['involuntary_switches'])} involuntary context switches")
        return "nmpc", command
    res = run(args.repeat, args.influent)
    print(f"machine: {res['machine']}; influent: {res['influent']}")
    loops, sensors = res.pop("loops"), res.pop("sensors")
    for label, r in res.items():
        if label in ("machine", "influent"):
            continue
        p = r["profile"]
        rhs_ms = 1e3 * (p["t_wall_daeF"] + p["t_wall_jacF"])
        wall_ms = 1e3 * p["wall_per_interval_s"]
        print(f"{label:13s}: 14-day closed-loop dry run in {r['wall_s']:.2f} s = "
              f"{r['days_per_s']:.1f} simulated days/s (best of {args.repeat})")
        print(f"{'':15s}per 15-min interval: {wall_ms:.2f} ms, {p['nsteps']:.0f} BDF steps, "
              f"{p['nfevals']:.0f} RHS and {p['n_call_jacF']:.0f} Jacobian evaluations "
              f"({rhs_ms:.2f} ms = {100 * rhs_ms / wall_ms:.0f} %); the rest is CVODES' Newton "
              f"iterations and linear solves ({p['nniters']:.0f} per interval) and call overhead")
    print("closed loop around the plant (JIT where available; the same 14 days, best of "
          f"{args.repeat}):")
    for name, r in loops.items():
        print(f"  {name:24s}: {r['wall_s']:.2f} s = {14.0 / r['wall_s']:.1f} simulated days/s, "
              f"{100 * (r['ratio'] - 1):+.0f} % against the bare plant; plant steps {r['plant_s']:.2f} s, "
              f"the loop outside them {100 * r['outside_plant']:.0f} % of that")
    print(f"the bare plant with sensors (JIT where available; the same days, best of {args.repeat}):")
    for name, r in sensors.items():
        print(f"  {name:24s}: {r['wall_s']:.2f} s = {r['days_per_s']:.1f} simulated days/s ({r['n_states']} states)")
    return "plant", command


if __name__ == "__main__":
    main()
