"""Fit the built-in dry-weather influent model to the official BSM1 dry-weather file.

    python tools/fit_builtin_influent.py plant/data/bsm1/dryinfluent.ascii

writes ``plant/data/builtin_dry_week.json``: for Q and each load (Q * C), its weekly mean, a
factor per day of the week and the Fourier coefficients of its normalised daily cycle. This is
a developer tool: the project itself only reads the JSON (``plant.inputs.builtin_influent``).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from plant.inputs.builtin_influent import DRY_COLUMNS, MODEL_FILE, N_HARMONICS
from plant.inputs.influent import STEPS_PER_DAY, read_influent


def fit_column(t_d: np.ndarray, y: np.ndarray, n_harmonics: int) -> dict:
    day = np.floor(t_d + 1e-9).astype(int) % 7
    mean = float(y.mean())
    day_factor = np.array([y[day == d].mean() for d in range(7)]) / mean
    shape = y / (mean * day_factor[day])
    cols = [np.ones_like(t_d)]
    for h in range(1, n_harmonics + 1):
        cols += [np.cos(2 * np.pi * h * t_d), np.sin(2 * np.pi * h * t_d)]
    coef = np.linalg.lstsq(np.array(cols).T, shape, rcond=None)[0]
    return {"mean": mean, "day_factor": day_factor.round(6).tolist(),
            "cos": coef[1::2].round(6).tolist(), "sin": coef[2::2].round(6).tolist(),
            "offset": float(round(coef[0], 6))}


def main(argv=None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        raise SystemExit("usage: python tools/fit_builtin_influent.py PATH/TO/dryinfluent.ascii")
    dry = read_influent(argv[0])
    week = slice(0, 7 * STEPS_PER_DAY)
    t = dry.t_d[week]
    model = {"source": f"fitted to {Path(argv[0]).name} (days 0-7) by tools/fit_builtin_influent.py",
             "n_harmonics": N_HARMONICS, "columns": {}}
    Q = dry.Q[week]
    model["columns"]["Q"] = fit_column(t, Q, N_HARMONICS)
    for c in DRY_COLUMNS:
        model["columns"][c] = fit_column(t, dry.column(c)[week] * Q, N_HARMONICS)
    MODEL_FILE.write_text(json.dumps(model, indent=1) + "\n")
    print(f"wrote {MODEL_FILE}")


if __name__ == "__main__":
    main()
