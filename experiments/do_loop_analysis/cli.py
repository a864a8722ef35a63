"""The command line of the DO-loop analysis: every option checked before any work, then the analysis
(or its cached results) and the report from the cache only."""
from __future__ import annotations

import argparse

from experiments.core.cli import check_writable, run_then_report
from experiments.core.store import Store, StoreError

from .report import plot
from .run import run
from .settings import add_arguments, settings_from_args


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(prog="python -m experiments.do_loop_analysis",
                                 description="The tank-5 DO loop analysed with python-control: linear models, FOPDT + "
                                             "SIMC tuning, margins, linear vs nonlinear steps, anti-windup.")
    add_arguments(ap)
    ap.add_argument("--plot-only", action="store_true", help="only redraw from the cached results of these settings")
    args = ap.parse_args(argv)
    try:  # every option checked before any work, each bad one a single line naming it
        settings = settings_from_args(args)
        store = Store(args.store)
        check_writable(args.out)
    except (ValueError, StoreError) as exc:
        ap.error(str(exc).splitlines()[0])
    return run_then_report(ap, run=lambda: run(settings, args.store), plot=lambda: plot(settings, args.out, args.store),
                           store=store, plot_only=args.plot_only, missing=(FileNotFoundError,))


__all__ = ["main"]
