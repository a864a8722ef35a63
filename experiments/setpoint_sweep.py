"""The set-point check as a study: is 1.20 / 1.85 / 1.50 g/m3 (dry / rain / storm) the cheapest DO set-point?

    python -m experiments.setpoint_sweep [--data DIR] [--store DIR] [--out DIR] [--workers N] [--plot-only]

The sweep itself (settings, runs, the optimum, its figure) is the floor's ``experiments.core.sweep``,
which the controller comparison shows too; this module is its command line and ``plot()``.
"""
from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from .core.cli import executor_from_args
from .core.pages import plt, save_figure
from .core.parallel import RunsFailed, check_workers
from .core.paths import FIGURES, shown
from .core.store import Store, StoreError
from .core.sweep import (
    FORMS,
    SETPOINTS_G_M3,
    STORE,
    WEATHERS,
    SweepSettings,
    figure,
    form_costs,
    load,
    optimal_setpoints,
    point_costs,
    run,
    sweep_settings,
)


def plot(settings: SweepSettings | None = None, store: Store | None = None, fig_dir: Path = FIGURES,
         command: str = "") -> list:
    """setpoint_sweep.png|pdf in ``fig_dir`` from the store only (default settings: ``SweepSettings()``);
    returns the paths."""
    settings = settings or SweepSettings()
    fig = figure(load(settings, store, command))
    out = save_figure(fig, fig_dir, "setpoint_sweep")
    plt.close(fig)
    return out


def default_figures(settings: SweepSettings, store_dir: Path) -> Path:
    """``reports/figures`` for the default sweep in the default store; otherwise beside the store, so
    that another sweep never overwrites the main figure."""
    if settings == SweepSettings() and Path(store_dir).resolve() == STORE.resolve():
        return FIGURES
    return Path(store_dir).parent / "figures"


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m experiments.setpoint_sweep", description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help="folder with the official BSM1 weeks (default: built-in influent)")
    ap.add_argument("--weathers", default=",".join(WEATHERS), help=f"comma-separated (default {','.join(WEATHERS)})")
    ap.add_argument("--store", type=Path, default=STORE, help=f"where the runs are stored (default {shown(STORE)})")
    ap.add_argument("--out", type=Path, default=None, help="folder of the figure (default reports/figures for the "
                    "default sweep and store, else beside the store)")
    ap.add_argument("--workers", type=int, default=None, help="parallel processes, 1..cores (default: cores)")
    ap.add_argument("--plot-only", action="store_true")
    ap.add_argument("--dask", default=None, metavar="ADDRESS|local",
                    help="run on a Dask cluster (a scheduler's address, or 'local'); results are stored here")
    args = ap.parse_args(argv)
    if args.data is not None and not Path(args.data).is_dir():
        ap.error(f"--data: {args.data} is not a folder (expected the official BSM1 influent files)")
    try:
        check_workers(args.workers)
        settings = sweep_settings(args.data, tuple(w.strip() for w in args.weathers.split(",") if w.strip()))
        store = Store(args.store)
        executor = None if args.plot_only else executor_from_args(args)
    except (ValueError, FileNotFoundError, StoreError) as exc:
        ap.error(str(exc))
    command = "python -m experiments.setpoint_sweep " + shlex.join(
        [a for a in (sys.argv[1:] if argv is None else argv) if a != "--plot-only"])
    if not args.plot_only:
        try:
            run(settings, store, workers=args.workers, executor=executor)
        except RunsFailed as exc:
            sys.exit(f"{ap.prog}: {exc}")
    try:
        data = load(settings, store, command.strip())
    except FileNotFoundError as exc:
        ap.exit(2, f"{ap.prog}: error: {exc}\n")
    fig = figure(data)
    for p in save_figure(fig, args.out or default_figures(settings, args.store), "setpoint_sweep"):
        print(f"figure: {shown(p)}")
    plt.close(fig)
    for f in settings.forms:
        print(f"optimum ({f} cost): {optimal_setpoints(f, data)}")


if __name__ == "__main__":
    main()


__all__ = ["SweepSettings", "sweep_settings", "form_costs", "run", "load", "optimal_setpoints", "figure", "plot",
           "point_costs", "SETPOINTS_G_M3", "WEATHERS", "FORMS", "STORE"]
