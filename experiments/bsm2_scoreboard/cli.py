"""``python -m experiments.bsm2_scoreboard``: the BSM2 under each control strategy on the ring test's
closed-loop protocol, its table, figures and PDF report.

    python -m experiments.bsm2_scoreboard                      # every row, about 15 min of one core
    python -m experiments.bsm2_scoreboard --rows default --days 30 --store /tmp/s   # a short look

Every option is checked before any work; the cascade of the ABAC rows is tuned on BSM2 first (seconds);
each row's run is stored and reused for exactly its settings; the outputs are written from the store.
"""
from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from ..core.cli import add_store_options, check_writable, run_then_report, split_names
from ..core.paths import REPORTS
from ..core.store import Store, StoreError
from .report import plot
from .run import run
from .settings import ROWS, STORE, BSM2ScoreboardSettings

PROG = "python -m experiments.bsm2_scoreboard"


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=PROG, description="The BSM2 under each control strategy on the ring test's "
                                 "closed-loop protocol (609 days, evaluated over days 245-609).")
    ap.add_argument("--rows", default=",".join(ROWS), help=f"comma-separated, some of {', '.join(ROWS)} (default all)")
    ap.add_argument("--days", type=float, default=609.0,
                    help="simulated days [d] (609: the protocol; fewer, with --eval-from, scale it down)")
    ap.add_argument("--eval-from", type=float, default=245.0, help="start of the evaluation [d] (default 245)")
    default = BSM2ScoreboardSettings.nh4_setpoint_g_m3
    ap.add_argument("--nh4-setpoint", type=float, default=default,
                    help=f"the ABAC rows' tank-5 NH4 set-point [g N/m3] (default {default:g})")
    add_store_options(ap, STORE)
    return ap


def build_settings(args) -> BSM2ScoreboardSettings:
    rows = split_names(args.rows)
    BSM2ScoreboardSettings(rows=tuple(r for r in rows if not r.startswith("abac")) or ("default",),
                           days=args.days, t_start_d=args.eval_from, nh4_setpoint_g_m3=args.nh4_setpoint)
    cascade = None
    if any(r.startswith("abac") for r in rows):
        from .tuning import tune_bsm2_cascade
        cascade = tune_bsm2_cascade()[0]
    return BSM2ScoreboardSettings(rows=rows, days=args.days, t_start_d=args.eval_from,
                                  nh4_setpoint_g_m3=args.nh4_setpoint, cascade=cascade)


def main(argv=None) -> dict:
    ap = parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = ap.parse_args(argv)
    try:
        if args.workers not in (None, 1):
            raise ValueError("--workers: the rows run one after another (each a single integration); give 1 or "
                             "leave it out")
        settings = build_settings(args)
        store = Store(args.store)
        out = args.out or (REPORTS if Path(args.store) == STORE else Path(args.store).parent / "report")
        check_writable(out)
    except (ValueError, StoreError) as exc:
        ap.error(str(exc).splitlines()[0])
    command = f"{PROG} " + shlex.join(a for a in argv if a != "--plot-only")
    return run_then_report(ap, run=lambda: run(settings, store, not args.no_progress),
                           plot=lambda: plot(settings, store, out, command), store=store,
                           plot_only=args.plot_only, missing=(FileNotFoundError,))


__all__ = ["main", "parser", "build_settings"]
