"""The BSM2 scoreboard's outputs, from the store only: ``scoreboard.json``, ``table.md`` (the docs page
shows it), the figures and the PDF."""
from __future__ import annotations

import json
from pathlib import Path

from ..core.pages import PdfPages, add_figure_pages, docs_table, git_commit, save_figure, table_page, text_page
from ..core.store import Store
from ..setups.bsm2 import ClosedLoopSettings, load_stored
from .analysis import CONTROL_FIELDS, FIELDS, collect
from .figures import TRACE_DAYS, index_figure, trace_figure, window
from .settings import BSM2ScoreboardSettings

SHORT = {"EQI_kgPU_d": "EQI", "OCI_SP_flow_only": "OCI", "AE_kWh_d": "AE", "PE_kWh_d": "PE", "ME_kWh_d": "ME",
         "HE_kWh_d": "HE", "SP_disposal_flow_kgSS_d": "SP", "EC_kgCOD_d": "EC", "CH4_kg_d": "CH4",
         "S_NH_violation_percent": "S_NH viol.", "N_tot_violation_percent": "N_tot viol.",
         "TSS_violation_percent": "TSS viol.", "SNH95_g_m3": "S_NH p95", "TN95_g_m3": "N_tot p95",
         "TSS95_g_m3": "TSS p95", "effluent_S_NH_g_m3": "S_NH mean", "effluent_N_tot_g_m3": "N_tot mean",
         "DO_IAE_g_m3_d": "DO IAE", "DO_error_max_g_m3": "DO max err.", "KLa4_mean_d": "KLa4 mean",
         "KLa4_step_std_d": "KLa4 step sd", "Q_w_mean_m3_d": "Q_w mean", "DO_setpoint_mean_g_m3": "DO set-point"}
UNITS = {**FIELDS, **CONTROL_FIELDS, "DO_setpoint_mean_g_m3": "g O2/m3"}
INDEX_KEYS = ("EQI_kgPU_d", "OCI_SP_flow_only", "AE_kWh_d", "PE_kWh_d", "ME_kWh_d", "HE_kWh_d",
              "SP_disposal_flow_kgSS_d", "EC_kgCOD_d", "CH4_kg_d")
EFFLUENT_KEYS = ("S_NH_violation_percent", "N_tot_violation_percent", "TSS_violation_percent", "SNH95_g_m3",
                 "TN95_g_m3", "TSS95_g_m3", "effluent_S_NH_g_m3", "effluent_N_tot_g_m3")
CONTROL_KEYS = ("DO_setpoint_mean_g_m3", "DO_IAE_g_m3_d", "DO_error_max_g_m3", "KLa4_mean_d", "KLa4_step_std_d",
                "Q_w_mean_m3_d")


def _cells(data: dict, keys: tuple, with_change: bool) -> tuple[list, list]:
    cols = ["row"] + [f"{SHORT[k]} [{UNITS[k]}]" for k in keys]
    base = data["rows"].get("default", {}).get("values")
    rows = []
    for row in data["rows"].values():
        v = row["values"]
        cells = [row["label"]]
        for k in keys:
            if k not in v:
                cells.append("")
                continue
            text = f"{v[k]:.4g}" if abs(v[k]) < 100 else f"{v[k]:.0f}"
            if with_change and base is not None and row["label"] != data["rows"]["default"]["label"] and base[k]:
                text += f" ({100 * (v[k] / base[k] - 1):+.1f} %)"
            cells.append(text)
        rows.append(cells)
        pub = row.get("published")
        if pub:
            rows.append(["  MATLAB, its sheet"] + [f"{pub[k]:.0f}" if k in pub else "" for k in keys])
    return cols, rows


def plot(settings: BSM2ScoreboardSettings, store: Store, out_dir: Path, command: str = "") -> dict:
    """Write the outputs into ``out_dir`` from the stored runs; returns {name: path(s)}."""
    data = collect(settings, store)
    ddir = Path(out_dir) / "data" / "bsm2_scoreboard"
    ddir.mkdir(parents=True, exist_ok=True)
    js = ddir / "scoreboard.json"
    js.write_text(json.dumps({**data, "command": command, "commit": git_commit()}, indent=1) + "\n")
    sections = [(f"Indices, days {settings.t_start_d:g}-{settings.days:g} (change against the default closed loop)",
                 *_cells(data, INDEX_KEYS, True)),
                ("Effluent", *_cells(data, EFFLUENT_KEYS, False)),
                ("Control", *_cells(data, CONTROL_KEYS, False))]
    notes = [f"{t['target']}: {'met' if t['met'] else 'missed'} ({t['measured']})" for t in data["targets"]]
    outputs = {"json": js, "docs_table": docs_table(out_dir, "bsm2_scoreboard", sections, command, notes)}
    traces = {}
    for name in settings.rows:
        run = settings.run(name)
        if isinstance(run, ClosedLoopSettings):
            traces[data["rows"][name]["label"]] = window(load_stored(run, store), *TRACE_DAYS)
    figs = {"bsm2_scoreboard_indices": index_figure(data)}
    if traces:
        figs["bsm2_scoreboard_traces"] = trace_figure(traces)
    for n, f in figs.items():
        outputs[n] = save_figure(f, Path(out_dir) / "figures", n)
    pdf_path = Path(out_dir) / "bsm2_scoreboard.pdf"
    with PdfPages(pdf_path) as pdf:
        text_page(pdf, "BSM2 scoreboard", [
            ("Set-up", [f"Command: {command}", f"Commit: {git_commit()}",
                        f"{settings.days:g} days of the BSM2 dynamic influent, evaluated over days "
                        f"{settings.t_start_d:g}-{settings.days:g} on 15-min samples (the ring test's protocol), "
                        "ideal sensors (the CL-IDEAL sheet's loop: tank 4's DO at 2 g/m3 by a PI on KLa4, KLa3 = KLa4, "
                        "KLa5 = KLa4 / 2 through the KLa actuators, Q_w by the timer).",
                        "Every closed-loop row starts from the default's steady state (the cascade bumpless); the "
                        "open loop from its own.",
                        f"ABAC: a PI on tank 5's NH4 at {settings.nh4_setpoint_g_m3:g} g N/m3 sets tank 4's DO "
                        f"set-point within [{settings.cascade.pi.u_min:g}, {settings.cascade.pi.u_max:g}] g/m3 "
                        f"(tuned on BSM2: K {settings.cascade.pi.K:.3g}, Ti {settings.cascade.pi.Ti_d * 1440:.1f} "
                        "min); "
                        f"+ FF adds {settings.cascade.ff_gain_g_m3:.3g} g/m3 per unit of relative influent NH4 load "
                        f"above {settings.cascade.ff_reference_load_kg_d:.0f} kg N/d."
                        if settings.cascade is not None else "No ABAC rows.",
                        "OCI counts the sludge as its disposal flow (the definition MATLAB's sheets match)."]),
            ("Targets", notes or ["none for these rows"])])
        for title, cols, rows in sections:
            table_page(pdf, title, cols, rows, fontsize=6.5)
        add_figure_pages(pdf, figs.values())
    outputs["report"] = pdf_path
    return outputs


__all__ = ["plot"]
