"""The tariff study: the comparison run under several tariffs, and one table of what each controller
pays under each.

    python -m experiments.controller_comparison.tariffs --tariffs flat,tou,day_ahead --scenarios dry --days 7 \\
        --controllers fixed_2.0,operator,itpi,itpi_hour,price_rule,nmpc_perfect --no-sweep

Choices made here:
- it is a variant of the controller comparison, not a study of its own: the comparison already holds
  every controller a tariff study needs (fixed set-points, the operator, the trained ITPI agents, the
  price rule, the NMPC) and its windows, store and report; each tariff is one comparison (its own
  report beside the store, as ``--tariff NAME`` writes it), and the runs a tariff does not change are
  the same store entries;
- every option but ``--tariffs`` is the comparison's, applied to every tariff alike;
- the table (``reports/data/tariffs/table.md`` and ``.json``; beside another store in its ``tariffs``
  folder) gives per tariff and controller the bill
  (the energy cost) and the total operation cost [EUR/d], the energy used [kWh/d], the mean price paid
  [EUR/kWh] (bill / energy) beside the window's time-mean price [EUR/kWh] (what a controller that
  shifts nothing pays), EQI [kg PU/d] and the S_NH and N_tot violation times [%], from each tariff's
  stored comparison table; the verdict compares each NMPC with the price rule: a lower mean price
  paid, and no more violation time;
- what the price information is worth (``price_information``) is measured against the same NMPC
  planning with one flat price, the tariff's time-mean over the run (``nmpc_perfect_flatplan``,
  ``nmpc_multi_flatplan``), both evaluated on the tariff: the EUR/d it saves, beside both violation
  times. A controller whose energy follows the load pays above the time-mean price whenever the load
  peaks in dear hours, so the time-mean price is no baseline for what it does with the prices; the
  table's target (``PRICE_TARGET``) asks the NMPC with the prices to cost less than without them, at no
  more violation time, in every window of every tariff that varies in time.
"""
from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

from plant.economics.tariff import mean_price

from ..core.cli import prepare, run_then_report, split_names
from ..core.pages import docs_table
from ..core.paths import REPORTS
from ..core.store import Store
from ..setups.tariffs import TARIFFS
from . import cli as comparison_cli
from .report import plot
from .run import MissingRunError, run
from .settings import FLAT_PLAN_KEYS, STORE, default_out

PROG = "python -m experiments.controller_comparison.tariffs"
STUDY = "tariffs"
COLUMNS = ("tariff", "window", "controller", "bill [EUR/d]", "total cost [EUR/d]", "energy [kWh/d]",
           "mean price paid [EUR/kWh]", "time-mean price [EUR/kWh]", "EQI [kg PU/d]", "S_NH violation [%]",
           "N_tot violation [%]")
PRICE_TARGET = ("each NMPC planning with the tariff costs less than the same NMPC planning with a flat price (the "
                "tariff's time-mean), both evaluated on the tariff, at no more violation time (S_NH and N_tot), in "
                "every window of every tariff that varies in time")
PRICE_COLUMNS = ("tariff", "window", "NMPC", "cost with prices [EUR/d]", "cost, flat plan [EUR/d]",
                 "price information worth [EUR/d]", "mean price paid / flat plan [EUR/kWh]",
                 "S_NH violation / flat plan [%]", "N_tot violation / flat plan [%]")


def parser() -> argparse.ArgumentParser:
    ap = comparison_cli.parser()
    ap.prog = PROG
    ap.description = ("The controller comparison under several tariffs, and one table of the bill, the energy, the "
                      "mean price paid, EQI and the violation times of every controller under each.")
    ap.add_argument("--tariffs", default=",".join(TARIFFS), metavar="NAMES",
                    help=f"comma-separated tariffs, from {', '.join(TARIFFS)} (default all)")
    return ap


def time_mean_prices(studies: dict) -> dict:
    """{(tariff, scenario): the time-mean price [EUR/kWh] of the tariff over the scenario's evaluated
    window} of {tariff: ComparisonSettings}."""
    out = {}
    for name, settings in studies.items():
        tariff = settings.cost.energy_tariff
        for key, sw in settings.scenarios:
            out[(name, key)] = mean_price(tariff, sw.t0_d, sw.t1_d)
    return out


def tariff_rows(tables: dict, time_means: dict | None = None) -> list[dict]:
    """One row per tariff, window and controller from {tariff: the comparison's table rows}: the bill and
    total cost [EUR/d], the energy used [kWh/d] (bill / mean price), the mean price paid [EUR/kWh] and
    the window's time-mean price (``time_means``, None where not given), EQI [kg PU/d] and the violation
    times [%]."""
    out = []
    for name, rows in tables.items():
        for r in rows:
            price = r["mean_price_paid_EUR_kWh"]
            out.append({"tariff": name, "scenario": r["scenario"], "scenario_title": r["scenario_title"],
                        "controller": r["controller"], "label": r["label"], "days": r["days"],
                        "bill_EUR_d": r["energy_EUR_d"], "cost_EUR_d": r["cost_EUR_d"],
                        "energy_kWh_d": r["energy_EUR_d"] / price, "mean_price_paid_EUR_kWh": price,
                        "time_mean_price_EUR_kWh": (time_means or {}).get((name, r["scenario"])),
                        "EQI_kgPU_d": r["EQI_kgPU_d"], "S_NH_violation_percent": r["S_NH_violation_percent"],
                        "N_tot_violation_percent": r["N_tot_violation_percent"]})
    return out


def verdicts(rows: list[dict]) -> list[str]:
    """Per time-varying tariff and window, whether each NMPC pays a lower mean price than the price rule
    without more violation time (S_NH and N_tot), with the numbers; nothing where either is missing, nor
    under the flat tariff (one price: every controller pays it)."""
    out = []
    keyed = {(r["tariff"], r["scenario"], r["controller"]): r for r in rows}
    for (tariff, scenario, key), r in keyed.items():
        rule = keyed.get((tariff, scenario, "price_rule"))
        if not key.startswith("nmpc") or rule is None or tariff == "flat":
            continue
        cheaper = r["mean_price_paid_EUR_kWh"] < rule["mean_price_paid_EUR_kWh"]
        worse = [v for v in ("S_NH", "N_tot") if r[f"{v}_violation_percent"] > rule[f"{v}_violation_percent"]]
        mean = r.get("time_mean_price_EUR_kWh")
        out.append(
            f"{tariff}, {r['scenario_title']}: {r['label']} pays {r['mean_price_paid_EUR_kWh']:.4f} EUR/kWh against "
            f"the price rule's {rule['mean_price_paid_EUR_kWh']:.4f}"
            + (f" (the window's time-mean price {mean:.4f})" if mean is not None else "")
            + f", so {'a lower' if cheaper else 'not a lower'} mean price; its total cost is {r['cost_EUR_d']:.0f} "
            f"against {rule['cost_EUR_d']:.0f} EUR/d; violation time S_NH {r['S_NH_violation_percent']:.1f} "
            f"against {rule['S_NH_violation_percent']:.1f} %, N_tot "
            f"{r['N_tot_violation_percent']:.1f} against {rule['N_tot_violation_percent']:.1f} % "
            f"({'more in ' + ' and '.join(worse) if worse else 'no more'}).")
    return out


def price_information(rows: list[dict]) -> list[dict]:
    """Per time-varying tariff, window and NMPC: the NMPC planning with the tariff against the same NMPC
    planning with a flat price (``FLAT_PLAN_KEYS``), both evaluated on the tariff: their costs [EUR/d], what
    the price information is worth (the flat plan's cost less the tariff plan's), their mean prices paid and
    their violation times."""
    keyed = {(r["tariff"], r["scenario"], r["controller"]): r for r in rows}
    out = []
    for (tariff, scenario, key), flat in keyed.items():
        base = FLAT_PLAN_KEYS.get(key)
        priced = keyed.get((tariff, scenario, base))
        if base is None or priced is None or tariff == "flat":
            continue
        out.append({"tariff": tariff, "scenario": scenario, "scenario_title": priced["scenario_title"],
                    "controller": base, "label": priced["label"], "cost_EUR_d": priced["cost_EUR_d"],
                    "flat_plan_cost_EUR_d": flat["cost_EUR_d"],
                    "worth_EUR_d": flat["cost_EUR_d"] - priced["cost_EUR_d"],
                    "mean_price_paid_EUR_kWh": priced["mean_price_paid_EUR_kWh"],
                    "flat_plan_mean_price_paid_EUR_kWh": flat["mean_price_paid_EUR_kWh"],
                    **{f"{v}_violation_percent": priced[f"{v}_violation_percent"] for v in ("S_NH", "N_tot")},
                    **{f"flat_plan_{v}_violation_percent": flat[f"{v}_violation_percent"] for v in ("S_NH", "N_tot")}})
    return out


def price_target(info: list[dict]) -> dict | None:
    """``PRICE_TARGET`` on ``price_information``'s rows: {target, met, measured}; None without such rows."""
    if not info:
        return None
    cases = []
    for r in info:
        no_more = all(r[f"{v}_violation_percent"] <= r[f"flat_plan_{v}_violation_percent"] for v in ("S_NH", "N_tot"))
        ok = r["worth_EUR_d"] > 0 and no_more
        cases.append((ok, f"{r['tariff']}, {r['scenario_title']}, {r['label']}: {r['worth_EUR_d']:+.1f} EUR/d "
                          f"({r['cost_EUR_d']:.0f} against {r['flat_plan_cost_EUR_d']:.0f}), violation time S_NH "
                          f"{r['S_NH_violation_percent']:.1f} / N_tot {r['N_tot_violation_percent']:.1f} against "
                          f"{r['flat_plan_S_NH_violation_percent']:.1f} / "
                          f"{r['flat_plan_N_tot_violation_percent']:.1f} % ({'met' if ok else 'missed'})"))
    return {"target": PRICE_TARGET, "met": all(ok for ok, _ in cases),
            "measured": "; ".join(text for _, text in cases)}


def price_cells(info: list[dict]) -> list[list[str]]:
    return [[r["tariff"], r["scenario_title"], r["label"], f"{r['cost_EUR_d']:.0f}", f"{r['flat_plan_cost_EUR_d']:.0f}",
             f"{r['worth_EUR_d']:+.1f}",
             f"{r['mean_price_paid_EUR_kWh']:.4f} / {r['flat_plan_mean_price_paid_EUR_kWh']:.4f}",
             f"{r['S_NH_violation_percent']:.1f} / {r['flat_plan_S_NH_violation_percent']:.1f}",
             f"{r['N_tot_violation_percent']:.1f} / {r['flat_plan_N_tot_violation_percent']:.1f}"] for r in info]


def table_cells(rows: list[dict]) -> list[list[str]]:
    def price(v):
        return "-" if v is None else f"{v:.4f}"
    return [[r["tariff"], r["scenario_title"], r["label"], f"{r['bill_EUR_d']:.0f}",
             f"{r['cost_EUR_d']:.0f}", f"{r['energy_kWh_d']:.0f}", f"{r['mean_price_paid_EUR_kWh']:.4f}",
             price(r.get("time_mean_price_EUR_kWh")), f"{r['EQI_kgPU_d']:.0f}", f"{r['S_NH_violation_percent']:.1f}",
             f"{r['N_tot_violation_percent']:.1f}"]
            for r in rows]


def write_table(out_dir: Path, tables: dict, command: str, compute_s: dict, time_means: dict | None = None) -> dict:
    """The tariff table (``<out_dir>/data/tariffs/table.md`` and ``table.json``) with the verdicts, the
    target of the NMPC on every handle and each tariff's CPU time [s] (the sum over its stored runs)."""
    rows = tariff_rows(tables, time_means)
    info = price_information(rows)
    target = price_target(info)
    target_lines = [] if target is None else [
        f"Target, {'met' if target['met'] else 'missed'}: {target['target']}. {target['measured']}."]
    notes = verdicts(rows) + target_lines + [
        f"CPU time of the runs under {t}: {s / 60:.1f} min (summed over its stored runs, the trainings included)"
        for t, s in compute_s.items()]
    sections = [("Bill, energy, mean price paid and effluent per tariff", list(COLUMNS), table_cells(rows))]
    if info:
        sections.insert(0, ("What the price information is worth to the NMPC: planning with the tariff against "
                            "planning with its time-mean, both evaluated on the tariff", list(PRICE_COLUMNS),
                            price_cells(info)))
    md = docs_table(out_dir, STUDY, sections, command=command, notes=notes)
    js = md.with_suffix(".json")
    js.write_text(json.dumps({"rows": rows, "price_information": info, "verdicts": verdicts(rows), "target": target,
                              "compute_s": compute_s}, indent=1) + "\n")
    return {"tariff table": md, "tariff data": js}


def table_folder(store_dir: Path) -> Path:
    """Where the tariff table goes: ``reports/`` for the comparison's default store (so that it is
    ``reports/data/tariffs/table.md``, the table the documentation shows), else a folder ``tariffs``
    beside the store."""
    if store_dir.resolve() == STORE.resolve():
        return REPORTS
    return store_dir.parent / STUDY


def compute_seconds(settings, store: Store) -> float:
    """The CPU time [s] of every stored run of ``settings`` (its windows and its trainings): each run's
    ``cpu_s`` (its process's CPU time, which other work on the machine does not inflate)."""
    runs = list(settings.runs().values()) + [rs.trained_by for rs in settings.runs().values() if rs.trained_by]
    total = 0.0
    for rs in dict.fromkeys(runs):
        res = store.load(rs)
        total += float(res.meta.get("cpu_s", res.meta.get("compute_s", 0.0))) if res is not None else 0.0
    return total


TABLE = "the tariff table"


def build_studies(args) -> dict:
    """{tariff: the comparison's settings under it} of ``--tariffs`` (ValueError naming the option)."""
    names = split_names(args.tariffs)
    bad = [n for n in names if n not in TARIFFS]
    if bad or not names:
        raise ValueError(f"--tariffs: unknown tariff(s) {bad or names}; expected some of {', '.join(TARIFFS)}")
    studies = {}
    for name in dict.fromkeys(names):
        args.tariff = name
        studies[name] = comparison_cli.build_settings(args)
    return studies


def main(argv=None) -> dict:
    ap = parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = ap.parse_args(argv)
    if "--tariff" in argv:
        ap.error("--tariff: give the tariffs with --tariffs NAMES (this command runs each)")
    out_given, args.out = args.out, None  # the folders are per tariff (default_outs)

    def default_outs(studies, store_dir) -> dict:
        outs = {n: out_given / n if out_given else default_out(s, store_dir) for n, s in studies.items()}
        return {**outs, TABLE: out_given or table_folder(Path(store_dir))}

    studies, store, outs, executor = prepare(ap, args, build_studies, default_outs,
                                             check=lambda s: comparison_cli.check_user_controllers(
                                                 next(iter(s.values()))))
    table_dir = outs.pop(TABLE)
    base = [a for a in argv if a != "--plot-only"]
    command = f"{PROG} " + shlex.join(base)
    outputs: dict = {}
    for name, settings in studies.items():
        started = time.perf_counter()
        per = shlex.join(comparison_cli.PROG.split() + _without_tariffs(base) + ["--tariff", name])
        res = run_then_report(
            ap, run=lambda s=settings: run(s, store, workers=args.workers, progress=not args.no_progress,
                                           executor=executor),
            plot=lambda s=settings, n=name, c=per: plot(s, store, outs[n], command=c), store=store,
            plot_only=args.plot_only, missing=(MissingRunError, FileNotFoundError))
        outputs.update({f"{name} {k}": v for k, v in res.items()})
        if not args.plot_only:
            print(f"{name}: {time.perf_counter() - started:.0f} s of wall time")
    tables = {n: json.loads(Path(outputs[f"{n} table"]).read_text()) for n in studies}
    compute = {n: compute_seconds(s, store) for n, s in studies.items()}
    written = write_table(table_dir, tables, command.strip(), compute, time_mean_prices(studies))
    for k, v in written.items():
        print(f"{k}: {v}")
    outputs.update(written)
    return outputs


def _without_tariffs(argv: list) -> list:
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
            continue
        if a == "--tariffs":
            skip = True
            continue
        if not a.startswith("--tariffs="):
            out.append(a)
    return out


__all__ = ["tariff_rows", "verdicts", "price_information", "price_target", "time_mean_prices", "write_table",
           "compute_seconds", "main", "COLUMNS", "PRICE_COLUMNS", "PRICE_TARGET"]

if __name__ == "__main__":
    main()
