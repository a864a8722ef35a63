"""Run the DO-loop analysis (or reuse its cached results) and draw its figures and report.

The results of one ``DOLoopSettings`` are cached in the store folder as
``do_loop_analysis-<key>.json`` (the settings in plain JSON, the key and the scalar results) and
``do_loop_analysis-<key>.npz`` (the curves), ``<key> = settings_key(settings)``: changing any
setting recomputes, changing it back reuses. A missing, unreadable, truncated or mismatching
file is named in a warning and the results are recomputed. ``plot()`` only reads the cache.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from experiments.core.pages import save_figure
from experiments.core.paths import shown
from experiments.core.store import Store

from . import analysis
from .figures import make_figures
from .report import write_report
from .settings import DEFAULT_OUT, DEFAULT_SETTINGS, DEFAULT_STORE, DOLoopSettings, add_arguments, settings_from_args

REPORT_NAME = "do_loop_analysis.pdf"


def cache_paths(settings: DOLoopSettings, store=DEFAULT_STORE) -> tuple[Path, Path]:
    """The JSON (settings, scalars) and NPZ (curves) files of these settings in ``store``."""
    return Store(store, check=False).artifact_paths(settings)


def load_cached(settings: DOLoopSettings, store=DEFAULT_STORE) -> tuple[dict, dict] | None:
    """``(summary, curves)`` stored for exactly these settings, or None (a bad file is warned about)."""
    return Store(store, check=False).load_artifact(settings)


def save_cached(settings: DOLoopSettings, summary: dict, curves: dict, store=DEFAULT_STORE) -> tuple[Path, Path]:
    """Store both (``Store.save_artifact``: the curves first, then the JSON beside them)."""
    Store(store).save_artifact(settings, summary, curves)
    return cache_paths(settings, store)


def _json_default(v):
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")


def run(settings: DOLoopSettings = DEFAULT_SETTINGS, store=DEFAULT_STORE, *, recompute: bool = False) -> dict:
    """The scalar results of ``settings``: from the cache, or computed now and cached."""
    Store(store)  # the folder must be writable (StoreError names it otherwise)
    cached = None if recompute else load_cached(settings, store)
    if cached is not None:
        print(f"do_loop_analysis: reusing {shown(cache_paths(settings, store)[0])}")
        return cached[0]
    summary, curves = analysis.compute(settings)
    jpath, _ = save_cached(settings, summary, curves, store)
    print(f"do_loop_analysis: computed and cached in {shown(jpath)}")
    return json.loads(json.dumps(summary, default=_json_default))  # as a reader of the cache sees it


def plot(settings: DOLoopSettings = DEFAULT_SETTINGS, out=DEFAULT_OUT, store=DEFAULT_STORE) -> dict:
    """Figures (``<out>/figures/``) and the report (``<out>/do_loop_analysis.pdf``) from the cache only."""
    cached = load_cached(settings, store)
    if cached is None:
        raise FileNotFoundError(f"do_loop_analysis: no cached results for these settings "
                                f"({shown(cache_paths(settings, store)[0])}); run python -m "
                                "experiments.do_loop_analysis with the same options first")
    summary, curves = cached
    out = Path(out)
    figs = make_figures(settings, summary, curves)
    outputs = {name: save_figure(f, out / "figures", name) for name, f in figs.items()}
    outputs["report"] = write_report(settings, summary, figs, out / REPORT_NAME)
    return outputs


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(prog="python -m experiments.do_loop_analysis",
                                 description="The tank-5 DO loop analysed with python-control: linear models, FOPDT + "
                                             "SIMC tuning, margins, linear vs nonlinear steps, anti-windup.")
    add_arguments(ap)
    ap.add_argument("--plot-only", action="store_true", help="only redraw from the cached results of these settings")
    args = ap.parse_args(argv)
    try:  # every option checked before any work, each bad one a single line naming it
        settings = settings_from_args(args)
    except ValueError as exc:
        ap.error(str(exc))
    if not args.plot_only:
        run(settings, args.store)
    outputs = plot(settings, args.out, args.store)
    for name, path in outputs.items():
        for p in (path if isinstance(path, list) else [path]):
            print(f"{name}: {shown(p)}")
    return outputs


__all__ = ["run", "plot", "main", "load_cached", "save_cached", "cache_paths", "REPORT_NAME"]
