"""The validation's figures, from the JSON only."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from experiments.core.pages import docs_table, plt
from plant.inputs.influent import WEATHERS

from .report import validation_tables
from .settings import DATA_JSON, FIGURE


def plot_influent(data: dict, out_path: Path) -> Path:
    ov = data["influent_overlay"]
    t = np.asarray(ov["t_d"])
    fig, axes = plt.subplots(3, 1, figsize=(12, 9), sharex=True)
    for ax, key, ylabel in ((axes[0], "Q", "Q [m3/d]"), (axes[1], "S_NH", "S_NH [g N/m3]"),
                            (axes[2], "X_S", "X_S [g COD/m3]")):
        for w, color in zip(WEATHERS, ("0.5", "tab:blue", "tab:red"), strict=True):
            ax.plot(t, ov[f"official_{w}_{key}"], color=color, lw=0.7,
                    label=f"official {w} file, days 7-14")
        ax.plot(t, ov[f"built_in_{key}"], color="k", lw=1.4, label="built-in: " + ", ".join(ov["built_in_days"]))
        ax.set_ylabel(ylabel)
    axes[0].legend(fontsize=8, loc="upper right")
    axes[0].set_title("Built-in influent (no files) against the official BSM1 influent files")
    axes[2].set_xlabel("time [d] (day 0 = first weekday; days 5-6 weekend)")
    fig.tight_layout()
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_path, dpi=120)
    plt.close(fig)
    return out_path


def leaves(node, path=""):
    """(path, leaf) for every {value, reference, rel_err} leaf below ``node``."""
    if isinstance(node, dict) and "rel_err" in node:
        yield path, node
    elif isinstance(node, dict):
        for k, v in node.items():
            yield from leaves(v, f"{path}.{k}" if path else k)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from leaves(v, f"{path}[{i}]")


def plot(in_path=DATA_JSON, out_path=FIGURE) -> Path:
    """Figure: simulated vs reference EQI/OCI per case, and the closed-loop traces."""
    data = json.loads(Path(in_path).read_text())
    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    cases = [(k, w) for k in ("open_loop_performance", "closed_loop_performance") for w in WEATHERS]
    labels = [f"{'OL' if k.startswith('open') else 'CL'} {w}" for k, w in cases]
    for ax, metric, unit in ((axes[0, 0], "EQI_kgPU_d", "kg PU/d"), (axes[0, 1], "OCI", "-")):
        sim_v = [data[k][w][metric]["value"] for k, w in cases]
        ref_v = [data[k][w][metric]["reference"] for k, w in cases]
        pos = np.arange(len(cases))
        ax.bar(pos - 0.2, ref_v, 0.4, label="BSM1 reference (Matlab)")
        ax.bar(pos + 0.2, sim_v, 0.4, label="wwtp-bench")
        for p, s, r in zip(pos, sim_v, ref_v, strict=True):
            ax.text(p, max(s, r) * 1.01, f"{100 * (s / r - 1):+.2f}%", ha="center", fontsize=8)
        ax.set_xticks(pos, labels)
        ax.set_ylabel(f"{metric.split('_')[0]} [{unit}]")
        ax.set_title(f"{metric.split('_')[0]}: days 7-14, simulated vs reference")
        ax.legend(loc="lower right", fontsize=8)
        ax.set_ylim(0, max(ref_v) * 1.12)
    for w in WEATHERS:
        tr = data["traces"][f"closed_loop_performance.{w}"]
        axes[1, 0].plot(tr["t_d"], tr["S_NH_e"], lw=0.8, label=w)
        axes[1, 1].plot(tr["t_d"], tr["Q_in"], lw=0.8, label=w)
    axes[1, 0].axhline(4.0, color="k", ls="--", lw=0.8, label="limit 4 g N/m3")
    axes[1, 0].set(xlabel="time in weather file [d]", ylabel="effluent S_NH [g N/m3]",
                   title="Closed loop (default PI): effluent ammonium")
    axes[1, 1].set(xlabel="time in weather file [d]", ylabel="influent Q [m3/d]",
                   title="Official influent flow of the three weather files")
    for ax in axes[1]:
        ax.axvspan(7, 14, color="0.9", zorder=0)
        ax.legend(fontsize=8)
    fig.tight_layout()
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_path, dpi=120)
    plt.close(fig)
    plot_influent(data, out_path.with_name("builtin_influent.png"))
    # beside the JSON it reads (reports/data/ for the command's default): a test's plot stays in its folder
    docs_table(Path(in_path).resolve().parent.parent, "bsm1_validation", validation_tables(data),
               "python -m experiments.bsm1_validation",
               notes=[f"Integrator: CVODES, rtol {data['meta']['rtol']:g}, atol {data['meta']['atol']:g}, influent "
                      f"read {data['meta']['interpolation']} between its samples. "
                      f"Protocol: {data['meta']['protocol']}."])
    return out_path


__all__ = ["plot", "plot_influent", "leaves"]
