"""The command line of the set-point sweep."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from plant.bsm1.simulator import PlantSetup

from ..core.cli import (
    add_plant_options,
    add_store_options,
    command_line,
    prepare,
    run_then_report,
    solver_from,
    split_names,
)
from ..setups.sweep import WEATHERS, sweep_settings
from .report import plot
from .run import run
from .settings import STORE, default_figures


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m experiments.setpoint_sweep",
                                 description="The set-point check: is 1.20 / 1.85 / 1.50 g/m3 (dry / rain / storm) "
                                             "the cheapest DO set-point?")
    ap.add_argument("--data", default=None, help="folder with the official BSM1 weeks (default: built-in influent)")
    ap.add_argument("--weathers", default=",".join(WEATHERS), help=f"comma-separated (default {','.join(WEATHERS)})")
    add_plant_options(ap, solver_default=PlantSetup().solver.describe())
    add_store_options(ap, STORE)
    return ap


def _settings(args):
    if args.data is not None and not Path(args.data).is_dir():
        raise ValueError(f"--data: {args.data} is not a folder (expected the official BSM1 influent files)")
    plant = PlantSetup(solver=solver_from(args, PlantSetup().solver))
    return sweep_settings(args.data, split_names(args.weathers), plant=plant)


def main(argv=None) -> dict:
    ap = build_parser()
    args = ap.parse_args(argv)
    settings, store, out, executor = prepare(ap, args, _settings, lambda s, store_dir: default_figures(s, store_dir))
    given = sys.argv[1:] if argv is None else list(argv)
    command = command_line(ap, [a for a in given if a != "--plot-only"])
    optimum = {}

    def report():
        outputs = plot(settings, store, out, command)
        optimum.update(outputs.pop("optimum"))
        return outputs

    outputs = run_then_report(
        ap, run=lambda: run(settings, store, workers=args.workers, progress=not args.no_progress, executor=executor),
        plot=report, store=store, plot_only=args.plot_only, missing=(FileNotFoundError,))
    for form, sps in optimum.items():
        print(f"optimum ({form} cost): {sps}")
    return outputs


__all__ = ["main", "build_parser"]
