"""The ablation's analysis: pure functions of the loaded cells (no files, no plotting).

Per cell and arm: the saving against the operator over the run [% and kEUR] with its seed spread,
and the operator's cost shares. A setting *beats* the operator in a cell when it is cheaper in every
seed, *loses* when it is dearer in every seed, and *ties* otherwise (the seeds disagree). The
verdict compares the agents' outcomes across each choice (weather, cost form, state) with the other
choices held.
"""
from __future__ import annotations

import numpy as np

from ..setups.itpi import label_of, shares_of
from .settings import PAPER_CELL, Cell

FACTORS = ("weather", "cost", "state")


def saving_rows(cells: dict) -> list[dict]:
    """One row per (cell, arm but the operator): saving against the operator, mean and sd over seeds, in %
    and kEUR; outcome beats / loses / ties."""
    rows = []
    for name, study in cells.items():
        op = study["operator"]["cost_EUR"].sum(axis=-1)
        for arm, d in study.items():
            if arm == "operator":
                continue
            total = d["cost_EUR"].sum(axis=-1)
            pct = 100 * (op - total) / op
            outcome = "beats" if np.all(total < op) else "loses" if np.all(total > op) else "ties"
            rows.append({"cell": name, "arm": arm, "label": label_of(arm), "n_seeds": int(total.size),
                         "saving_percent": (float(pct.mean()), float(pct.std(ddof=1)) if pct.size > 1 else 0.0),
                         "saving_kEUR": (float((op - total).mean() / 1e3),
                                         float((op - total).std(ddof=1) / 1e3) if pct.size > 1 else 0.0),
                         "outcome": outcome})
    return rows


def share_rows(cells: dict) -> list[dict]:
    """The operator's cost and its energy / sludge / fines shares per cell [kEUR, -]."""
    out = []
    for name, study in cells.items():
        d = study["operator"]
        out.append({"cell": name, "operator_total_kEUR": float(d["cost_EUR"].sum(axis=-1).mean() / 1e3),
                    **shares_of(d)})
    return out


def _cell_of(name: str) -> Cell:
    return Cell(*name.split("/"))


def verdict(rows: list[dict], agent_arms: tuple) -> list[str]:
    """Which choices decide whether the agents beat the operator: for each choice, the pairs of cells
    that differ in it alone and where the outcome of an agent changes."""
    outcome = {(r["cell"], r["arm"]): r["outcome"] for r in rows}
    saving = {(r["cell"], r["arm"]): r["saving_percent"][0] for r in rows}
    cells = sorted({r["cell"] for r in rows})
    lines = []
    deciding = []
    for factor in FACTORS:
        flips, pairs = [], 0
        for a in cells:
            for b in cells:
                ca, cb = _cell_of(a), _cell_of(b)
                others = [f for f in FACTORS if f != factor]
                if a >= b or any(getattr(ca, f) != getattr(cb, f) for f in others):
                    continue
                for arm in agent_arms:
                    if (a, arm) not in outcome or (b, arm) not in outcome:
                        continue
                    pairs += 1
                    if outcome[(a, arm)] != outcome[(b, arm)]:
                        flips.append(f"{label_of(arm)}: {getattr(ca, factor)} {outcome[(a, arm)]} "
                                     f"({saving[(a, arm)]:+.2f} %) vs {getattr(cb, factor)} {outcome[(b, arm)]} "
                                     f"({saving[(b, arm)]:+.2f} %) [{'/'.join(getattr(ca, f) for f in others)}]")
        if not pairs:
            continue
        if flips:
            deciding.append(factor)
            lines.append(f"The {factor} decides in {len(flips)} of {pairs} comparisons: " + "; ".join(flips) + ".")
        else:
            lines.append(f"The {factor} changes no outcome ({pairs} comparisons, the other choices held).")
    paper = "/".join(PAPER_CELL)
    in_paper = [f"{label_of(a)} {outcome[(paper, a)]} the operator ({saving[(paper, a)]:+.2f} %)"
                for a in agent_arms if (paper, a) in outcome]
    head = ("Deciding: " + ", ".join(deciding) + "." if deciding else
            "No single choice changes whether the agents beat the operator.")
    tail = [f"In the paper cell ({paper}): " + "; ".join(in_paper) + "."] if in_paper else []
    for base in ("fixed_1.20", "fixed_1.85"):
        if any(arm == base for _, arm in outcome):
            won = [c for c in cells if outcome.get((c, base)) == "beats"]
            agents = {c for c in cells for a in agent_arms if outcome.get((c, a)) == "beats"}
            tail.append(f"A constant {base[6:]} g/m3 beats the operator in {len(won)} of {len(cells)} cells"
                        + (f" ({', '.join(won)})" if won else "")
                        + f"; an agent beats the operator in {len(agents)} {'cell' if len(agents) == 1 else 'cells'}"
                        + (f" ({', '.join(sorted(agents))})" if agents else "") + ".")
    return [head] + lines + tail


__all__ = ["saving_rows", "share_rows", "verdict", "FACTORS"]
