"""The benchmark's command line: one mode per call, its output kept as the mode's table."""
from __future__ import annotations

import argparse
import contextlib
import os
import platform
import sys

from experiments.core.runs import one_blas_thread
from plant.bsm1.stiffness import RK4_REAL_LIMIT
from plant.inputs.builtin_influent import builtin_influent
from plant.inputs.influent import STEPS_PER_DAY, read_influent
from plant.simulation.solver import FixedStep

from .bsm2 import run_bsm2, run_bsm2_python
from .common import Tee, machine, pin_one_core, write_docs
from .main_job import run_main_job
from .nmpc import run_nmpc
from .noise import env_speed, loop_split, plant_speeds
from .plant import run
from .replay import run_replay
from .rl import run_rl
from .stability import protocol_stiffness


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m experiments.benchmark",
                                 description="Speed benchmark: simulated days per wall-clock second of the 14-day "
                                             "closed-loop dry run, and its other modes.")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--influent", default=None,
                    help="a 14-day BSM1 influent file (e.g. plant/data/bsm1/dryinfluent.ascii); "
                         "default: 14 dry days of the built-in influent")
    mode = ap.add_mutually_exclusive_group()  # one benchmark per call: its table is written under its mode
    mode.add_argument("--nmpc", action="store_true", help="benchmark the NMPC solve times instead")
    mode.add_argument("--noise", action="store_true",
                      help="the noisy plant against the ideal one with each integration method, the closed loop's "
                           "time split into the integrator and the rest, and the Gymnasium environment's speed")
    mode.add_argument("--stability", action="store_true",
                      help="the plant's stiffness over the BSM1 protocol's runs and where RK4's steps leave its "
                           "stability region (a few minutes)")
    mode.add_argument("--main-job", action="store_true",
                      help="time the main job (python -m experiments.instruction_time) from an empty temporary "
                           "store instead: wall time, CPU time and peak memory (as long as the main job itself)")
    ap.add_argument("--workers", type=int, default=None, help="--main-job: worker processes (default: all cores)")
    mode.add_argument("--rl", action="store_true",
                      help="the Gymnasium environment's steps/s alone and a training's per algorithm (tuned settings) "
                           "on one and on two environment processes (a few minutes)")
    mode.add_argument("--bsm2", action="store_true",
                      help="time the BSM2 over its 609-day dynamic influent from the steady state, on one core from "
                           "an empty store (minutes; --bsm2-days for fewer), and bsm2-python's closed loop over the "
                           "same days where it is installed (pip install bsm2-python; hours for 609 d)")
    ap.add_argument("--bsm2-days", type=float, default=609.0, help="--bsm2: simulated days [d] (default 609)")
    ap.add_argument("--bsm2-loop", default="closed", choices=("open", "closed"),
                    help="--bsm2: the ring test's open loop or its CL-IDEAL closed loop (default closed)")
    ap.add_argument("--bsm2-python", action="store_true", help="--bsm2: also time bsm2-python's closed loop")
    mode.add_argument("--replay", action="store_true",
                      help="time an instructed ITPI arm of the main job replaying the operator's stored run over its "
                           "instruction against simulating it (three two-year runs, a few minutes)")
    return ap


def mode_of(args) -> str:
    """The mode the options ask for (``common.BENCHMARK_MODES``)."""
    for mode in ("main_job", "replay", "noise", "nmpc", "stability", "rl", "bsm2"):
        if getattr(args, mode):
            return mode
    return "plant"


def report_main_job(args) -> None:
    """The main job from an empty store: wall, CPU, memory."""
    r = run_main_job(args.workers)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; the main job "
          f"({r['command']}, its defaults) from an empty store: {r['wall_s'] / 60:.1f} min wall, "
          f"{r['cpu_s'] / 60:.1f} min CPU; peak memory {r['peak_tree_rss_bytes'] / 2**20:.0f} MB for the "
          f"whole job (all its processes at once), {r['peak_process_rss_bytes'] / 2**20:.0f} MB its largest "
          f"process; wrote {', '.join(r['outputs'])}")


def report_replay(args) -> None:
    """An instructed arm replaying the operator's tape against simulating it."""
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


def report_noise(args) -> None:
    """The noisy plant against the ideal one per integration method, the closed loop's split, the
    environment's speed."""
    one_blas_thread()
    pin = pin_one_core()
    influent = builtin_influent(["dry"] * 14) if args.influent is None else read_influent(args.influent)
    days = len(influent) / STEPS_PER_DAY
    print(f"machine: {machine()}, {pin}; the bare plant (BSM1 default PI loops, fixed operation) over {days:g} "
          f"days of {influent.source}, best of {args.repeat}:")
    for method, cases in plant_speeds(influent, args.repeat).items():
        for name, r in cases.items():
            if name != "noisy_over_ideal":
                print(f"  {method:9s} {name:24s}: {r['days_per_s']:6.1f} simulated days/s, "
                      f"{r['ms_per_interval']:.3f} ms per 15-min interval")
        print(f"  {method:9s} the noisy plant at {100 * cases['noisy_over_ideal']:.0f} % of the ideal plant's speed")
    print(f"the ITPI agent learning with the step cost on the authors' plant (the main job's), the same days, best of "
          f"{args.repeat}:")
    for method, r in loop_split(influent, args.repeat).items():
        print(f"  {method:9s}: {r['ms_per_interval']:.3f} ms per interval = integrator {r['integrator_ms']:.3f} + the "
              f"rest of the loop {r['rest_ms']:.3f}")
    env = env_speed(repeat=args.repeat)
    print(f"the Gymnasium environment of the paper preset ({env['method']}), random actions: "
          f"{env['steps_per_s']:.0f} steps/s")


def report_stability(args) -> None:
    """How stiff the plant is over the protocol's runs and where RK4 leaves its stability region."""
    pin = pin_one_core()
    res = protocol_stiffness()
    print(f"machine: {machine()}, {pin}; the BSM1 protocol's weather runs (RK4 x 90), every 2 h: the largest "
          f"|lambda dt| of a decaying mode per 15-min interval, and RK4's largest |R(h lambda)| for each step "
          f"count (<= 1: stable; its real-axis limit is |lambda dt| / steps = {RK4_REAL_LIMIT}):")
    worst = max(r["max_abs_lambda_dt"] for r in res.values())
    for (plant, loop, w), r in res.items():
        growth = ", ".join(f"{n}: {g:.3f}" for n, g in r["max_rk4_growth"].items())
        print(f"  {plant:22s} {loop:11s} {w:5s}: |lambda dt| {r['max_abs_lambda_dt']:6.1f}; |R| by steps {growth}")
    default = FixedStep().steps_per_interval
    print(f"the least stable step count is {worst / RK4_REAL_LIMIT:.1f}; the default {default} steps keep "
          f"h |lambda| at {100 * worst / default / RK4_REAL_LIMIT:.0f} % of RK4's limit")


def report_nmpc(args) -> None:
    """The NMPC's solve and decision times."""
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


def report_plant(args) -> None:
    """The plant's speed, where its time goes, the loop around it and the sensors' cost."""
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


def report_rl(args) -> None:
    """The environment's and the trainings' env-steps per second."""
    r = run_rl(args.repeat)
    print(f"machine: {machine()}; the Gymnasium environment of the paper preset ({r['env']['method']}), random "
          f"actions: {r['env']['steps_per_s']:.0f} env-steps/s on one core")
    print("a training (tuned settings, 14 simulated days per environment, gradient steps from the first decision, "
          "episode starts included), env-steps per second of all environments together:")
    for algo, by in r["training"].items():
        rates = ", ".join(f"{n} environment{'s' if n != '1' else ''}: {v['steps_per_s']:.0f}" for n, v in by.items())
        print(f"  {algo.upper():4s} {rates}")


def report_bsm2(args) -> None:
    """The BSM2's wall and CPU time on one core (and bsm2-python's closed loop's, with --bsm2-python)."""
    pinned = pin_one_core()
    r = run_bsm2(args.bsm2_days, args.bsm2_loop)
    what = "open loop" if args.bsm2_loop == "open" else "closed loop of the CL-IDEAL sheet"
    print(f"machine: {machine()}, {pinned}; the BSM2 {what} (IDAS, one call per simulated day) over "
          f"{r['days']:g} d of the dynamic influent from its steady state on the constant one: "
          f"{r['wall_s'] / 60:.1f} min wall, {r['cpu_s'] / 60:.1f} min CPU, {r['days_per_s']:.2f} simulated days/s")
    if args.bsm2_python:
        other = run_bsm2_python(args.bsm2_days)
        if other is None:
            print("bsm2-python is not installed (pip install bsm2-python): not timed")
        else:
            print(f"bsm2-python's closed loop (BSM2CL, no noise, its numba compilation included) over the same "
                  f"{other['days']:g} d: {other['wall_s'] / 60:.1f} min wall, {other['cpu_s'] / 60:.1f} min CPU, "
                  f"{other['days_per_s']:.3f} simulated days/s ({other['wall_s'] / r['wall_s']:.0f} times ours)")


REPORTS = {"main_job": report_main_job, "bsm2": report_bsm2, "rl": report_rl, "replay": report_replay,
           "noise": report_noise,
           "nmpc": report_nmpc, "plant": report_plant, "stability": report_stability}
"""Each mode's runner, which prints its table."""


def main(argv=None) -> None:
    """Run the mode the options ask for, print its table and keep it for the documentation."""
    ap = build_parser()
    args = ap.parse_args(argv)
    mode = mode_of(args)
    command = " ".join([ap.prog, *(sys.argv[1:] if argv is None else argv)])
    tee = Tee(sys.stdout)
    with contextlib.redirect_stdout(tee):
        REPORTS[mode](args)
    write_docs(mode, command, tee.getvalue())


__all__ = ["main", "build_parser", "mode_of", "REPORTS"]
