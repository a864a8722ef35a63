"""The scoreboard's outputs from the store only: ``scoreboard.json`` and ``scoreboard.csv`` (every
number with its unit and the settings hash of each row's run), the PDF (set-up, one table page of
indices and one of effluent violations per weather, EQI against OCI with the Pareto front, the
violation bars) and the Markdown table the docs include (``docs_table``).

The set-up page is generated from the settings that ran (their sensors, noise source, protocol and
departures), never from literals."""
from __future__ import annotations

import csv
import json
from pathlib import Path

from plant.bsm1.parameters import EvaluationParameters
from plant.economics.cost import COST_FORMS

from ..core.pages import PdfPages, add_figure_pages, git_commit, save_figure, sensor_line, table_page, text_page
from ..setups.literature import CROLL_2023_TD3_AE_PE_PERCENT
from .analysis import LIMITED, collect, cost_field, fields, handles_worth, targets
from .figures import energy_violation_figure, pareto_figure, violation_figure
from .settings import DEFAULT_ROW, PROTOCOL_DAYS, PUBLISHED_CASE, ScoreboardSettings

DOCS_FIELDS = (("EQI_kgPU_d", "EQI [kg PU/d]", 0), ("OCI", "OCI [-]", 0), ("AE_kWh_d", "AE [kWh/d]", 0),
               ("violation_S_NH_percent_of_time", "S_NH viol. [% time]", 2),
               ("violation_N_tot_percent_of_time", "N_tot viol. [% time]", 2))


COST_SHORT = {"consistent": "cons.", "authors_fines_div10": "auth./10", "authors_fines_undivided": "auth.x1"}
"""Table headers of the cost forms (the set-up page names each form in full)."""


def data_dir(out_dir: Path) -> Path:
    return Path(out_dir) / "data" / "bsm1_scoreboard"


def _fmt(v, digits: int = 1) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def _pct(v) -> str:
    return "" if v is None else f"{v:+.1f}%"


def write_csv(data: dict, path: Path) -> Path:
    """One line per (weather, row): status, settings key, every field as '<field> [<unit>]'."""
    units = data["fields"]
    cols = ["weather", "row", "label", "status", "settings_key", "message"] + [f"{k} [{u}]" for k, u in units.items()]
    cols += [f"{k} change vs default [%]" for k in units]
    with open(path, "w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(cols)
        for w, node in data["weathers"].items():
            for name, x in node["rows"].items():
                vals = x.get("values", {})
                ch = x.get("change_vs_default_percent", {})
                wr.writerow([w, name, x["label"], x["status"], x["settings_key"], x.get("message", "")]
                            + [repr(vals[k]) if k in vals else "" for k in units]
                            + ["" if ch.get(k) is None else repr(ch[k]) for k in units])
            pub = node.get("published_default")
            if pub:
                wr.writerow([w, "default (published)", "BSM1 default, published", "published", "", ""]
                            + [repr(pub[k]) if k in pub else "" for k in units] + [""] * len(units))
    return path


def docs_table(data_json: Path, out_md: Path | None = None) -> Path:
    """Write the Markdown table of the main numbers per weather (``table.md`` beside ``scoreboard.json``,
    which it reads), for the docs to include."""
    data_json = Path(data_json)
    data = json.loads(data_json.read_text())
    out_md = Path(out_md) if out_md else data_json.with_name("table.md")
    d0, d1 = data["evaluated_days"]
    lines = [f"BSM1 scoreboard, sensors `{data['sensors']}`, days {d0:g}-{d1:g} of each weather file "
             f"(settings {data['settings_key'][:12]}; generated from `scoreboard.json`).", ""]
    head = ["weather", "row"] + [h for _, h, _ in DOCS_FIELDS] + ["cost consistent [EUR/d]"]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    cost = cost_field("consistent")
    for w, node in data["weathers"].items():
        for _name, x in node["rows"].items():
            if x["status"] != "ok":
                lines.append(f"| {w} | {x['label']} | failed: {x['message'][:60]} |" + " |" * len(DOCS_FIELDS))
                continue
            v = x["values"]
            lines.append("| " + " | ".join([w, x["label"] + (" (Pareto)" if x["pareto"] else "")]
                                           + [f"{v[k]:.{d}f}" for k, _, d in DOCS_FIELDS]
                                           + [f"{v[cost]:.0f}" if cost in v else "-"]) + " |")
        pub = node.get("published_default")
        if pub:
            cells = [w, "BSM1 default, published"] + [f"{pub[k]:.{d}f}" for k, _, d in DOCS_FIELDS] + ["-"]
            lines.append("| " + " | ".join(cells) + " |")
    if data.get("handles_worth"):
        lines += ["", "What the other handles are worth: each controller on the DO of tanks 3-5 (the NMPC also on "
                  "Q_a) against itself on the tank-5 DO set-point (change in %; S_NH violation time in points):", "",
                  "| weather | controller | AE | PE | EQI | OCI | S_NH viol. [% time] |",
                  "|---|---|---|---|---|---|---|"]
        for h in data["handles_worth"]:
            v = h["values"]
            cells = [f"{v[k][2]:+.2f} %" for k in ("AE_kWh_d", "PE_kWh_d", "EQI_kgPU_d", "OCI")]
            viol = v["violation_S_NH_percent_of_time"]
            cells.append(f"{viol[0]:.2f} -> {viol[1]:.2f}")
            lines.append("| " + " | ".join([h["weather"], h["labels"][1]] + cells) + " |")
    if data.get("targets"):
        lines += ["", "Targets:", ""] + [f"- {_verdict(t)}: {t['target']}. {t['measured']}." for t in data["targets"]]
    out_md.write_text("\n".join(lines) + "\n")
    return out_md


def handles_lines(data: dict) -> list:
    """The report's lines of ``handles_worth``: per controller and weather the change on every handle."""
    if not data.get("handles_worth"):
        return ["No controller here has both its tank-5 row and its row on every handle (e.g. --rows default,"
                "default_3)."]
    out = []
    for h in data["handles_worth"]:
        v = h["values"]
        out.append(f"{h['weather']}: {h['labels'][1]} against {h['labels'][0]}: " + ", ".join(
            f"{k.split('_')[0]} {v[k][1]:.0f} against {v[k][0]:.0f} ({v[k][2]:+.2f} %)"
            for k in ("AE_kWh_d", "PE_kWh_d", "EQI_kgPU_d", "OCI"))
            + f"; S_NH violation {v['violation_S_NH_percent_of_time'][0]:.2f} -> "
              f"{v['violation_S_NH_percent_of_time'][1]:.2f} % of time.")
    return out


def _verdict(t: dict) -> str:
    return {True: "met", False: "missed", None: "not measured"}[t["met"]]


def target_lines(data: dict) -> list:
    """The targets page: each target, its verdict and what was measured."""
    return [f"{_verdict(t).upper()} -- {t['target']}: {t['measured']}." for t in data["targets"]]


def setup_sections(settings: ScoreboardSettings, data: dict, command: str) -> list:
    inst = settings.instrumentation
    noise = ("none (ideal sensors)" if inst.ideal else "none" if not inst.noisy else
             "the official BSM1 noise file (plant/data/bsm1/sensornoise_bsm1.mat), read from each run's start"
             if inst.noise_source == "official" else
             f"seeded noise, {settings.noise_seeds} realisation(s) (seeds {', '.join(map(str, settings.seeds))}); the "
             "table gives the mean over the seeds (CSV/JSON: also the standard deviation)")
    ev_from = settings.days / 2
    protocol = [
        "Start: the steady state of the BSM1 default closed loop (DO 2 g O2/m3 in tank 5, nitrate 1 g N/m3 in tank 2) "
        "on the official constant influent, the same start for every row.",
        f"Then {settings.days:g} d of the official dry file under the row's controller (one stored run per row and "
        "seed), then each weather file from that run's end state.",
        f"Evaluated over days {ev_from:g}-{settings.days:g} of the weather file (BSM1 2008 criteria, "
        "plant/bsm1/evaluation.py; 15-min samples): EQI, OCI with AE, PE, ME, SP, the violations of every effluent "
        "limit, 95th percentiles.",
        "Operation cost [EUR/d] over the same days in each cost form: " + "; ".join(
            f"{f}: {COST_FORMS[f]}" for f in settings.cost_forms) + ".",
    ]
    first = data["weathers"][settings.weathers[0]]["rows"]
    rows = [f"{r.name}: {r.label} -- {r.controller.describe()}"
            + (" (plant with the ammonium cascade" + ("" if inst.ideal else " and the influent NH4 sensor, class B0")
               + ")" if r.cascade else "")
            + f"; settings hash of its {settings.weathers[0]}-weather run {first[r.name]['settings_key'][:12]}"
            for r in settings.rows]
    c = settings.cascade
    if c is not None:
        rows.append(f"ABAC cascade (tuned by FOPDT + SIMC on the BSM1 sensors without noise): K = {c.pi.K:.4g} "
                    f"g O2 per g N, Ti = {c.pi.Ti_d:.4g} d, Tt = {c.pi.Tt_d:.4g} d, feedforward gain "
                    f"{c.ff_gain_g_m3:.4g} g O2/m3 per unit relative load, reference load "
                    f"{c.ff_reference_load_kg_d:.4g} kg N/d.")
    failed = [f"{x['label']} in {w}: failed at t = {_fmt(x['failed_at_t_d'], 3)} d: {x['message']}"
              for w, node in data["weathers"].items() for x in node["rows"].values() if x["status"] == "failed"]
    case = PUBLISHED_CASE.get(settings.sensors)
    if case is None:
        published_line = "No published case for these sensors: the default row has no published numbers beside it."
    elif settings.days != PROTOCOL_DAYS:
        published_line = "Not printed: the protocol is scaled down; the published numbers are for 14-day runs."
    else:
        published_line = (f"The default row is printed beside the published '{case}' case (experiments/data/"
                          "bsm1_reference.json, MATLAB values of the BSM1 ring test).")
    return [
        ("Command", [command or "python -m experiments.bsm1_scoreboard",
                     f"code at commit {git_commit()}; settings hash {data['settings_key']}"]),
        ("Sensors", [sensor_line(inst, "every controller and loop"), f"Noise: {noise}."]),
        ("Protocol", protocol),
        ("Departures from the published BSM1 protocol", settings.departures() or ["none"]),
        ("Rows", rows),
        ("Published numbers", [published_line]),
        ("Failed runs", failed or ["none"]),
    ]


def _table_rows(settings: ScoreboardSettings, node: dict, keys: list, digits: dict) -> list:
    body = []
    for name, x in node["rows"].items():
        if x["status"] != "ok":
            body.append([x["label"], "failed"] + [""] * (2 * len(keys) - 1))
            continue
        cells = [x["label"] + (" *" if x["pareto"] else "") + (" (ours)" if name == DEFAULT_ROW and
                                                                node.get("published_default") else "")]
        for k in keys:
            cells += [_fmt(x["values"][k], digits.get(k, 1)),
                      "" if name == DEFAULT_ROW else _pct(x.get("change_vs_default_percent", {}).get(k))]
        body.append(cells)
        pub = node.get("published_default")
        if name == DEFAULT_ROW and pub:
            cells = ["BSM1 default (published)"]
            for k in keys:
                cells += [_fmt(pub.get(k), digits.get(k, 1)),
                          "" if pub.get(k) in (None, 0) else f"{100 * (x['values'][k] / pub[k] - 1):+.3f}%"]
            body.append(cells)
    return body


def plot(settings: ScoreboardSettings, store, out_dir: Path, command: str = "") -> dict:
    """Write scoreboard.json/.csv, table.md, the figures and the PDF from the store only; returns
    {name: path(s)}. A run neither stored nor recorded as failed raises ``MissingRunError``."""
    data = collect(settings, store)
    data["targets"] = targets(settings, data, store)
    data["handles_worth"] = handles_worth(data)
    ddir = data_dir(out_dir)
    ddir.mkdir(parents=True, exist_ok=True)
    js = ddir / "scoreboard.json"
    js.write_text(json.dumps(data, indent=1) + "\n")
    outputs = {"json": js, "csv": write_csv(data, ddir / "scoreboard.csv"), "docs_table": docs_table(js)}
    units = fields(settings)
    index_keys = ["EQI_kgPU_d", "OCI", "AE_kWh_d", "PE_kWh_d", "ME_kWh_d", "SP_kgSS_d"] + [
        cost_field(f) for f in settings.cost_forms]
    viol_keys = ([f"violation_{k}_percent_of_time" for k in ("S_NH", "N_tot", "TSS")]
                 + [f"violation_{k}_events" for k in ("S_NH", "N_tot", "TSS")]
                 + ["p95_S_NH_gN_m3", "p95_N_tot_gN_m3", "p95_TSS_gSS_m3"])
    digits = {**{k: 2 for k in viol_keys}, **{f"violation_{k}_events": 0 for k in LIMITED}}
    short = {"EQI_kgPU_d": "EQI\nkg PU/d", "OCI": "OCI\n-", "AE_kWh_d": "AE\nkWh/d", "PE_kWh_d": "PE\nkWh/d",
             "ME_kWh_d": "ME\nkWh/d", "SP_kgSS_d": "SP\nkg SS/d",
             **{cost_field(f): f"{COST_SHORT.get(f, f)}\nEUR/d" for f in settings.cost_forms},
             **{f"violation_{k}_percent_of_time": f"{k} viol.\n% time" for k in LIMITED},
             **{f"violation_{k}_events": f"{k} viol.\nevents" for k in LIMITED},
             "p95_S_NH_gN_m3": "S_NH p95\ng N/m3", "p95_N_tot_gN_m3": "N_tot p95\ng N/m3",
             "p95_TSS_gSS_m3": "TSS p95\ng SS/m3"}
    assert set(index_keys + viol_keys) <= set(units)
    limits = dict(EvaluationParameters().limits_g_m3)
    figs = {"bsm1_scoreboard_pareto": pareto_figure(data), "bsm1_scoreboard_violations": violation_figure(data),
            "bsm1_scoreboard_energy_violations": energy_violation_figure(
                data, DEFAULT_ROW, CROLL_2023_TD3_AE_PE_PERCENT, "Croll et al. 2023, TD3")}
    for n, f in figs.items():
        outputs[n] = save_figure(f, Path(out_dir) / "figures", n)
    pdf_path = Path(out_dir) / "bsm1_scoreboard.pdf"
    with PdfPages(pdf_path) as pdf:
        text_page(pdf, "BSM1 scoreboard: set-up", setup_sections(settings, data, command), fontsize=8.8,
                  width_chars=104)
        text_page(pdf, "BSM1 scoreboard: targets", [
            ("Each target, its verdict and what was measured on the stored runs", target_lines(data)),
            ("What the other handles are worth", handles_lines(data)),
            ("What the indices weigh", ["OCI weighs energy, sludge and the carbon source but no effluent fines; the "
                                        "NMPC minimises the operation cost in EUR of the consistent cost form, fines "
                                        "included, so it may buy effluent quality with energy that OCI counts."])],
                  fontsize=8.8, width_chars=104)
        for w, node in data["weathers"].items():
            for title, keys in ((f"{w} weather: indices and cost (days {settings.days / 2:g}-{settings.days:g})",
                                 index_keys),
                                (f"{w} weather: effluent violations and 95th percentiles", viol_keys)):
                cols = ["row"] + [c for k in keys for c in (short[k], "vs\ndefault")]
                n = len(cols) - 1
                table_page(pdf, title, cols, _table_rows(settings, node, keys, digits), fontsize=6.3,
                           col_widths=[0.16] + [0.84 / n] * n,
                           notes=["* on the Pareto front of EQI against OCI (no other row lower on both). "
                                  "'vs default': change against the BSM1 default row in %; on the published "
                                  "line, ours against published.",
                                  "Operation cost [EUR/d] in the cost forms " + ", ".join(
                                      f"{COST_SHORT.get(f, f)}: {f}" for f in settings.cost_forms) + ".",
                                  f"Limits: S_NH {limits['S_NH']:g} g N/m3, N_tot {limits['N_tot']:g} g N/m3, TSS "
                                  f"{limits['TSS']:g} g SS/m3. Failed rows: see the set-up page."])
        add_figure_pages(pdf, figs.values())
    outputs["report"] = pdf_path
    return outputs


__all__ = ["plot", "docs_table", "write_csv", "setup_sections", "data_dir"]
