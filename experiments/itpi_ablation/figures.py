"""The ablation's figures, from the loaded analysis rows only."""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from .settings import PAPER_CELL

_MARK = {"fixed_1.20": ("0.45", "s"), "fixed_1.85": ("#8c564b", "D"), "itpi_0d": ("#31688e", "o"),
         "itpi_180d": ("#35b779", "^")}


def _cell_label(name: str) -> str:
    w, c, s = name.split("/")
    cost = {"consistent": "consistent cost", "authors_fines_div10": "authors' cost, fines/10",
            "authors_fines_undivided": "authors' cost, fines x1"}.get(c, c)
    state = {"tank5": "NH4+O2 tank 5", "effluent": "effluent NH4 + O2 t5",
             "authors_wiring": "NO3 tank 2 + O2 t5"}.get(s, s)
    return f"{w} weather | {cost} | {state}" + ("  (paper)" if tuple(name.split("/")) == PAPER_CELL else "")


def figure_savings(rows: list[dict], n_seeds: int):
    """Saving of each setting against the operator per cell [%], mean and seed sd."""
    cells = list(dict.fromkeys(r["cell"] for r in rows))
    arms = list(dict.fromkeys(r["arm"] for r in rows))
    fig, ax = plt.subplots(figsize=(11, 0.62 * len(cells) + 2.0))
    offsets = np.linspace(-0.27, 0.27, len(arms))
    for j, arm in enumerate(arms):
        color, marker = _MARK.get(arm, (plt.cm.tab10(j % 10), "v"))
        ys, xs, es = [], [], []
        for i, c in enumerate(cells):
            r = next((r for r in rows if r["cell"] == c and r["arm"] == arm), None)
            if r is not None:
                ys.append(i + offsets[j])
                xs.append(r["saving_percent"][0])
                es.append(r["saving_percent"][1])
        label = next(r["label"] for r in rows if r["arm"] == arm)
        ax.errorbar(xs, ys, xerr=es, fmt=marker, color=color, ms=6, capsize=3, lw=1.2, label=label)
    for i in range(len(cells) - 1):
        ax.axhline(i + 0.5, color="0.85", lw=0.8)
    ax.axvline(0, color="black", lw=1.2, ls="--", label="operator")
    ax.set_yticks(range(len(cells)), [_cell_label(c) for c in cells], fontsize=8.5)
    ax.invert_yaxis()
    ax.set_xlabel("saving against the operator over the run [%]  (> 0: cheaper than the operator)")
    ax.set_title(f"Which choices decide the headline: saving per cell (mean, bars: sd over {n_seeds} seeds)",
                 fontsize=10)
    ax.grid(axis="x", alpha=0.3)
    ax.legend(fontsize=8.5, ncol=len(arms) + 1, loc="upper center", bbox_to_anchor=(0.5, -0.12 - 0.3 / len(cells)),
              frameon=False)
    fig.tight_layout()
    return fig


def figure_shares(shares: list[dict]):
    """The operator's cost shares (energy, sludge, fines) per cell [%]."""
    fig, ax = plt.subplots(figsize=(11, 0.5 * len(shares) + 1.8))
    left = np.zeros(len(shares))
    for key, color in (("energy", "#1f77b4"), ("sludge", "#8c564b"), ("fines", "#d62728")):
        v = 100 * np.array([s[key] for s in shares])
        ax.barh(range(len(shares)), v, left=left, color=color, label=key)
        for i, (x, w) in enumerate(zip(left, v, strict=True)):
            if w > 6:
                ax.text(x + w / 2, i, f"{w:.0f} %", ha="center", va="center", color="white", fontsize=8)
        left += v
    ax.set_yticks(range(len(shares)), [f"{_cell_label(s['cell'])}: {s['operator_total_kEUR']:.0f} kEUR"
                                       for s in shares], fontsize=8.5)
    ax.invert_yaxis()
    ax.set_xlim(0, 100)
    ax.set_xlabel("share of the operator's total cost [%]")
    ax.set_title("What each cost form charges: the operator's cost shares per cell (mean over seeds)", fontsize=10)
    ax.legend(fontsize=8.5, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.16), frameon=False)
    fig.tight_layout()
    return fig


__all__ = ["figure_savings", "figure_shares"]
