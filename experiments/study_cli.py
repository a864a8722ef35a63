"""The part every study's command line shares: run what the store lacks (Ctrl-C keeps the finished
runs), then write the outputs from the store and print where they are."""
from __future__ import annotations

import sys

from .paths import shown


def run_then_report(ap, *, run, plot, store, plot_only: bool, missing: tuple) -> dict:
    """``run()`` unless ``plot_only``, then ``plot()``; errors of type ``missing`` (a run the report
    needs is not stored) end the command with that one line. Returns the outputs {name: path(s)}."""
    if not plot_only:
        try:
            run()
        except KeyboardInterrupt:
            sys.exit(f"\ninterrupted: the finished runs are stored in {shown(store.root)}; run the same command "
                     "again to go on")
    try:
        outputs = plot()
    except missing as exc:
        ap.exit(2, f"{ap.prog}: error: {exc}\n")
    for name, path in outputs.items():
        for p in (path if isinstance(path, list) else [path]):
            print(f"{name}: {shown(p)}")
    return outputs


__all__ = ["run_then_report"]
