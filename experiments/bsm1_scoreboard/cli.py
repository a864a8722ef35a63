"""The scoreboard's command line: builds the ``ScoreboardSettings``, checks every input before any
work (unknown rows, weathers, sensor sets and cost forms are listed with the valid names), makes
what the store lacks (a failed row fails alone and is listed in the report), then writes the
outputs from the store only.

    python -m experiments.bsm1_scoreboard --help
"""
from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
from pathlib import Path

from controllers.policy_files import read_sidecar
from controllers.registry import ControllerContext, spec
from plant.economics.cost import COST_FORMS

from ..core.cli import (
    ControllerOption,
    SetOption,
    add_plant_options,
    add_store_options,
    default_out,
    named_controllers,
    prepare,
    solver_from,
    split_names,
)
from ..core.paths import shown
from ..setups.presets import STUDY_SOLVER
from .report import plot
from .run import MissingRunError, run
from .settings import DEFAULT_ROWS, ROW_NAMES, SENSOR_CHOICES, STORE, WEATHERS, scoreboard_settings, user_row

PROG = "python -m experiments.bsm1_scoreboard"


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=PROG, description="Every controller on the BSM1 protocol (official files and "
                                 "noise), its scoreboard and the PDF report.")
    ap.add_argument("--rows", default=",".join(DEFAULT_ROWS),
                    help=f"comma-separated rows, some of {', '.join(ROW_NAMES)} (default {','.join(DEFAULT_ROWS)})")
    ap.add_argument("--controller", action=ControllerOption, metavar="[NAME=]IMPORT_PATH",
                    help="add a row: a controller by import path 'package.module:Object' (or a registered name); "
                         "repeatable")
    ap.add_argument("--set", action=SetOption, nargs="+", metavar="KEY=VALUE",
                    help="settings of the preceding --controller")
    ap.add_argument("--policies", type=Path, default=None, metavar="DIR",
                    help="add a row per trained policy file DIR/*.pt (each with its .pt.json sidecar, as "
                         "python -m experiments.rl_training exports them), named by the file")
    ap.add_argument("--weathers", default=",".join(WEATHERS), help=f"some of {','.join(WEATHERS)} (default all)")
    add_plant_options(ap, solver_default=STUDY_SOLVER.describe(), sensors=dict.fromkeys(SENSOR_CHOICES),
                      sensors_default="bsm1_official",
                      sensors_help="default bsm1_official: the BSM1 sensors with the official noise file; ideal: true "
                                   "values; bsm1: seeded noise, see --noise-seeds")
    ap.add_argument("--noise-seeds", type=int, default=1, help="seeded noise realisations (with --sensors bsm1)")
    ap.add_argument("--cost-forms", default=",".join(COST_FORMS), help=f"cost forms reported, some of "
                    f"{','.join(COST_FORMS)} (default all)")
    ap.add_argument("--days", type=float, default=14.0,
                    help="length of the dry and of each weather run [d] (14: the protocol; less scales it down)")
    add_store_options(ap, STORE)
    return ap


def user_rows(args, taken: set) -> tuple:
    rows = tuple(user_row(name, s) for name, s in named_controllers(args, taken))
    return rows + policy_rows(args.policies, taken | {r.name for r in rows})


def policy_rows(folder: Path | None, taken: set) -> tuple:
    """A row per ``folder/*.pt`` (a frozen ``sb3`` policy, named by its file), sorted by name; a folder
    without one, or a name taken, is a ValueError naming it."""
    if folder is None:
        return ()
    files = sorted(Path(folder).glob("*.pt"))
    if not files:
        raise ValueError(f"--policies {folder}: no policy file (*.pt) there")
    rows = []
    for f in files:
        name = f.stem
        if name in taken:
            raise ValueError(f"--policies {f}: the row name {name!r} is taken")
        try:
            row = user_row(name, spec("sb3", path=str(f)))
        except (ValueError, OSError) as exc:
            raise ValueError(f"--policies {f}: {exc}") from None
        rows.append(dataclasses.replace(row, label=policy_label(f)))
    return tuple(rows)


def policy_label(path: Path) -> str:
    """A policy row's label from its sidecar (which the ``sb3`` row has checked): the algorithm, its handles,
    the violation weight it trained with [EUR per g/m3 d] and its seed; the file's name where it says less."""
    try:
        side = read_sidecar(path)
        trained, handles = side.get("trained") or {}, side["interface"]["handles"]
        label = f"{side['algo'].upper()} {_handles_text(handles)}"
        if trained.get("violation_weight_EUR_per_g_m3_d") is not None:
            label += f", w {trained['violation_weight_EUR_per_g_m3_d']:g}"
        return label + (f", seed {trained['seed']:g}" if trained.get("seed") is not None else "")
    except (OSError, ValueError, KeyError, TypeError):
        return path.stem


def _handles_text(handles) -> str:
    """('DO3', 'DO4', 'DO5', 'Q_a') as 'DO 3-5 + Q_a', as the NMPC's rows name them."""
    tanks = [int(h[2:]) for h in handles if h.startswith("DO")]
    parts = []
    if tanks:
        consecutive = len(tanks) > 2 and tanks == list(range(tanks[0], tanks[-1] + 1))
        parts.append("DO " + (f"{tanks[0]}-{tanks[-1]}" if consecutive else ",".join(map(str, tanks))))
    return " + ".join(parts + [h for h in handles if not h.startswith("DO")])


def build_settings(args):
    rows = split_names(args.rows)
    extra = user_rows(args, set(rows))
    settings = scoreboard_settings(rows, extra=extra, weathers=split_names(args.weathers), sensors=args.sensors,
                                   noise_seeds=args.noise_seeds, cost_forms=split_names(args.cost_forms),
                                   days=args.days, solver=solver_from(args, STUDY_SOLVER))
    for r in extra:  # a user's constructor that refuses its settings fails now, not in a worker
        try:
            first = settings.file("dry").influent()
            plant = settings.plant(r)
            r.controller.build(ControllerContext.of_run(plant.simulator(), first, None, plant))
        except Exception as exc:
            raise ValueError(f"--controller {r.controller.name}: building it failed: {type(exc).__name__}: "
                             f"{exc}") from None
    return settings


def main(argv=None) -> dict:
    ap = parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = ap.parse_args(argv)

    def main_out(settings, store_dir):
        main = scoreboard_settings(cascade=settings.cascade, cascade_3=settings.cascade_3)
        return default_out(settings, main, store_dir, STORE)

    settings, store, out, executor = prepare(ap, args, build_settings, main_out)
    command = f"{PROG} " + shlex.join(a for a in argv if a != "--plot-only")
    failures = {}
    if not args.plot_only:
        try:
            failures = run(settings, store, workers=args.workers, progress=not args.no_progress, executor=executor)
        except KeyboardInterrupt:
            sys.exit(f"\ninterrupted: the finished runs are stored in {shown(store.root)}; run the same command "
                     "again to go on")
    try:
        outputs = plot(settings, store, out, command=command.strip())
    except MissingRunError as exc:
        ap.exit(2, f"{PROG}: error: {exc}\n")
    for name, path in outputs.items():
        for p in (path if isinstance(path, list) else [path]):
            print(f"{name}: {shown(p)}")
    if failures:
        lines = "\n".join(f"  - {k}: {v['message']}" for k, v in failures.items())
        sys.exit(f"{PROG}: {len(failures)} run(s) failed (listed in the report; the other rows are complete):\n"
                 f"{lines}\nrun the same command again to retry only those")
    return outputs

