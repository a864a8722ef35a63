"""The ablation's command line: builds the ``AblationSettings``, checks everything before any work,
runs what the store lacks, then writes the outputs from the store."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..core.cli import (
    add_plant_options,
    add_store_options,
    command_line,
    parse_arms,
    parse_warmup,
    prepare,
    run_then_report,
    solver_from,
)
from ..core.cli import default_out as study_default_out
from ..core.errors import MissingRunError
from ..core.paths import ITPI_STORE as DEFAULT_STORE
from ..setups.presets import STUDY_SOLVER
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
    solver = solver_from(args, STUDY_SOLVER)
    return AblationSettings(days=args.days, seeds=args.seeds, arms=arms, cells=tuple(cells), **warm,
                            solver=None if solver == STUDY_SOLVER else solver)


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
    add_plant_options(ap, solver_default=STUDY_SOLVER.describe())
    add_store_options(ap, DEFAULT_STORE)
    return ap


def default_out(settings: AblationSettings, store_dir: Path) -> Path:
    """Where the outputs go by default (``experiments.core.cli.default_out``; the main ablation's into
    ``reports/``)."""
    return study_default_out(settings, AblationSettings(), store_dir, DEFAULT_STORE)


def main(argv=None) -> dict:
    ap = parser()
    args = ap.parse_args(argv)
    settings, store, out, executor = prepare(ap, args, build_settings, default_out)
    command = command_line(ap, argv)

    def make():
        wall = run(settings, store, workers=args.workers, progress=not args.no_progress, executor=executor)
        write_timing(Path(out) / "data" / "itpi_ablation" / "timing.json", wall, len(settings.all_runs()), args.workers)

    return run_then_report(ap, run=make, plot=lambda: plot(settings, store, out, command=command.strip()),
                           store=store, plot_only=args.plot_only, missing=(MissingRunError,))
