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
import warnings
from pathlib import Path

import numpy as np

from experiments.core.pages import save_figure
from experiments.core.paths import shown
from experiments.core.store import Store, settings_key, to_jsonable
from plant.files import atomic_write, atomic_write_text

from . import analysis
from .figures import make_figures
from .report import write_report
from .settings import DEFAULT_OUT, DEFAULT_SETTINGS, DEFAULT_STORE, DOLoopSettings, add_arguments, settings_from_args

CACHE_FORMAT = 1
REPORT_NAME = "do_loop_analysis.pdf"


def cache_paths(settings: DOLoopSettings, store=DEFAULT_STORE) -> tuple[Path, Path]:
    """The JSON (settings, scalars) and NPZ (curves) files of these settings in ``store``."""
    stem = f"{settings.label}-{settings_key(settings)}"
    return Path(store) / f"{stem}.json", Path(store) / f"{stem}.npz"


def _warn(path: Path, why: str) -> None:
    warnings.warn(f"do_loop_analysis: cached file {path} {why}; the results will be recomputed",
                  RuntimeWarning, stacklevel=3)


def load_cached(settings: DOLoopSettings, store=DEFAULT_STORE) -> tuple[dict, dict] | None:
    """``(summary, curves)`` cached for exactly these settings, or None (a bad file is warned about)."""
    jpath, npath = cache_paths(settings, store)
    if not jpath.exists() and not npath.exists():
        return None
    for path in (jpath, npath):
        if not path.exists():
            _warn(path, "is missing (its other half is there)")
            return None
    key = settings_key(settings)
    try:
        doc = json.loads(jpath.read_text())
        summary, stored_settings, stored_key = doc["summary"], doc["settings"], doc["key"]
    except (OSError, UnicodeDecodeError, ValueError, TypeError, KeyError) as exc:
        _warn(jpath, f"is unreadable ({type(exc).__name__}: {exc})")
        return None
    if stored_key != key or stored_settings != json.loads(json.dumps(to_jsonable(settings))):
        _warn(jpath, "was made with other settings than its name says")
        return None
    try:
        with np.load(npath, allow_pickle=False) as z:
            curves = {k: z[k] for k in z.files}  # reads every array: a truncated file fails here
        npz_key = str(curves.pop("__key__"))
    except Exception as exc:  # zipfile, zlib, OSError, a missing key: all mean "not readable"
        _warn(npath, f"is unreadable ({type(exc).__name__}: {exc})")
        return None
    if npz_key != key:
        _warn(npath, "belongs to other settings than its name says")
        return None
    return summary, curves


def save_cached(settings: DOLoopSettings, summary: dict, curves: dict, store=DEFAULT_STORE) -> tuple[Path, Path]:
    """Write both files atomically (the curves first: the JSON is written only beside complete curves)."""
    jpath, npath = cache_paths(settings, store)
    key = settings_key(settings)
    doc = {"format": CACHE_FORMAT, "key": key, "settings": to_jsonable(settings), "summary": summary}
    text = json.dumps(doc, indent=1, default=_json_default)
    atomic_write(npath, lambda p: np.savez_compressed(p, __key__=np.array(key), **curves))
    atomic_write_text(jpath, text)
    return jpath, npath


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
