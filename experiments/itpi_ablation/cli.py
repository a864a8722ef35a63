"""The ablation's command line: builds the ``AblationSettings``, checks everything before any work,
runs what the store lacks, then writes the outputs from the store."""
from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from ..instruction_time.cli import DEFAULT_STORE, parse_arms, parse_warmup
from ..instruction_time.run import MissingRunError
from ..parallel import check_workers
from ..store import Store, StoreError
from ..study_cli import add_store_options, check_writable, executor_from_args, run_then_report
from ..study_cli import default_out as study_default_out
from .report import plot
from .run import run, write_timing
from .settings import ARMS, AblationSettings, Cell, default_cells


def build_settings(args) -> AblationSettings:
    cells = default_cells()
    if args.cells is not None:
        names = {c.name: c for c in cells}
        cells = []
        for name in (n.strip() for n in args.cells.split(",") if n.strip()):
            parts = name.split("/")
            if len(parts) not in (2, 3):
                raise ValueError(f"--cells: {name!r} must be WEATHER/COST[/STATE], e.g. blocks/authors_fines_div10; "
                                 f"the default cells: {', '.join(names)}")
            cells.append(Cell(*parts))
        if not cells:
            raise ValueError(f"--cells {args.cells!r} names no cell; give e.g. blocks/authors_fines_div10 "
                             f"(the default cells: {', '.join(names)})")
    warm = parse_warmup(args.warmup)
    arms = parse_arms(args.settings, ARMS)
    if "operator" not in arms:
        arms = ("operator",) + arms
    return AblationSettings(days=args.days, seeds=args.seeds, arms=arms, cells=tuple(cells), **warm)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m experiments.itpi_ablation",
                                 description="Which choices of the ITPI study's environment decide whether the agent "
                                             "beats the operator: weather x cost form (x agent state in the paper "
                                             "cell), with its PDF report.")
    ap.add_argument("--days", type=int, default=730, help="simulated days per run, counting the warm-up (default 730)")
    ap.add_argument("--seeds", type=int, default=3, help="number of seeds 0..N-1 (default 3)")
    ap.add_argument("--settings", default=None, help=f"comma-separated arms (default {','.join(ARMS)})")
    ap.add_argument("--cells", default=None, metavar="W/C[/S],...",
                    help="a subset of cells, e.g. blocks/consistent,daily/authors_fines_div10/tank5 (default: all)")
    ap.add_argument("--warmup", default=None, metavar="CONSTANT_DAYS,DRY_DAYS",
                    help="the warm-up of the blocks weather (default 84,28)")
    add_store_options(ap, DEFAULT_STORE)
    return ap


def main(argv=None) -> dict:
    ap = parser()
    args = ap.parse_args(argv)
    try:
        settings = build_settings(args)
        check_workers(args.workers)
        store = Store(args.store)
        out = args.out or study_default_out(settings, AblationSettings(), args.store, DEFAULT_STORE)
        check_writable(out)
        executor = None if args.plot_only else executor_from_args(args)  # --dask: connects here, or fails
    except (ValueError, TypeError, StoreError) as exc:
        ap.error(str(exc))
    command = "python -m experiments.itpi_ablation " + " ".join(
        shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))

    def make():
        wall = run(settings, store, workers=args.workers, progress=not args.no_progress, executor=executor)
        write_timing(Path(out) / "data" / "itpi_ablation" / "timing.json", wall, len(settings.all_runs()), args.workers)

    return run_then_report(ap, run=make, plot=lambda: plot(settings, store, out, command=command.strip()),
                           store=store, plot_only=args.plot_only, missing=(MissingRunError,))
