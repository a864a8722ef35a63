"""Run the DO-loop analysis (or reuse its cached results) and draw its figures and report.

The results of one ``DOLoopSettings`` are cached in the store folder as
``do_loop_analysis-<key>.json`` (the settings in plain JSON, the key and the scalar results) and
``do_loop_analysis-<key>.npz`` (the curves), ``<key> = settings_key(settings)``: changing any
setting recomputes, changing it back reuses. A missing, unreadable, truncated or mismatching
file is named in a warning and the results are recomputed. ``report.plot()`` only reads the cache.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from experiments.core.paths import shown
from experiments.core.store import Store

from . import analysis
from .settings import DEFAULT_SETTINGS, DEFAULT_STORE, DOLoopSettings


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


__all__ = ["run", "load_cached", "save_cached", "cache_paths"]
