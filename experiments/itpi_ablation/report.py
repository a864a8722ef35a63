"""The ablation's outputs from the store: figures (PNG + PDF), the table (CSV) and the PDF report.
Every set-up line is generated from the settings that ran."""
from __future__ import annotations

import json
from pathlib import Path

from controllers.itpi import STATE_LOCATIONS
from plant.economics.cost import COST_FORMS

from ..core.pages import PdfPages, add_figure_pages, docs_table, git_commit, save_figure, table_page, text_page
from ..core.paths import shown
from ..core.store import Store, settings_key
from .analysis import saving_rows, share_rows, verdict
from .figures import figure_savings, figure_shares
from .run import compute_time_s, load_cells
from .settings import PAPER_CELL, WEATHERS, AblationSettings


def plot(settings: AblationSettings, store: Store, out_dir: Path, command: str = "") -> dict:
    """Figures, table and report from the store only; returns {name: path(s)}."""
    out_dir = Path(out_dir)
    cells = load_cells(settings, store)
    n_seeds = len(next(iter(cells.values()))["operator"]["cost_EUR"])
    rows, shares = saving_rows(cells), share_rows(cells)
    table = out_dir / "data" / "itpi_ablation" / "table.csv"
    table.parent.mkdir(parents=True, exist_ok=True)
    table.write_text("cell,arm,n_seeds,saving_percent_mean,saving_percent_sd,saving_kEUR_mean,saving_kEUR_sd,outcome\n"
                     + "".join(f"{r['cell']},{r['arm']},{r['n_seeds']},{r['saving_percent'][0]:.6g},"
                               f"{r['saving_percent'][1]:.6g},{r['saving_kEUR'][0]:.6g},{r['saving_kEUR'][1]:.6g},"
                               f"{r['outcome']}\n" for r in rows))
    figs = {"itpi_ablation_savings": figure_savings(rows, n_seeds), "itpi_ablation_shares": figure_shares(shares)}
    outputs = {"table": table}
    for name, fig in figs.items():
        outputs[name] = save_figure(fig, out_dir / "figures", name)
    timing_path = out_dir / "data" / "itpi_ablation" / "timing.json"
    timing = json.loads(timing_path.read_text()) if timing_path.is_file() else None
    report = out_dir / "itpi_ablation.pdf"
    with PdfPages(report) as pdf:
        text_page(pdf, "ITPI ablation: what decides whether the agent wins",
                  setup_sections(settings, store, n_seeds, command, timing, compute_time_s(settings, store)),
                  fontsize=9.0, width_chars=100)
        add_figure_pages(pdf, figs)
        columns, body = table_rows(rows)
        per_page = 16
        for k in range(0, len(body), per_page):
            table_page(pdf, f"Saving against the operator per cell (mean ± sd over {n_seeds} seed(s))", columns,
                       body[k:k + per_page], col_widths=[0.34, 0.18, 0.16, 0.16, 0.12],
                       notes=["Outcome: beats = cheaper than the operator in every seed, loses = dearer in every "
                              "seed, ties = the seeds disagree.", f"The same data as {shown(table)}."])
        text_page(pdf, "Verdict", [("Which choices decide", verdict(rows, settings.agent_arms)),
                                   ("Cost shares of the operator per cell", [
                                       f"{s['cell']}: energy {100 * s['energy']:.1f} %, sludge {100 * s['sludge']:.1f} "
                                       f"%, fines {100 * s['fines']:.1f} % of {s['operator_total_kEUR']:.1f} kEUR"
                                       for s in shares])], fontsize=9.0, width_chars=100)
    outputs["report"] = report
    columns, body = table_rows(rows)
    outputs["docs table"] = docs_table(out_dir, "itpi_ablation", [(
        f"Saving against the operator per cell (mean ± sd over {n_seeds} seed(s))", columns, body)], command,
        notes=verdict(rows, settings.agent_arms))
    return outputs


def table_rows(rows: list[dict]) -> tuple[list, list]:
    columns = ["cell (weather / cost form / agent state)", "setting", "saving [%]", "saving [kEUR]", "outcome"]
    body = [[r["cell"], r["label"], f"{r['saving_percent'][0]:+.2f} ± {r['saving_percent'][1]:.2f}",
             f"{r['saving_kEUR'][0]:+.2f} ± {r['saving_kEUR'][1]:.2f}", r["outcome"]] for r in rows]
    return columns, body


def setup_sections(settings: AblationSettings, store: Store, n_seeds: int, command: str, timing, compute_s) -> list:
    weathers = {c.weather for c in settings.cells}
    costs = list(dict.fromkeys(c.cost for c in settings.cells))
    states = list(dict.fromkeys(c.state for c in settings.cells))
    example = {w: settings.study(next(c for c in settings.cells if c.weather == w)) for w in weathers}
    time_lines = []
    if timing:
        time_lines.append(f"The last run session took {timing['wall_s'] / 60:.1f} min wall time with "
                          f"{timing['workers'] or 'all'} worker(s) for the runs the store lacked.")
    time_lines.append(f"The {compute_s['runs']} runs' own wall times add up to {compute_s['wall'] / 3600:.2f} h (they "
                      "depend on what else ran on the machine)"
                      + (f"; their CPU time to {compute_s['cpu'] / 3600:.2f} core-hours."
                         if compute_s["cpu"] is not None else "; their CPU time was not recorded."))
    return [
        ("What this is", f"Beyond the ITPI paper: the operator, the constant set-points and the ITPI agent "
         f"(arms {', '.join(settings.arms)}) over {len(settings.cells)} environments, {settings.days} simulated days "
         f"and {n_seeds} seed(s) each, to see which choice of the study's environment decides whether the agent "
         "beats the operator."),
        ("Weather", [f"{w} (as the {WEATHERS[w]} preset): {example[w].scenario(0).describe()}."
                     for w in sorted(weathers)]),
        ("Cost forms", [f"{c}: {COST_FORMS[c]}." for c in costs]),
        ("Agent state", [f"{s}: {STATE_LOCATIONS[s].description}." for s in states]
         + [f"The state variants run only in the paper cell ({'/'.join(PAPER_CELL[:2])}); the baselines do not "
            "depend on the agent's state, so the three state cells share their runs."]),
        ("Cells", [c.name + (" (the paper preset)" if c.is_paper else "") for c in settings.cells]),
        ("Time", time_lines),
        ("Provenance", [f"Built from commit {git_commit()}" + (f"; {command}" if command else "") + ".",
                        f"Every number is computed from the stored runs in {shown(store.root)} (ablation key "
                        f"{settings_key(settings)[:12]}); the paper cell's runs are the main study's runs of the same "
                        "settings."]),
    ]


__all__ = ["plot", "table_rows", "setup_sections"]
