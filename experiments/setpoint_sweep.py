"""The set-point check: is 1.20 / 1.85 / 1.50 g/m3 (dry / rain / storm) the cheapest DO set-point?

    python -m experiments.setpoint_sweep

For each weather, a constant DO set-point of tank 5 from 0.5 to 3.0 g/m3 on the built-in
influent (7 dry days, then 7 days of that weather, from the steady state at that set-point),
operation cost over days 7-14 in both cost forms. ``run()`` caches
``reports/data/setpoint_sweep.json``; ``plot()`` draws ``reports/figures/setpoint_sweep.png|pdf``.
``optimal_setpoints(form)`` returns the optimum per weather, for ``Operator(optimal_setpoints())``.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "reports" / "data" / "setpoint_sweep.json"
FIG_DIR = ROOT / "reports" / "figures"
SETPOINTS_G_M3 = tuple(np.round(np.arange(0.5, 3.0001, 0.125), 3))
WEATHERS = ("dry", "rain", "storm")
FORMS = ("consistent", "authors")


def sweep_one(sim, weather: str, setpoint: float) -> dict:
    """Cost terms [EUR/d] over days 7-14 for a constant set-point, both cost forms."""
    from controllers.base import FixedOperation
    from plant.builtin_influent import builtin_influent
    from plant.cost import CostParameters, StepCost
    from plant.simulate import simulate
    from plant.steady_state import steady_state
    from plant.system import DEFAULT_CLOSED_LOOP
    op = DEFAULT_CLOSED_LOOP.with_do_setpoint(setpoint)
    inf = builtin_influent(["dry"] * 7 + [weather] * 7)
    x0 = steady_state(sim, op, inf.data[:7 * 96].mean(axis=0))
    meters = {f: StepCost(CostParameters() if f == "consistent" else CostParameters.authors(), record=True)
              for f in FORMS}

    def summary(*a):
        return [m(*a) for m in meters.values()][0]

    simulate(sim, FixedOperation(op), inf, x0, step_summary=summary)
    res = {}
    for f in FORMS:
        c = meters[f].recorded()[7 * 96:].sum(axis=0) / 7.0
        res[f] = dict(zip(("energy_EUR_d", "sludge_EUR_d", "fines_EUR_d", "total_EUR_d"), map(float, c)))
    return res


def run(setpoints=SETPOINTS_G_M3, path: Path = DATA, progress: bool = True) -> dict:
    from plant.simulate import ProgressBar
    from plant.system import Simulator
    sim = Simulator()
    bar = ProgressBar(len(WEATHERS) * len(setpoints), "setpoint_sweep", progress)
    out = {"setpoints_g_m3": list(map(float, setpoints)), "results": {}}
    for w in WEATHERS:
        out["results"][w] = []
        for sp in setpoints:
            out["results"][w].append(sweep_one(sim, w, float(sp)))
            bar.update(sum(len(v) for v in out["results"].values()))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1))
    return out


def load(path: Path = DATA) -> dict:
    if not path.exists():
        raise FileNotFoundError(f"setpoint_sweep: {path} missing; run python -m experiments.setpoint_sweep")
    return json.loads(path.read_text())


def optimal_setpoints(form: str = "consistent", path: Path = DATA) -> dict:
    """{weather: the swept set-point with the lowest total cost [g/m3]}."""
    if form not in FORMS:
        raise ValueError(f"setpoint_sweep: cost form {form!r} unknown; expected one of {FORMS}")
    data = load(path)
    sps = np.array(data["setpoints_g_m3"])
    return {w: float(sps[int(np.argmin([r[form]["total_EUR_d"] for r in data["results"][w]]))]) for w in WEATHERS}


def figure(data: dict):
    import matplotlib.pyplot as plt
    from controllers.operator import PAPER_SETPOINTS_G_M3
    paper = dict(PAPER_SETPOINTS_G_M3)
    sps = np.array(data["setpoints_g_m3"])
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5), sharex=True)
    for j, w in enumerate(WEATHERS):
        for i, f in enumerate(FORMS):
            ax = axes[i, j]
            rows = data["results"][w]
            total = np.array([r[f]["total_EUR_d"] for r in rows])
            ax.plot(sps, total, "k-o", ms=3, label="total")
            for key, c in (("energy_EUR_d", "#1f77b4"), ("fines_EUR_d", "#d62728"), ("sludge_EUR_d", "#8c564b")):
                v = np.array([r[f][key] for r in rows])
                ax.plot(sps, v - v.min() + total.min(), color=c, lw=1, label=f"{key.split('_')[0]} (shifted)")
            k = int(np.argmin(total))
            ax.axvline(sps[k], color="#2ca02c", lw=1.5, label=f"optimum {sps[k]:.3g} g/m3")
            ax.axvline(paper[w], color="black", ls="--", lw=1, label=f"paper {paper[w]:.2f} g/m3")
            ax.set_title(f"{w}, {f} cost form", fontsize=10)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
            if j == 0:
                ax.set_ylabel("cost, days 7-14 [EUR/d]")
            if i == 1:
                ax.set_xlabel("constant DO set-point, tank 5 [g O2/m3]")
    fig.suptitle("Operation cost against a constant DO set-point (built-in influent; terms shifted to the total's minimum)")
    fig.tight_layout()
    return fig


def plot(path: Path = DATA, fig_dir: Path = FIG_DIR) -> list:
    from .report import plt, save_figure
    fig = figure(load(path))
    out = save_figure(fig, fig_dir, "setpoint_sweep")
    plt.close(fig)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plot-only", action="store_true")
    args = ap.parse_args(argv)
    if not args.plot_only:
        run()
    plot()
    for f in FORMS:
        print(f"optimum ({f} cost): {optimal_setpoints(f)}")


if __name__ == "__main__":
    main()
