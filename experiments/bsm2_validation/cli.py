"""The BSM2 validation's command line: the shipped sheets checked, each unit run, the JSON and the table."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from experiments.core.cli import add_plant_options, check_writable, solver_from
from experiments.core.paths import shown
from experiments.core.store import Store, StoreError
from plant.bsm2.simulation import BSM2_REFERENCE_SOLVER, check_solver

from ..setups.bsm2_ringtest import RINGTEST_DIR, SHEETS, check_sheet
from .run import UNITS, run_units

DYNAMIC_UNITS = ("open_loop", "closed_loop_ideal", "closed_loop")  # opt-in: 609-day runs (minutes to an hour each)

OUT_DIR = Path(__file__).resolve().parents[2] / "reports" / "data" / "bsm2_validation"


def table_md(results: list) -> str:
    """The markdown table of every compared value (the docs page shows it)."""
    lines = ["| unit | stream | value | ours | MATLAB | our error | tolerance | closest other platform "
             "| platforms' range |",
             "|---|---|---|---|---|---|---|---|---|"]
    for res in results:
        for r in res["records"]:
            if r["matlab"] is None:
                continue
            closest = (f"{r['closest_platform']} {r['closest_rel_err']:.1e}" if "closest_platform" in r else "")
            mark = " (misprint)" if r["misprint"] else ("" if r["within"] else " **out**")
            lines.append(f"| {res['unit']} | {r['table'].lower()} | {r['name']} [{r['unit']}] | {r['value']:.7g} "
                         f"| {r['matlab']:.7g} | "
                         f"{r['abs_err']:.2e}{mark} | {r['tolerance']:.1e} | {closest} | {r['platform_range']:.2e} |")
    return "\n".join(lines) + "\n"


def _in_time(unit: str, store: Path, solver, *, progress: bool) -> dict:
    """The 609-day run of ``unit`` (``DYNAMIC_UNITS``), stored, against its sheet."""
    from tqdm import tqdm

    from ..setups.bsm2 import ClosedLoopSettings, OpenLoopSettings, load_or_run
    from .dynamic import compare_closed_loop, compare_open_loop
    if unit == "open_loop":
        settings, compare = OpenLoopSettings(solver=solver), compare_open_loop
    else:
        from plant.bsm2.control import CL, CL_IDEAL
        control = CL_IDEAL if unit == "closed_loop_ideal" else CL
        settings, compare = ClosedLoopSettings(control=control, solver=solver), compare_closed_loop
    bar = tqdm(total=None, desc=f"BSM2 {unit.replace('_', ' ')} (days)", unit="d", disable=not progress)

    def step(done, total):
        bar.total = total
        bar.update(done - bar.n)

    samples = load_or_run(settings, Store(store), progress=step)
    bar.close()
    return compare(samples, settings)


def summary(res: dict) -> str:
    """One line per unit: how many values are within MATLAB's tolerance, the rest, WEST's agreement."""
    recs = [r for r in res["records"] if r["within"] is not None]
    within = [r for r in recs if r["within"] and not r["misprint"]]
    outside = [r for r in recs if not r["within"] and not r["misprint"]]
    misprints = [r for r in recs if r["misprint"]]
    worst = max((r["abs_err"] / r["tolerance"] for r in within), default=float("nan"))
    west = max((r["west_fed_rel_err"] for r in res["records"] if "west_fed_rel_err" in r), default=float("nan"))
    text = f"{res['unit']:16s} {len(recs)} values: {len(within)} within MATLAB's tolerance (worst {worst:.2f} x)"
    if outside:
        in_range = sum(1 for r in outside if r["within_platform_range"])
        text += f", {len(outside)} outside it ({in_range} of them inside the platforms' range)"
    if misprints:
        text += f", {len(misprints)} misprint of the sheet"
    if west == west:  # the units fed the WEST column
        text += f"; against WEST fed WEST's input: {west:.1e} relative at worst"
    return text


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m experiments.bsm2_validation",
                                 description="Validate the BSM2 units against the IWA BSM2 ring test, each unit "
                                             "alone on its ring-test input.")
    ap.add_argument("--units", default=",".join(UNITS),
                    help=f"comma-separated units, some of {', '.join((*UNITS, *DYNAMIC_UNITS))} (default: "
                         f"{', '.join(UNITS)}, all at steady state, seconds; open_loop, closed_loop_ideal (the "
                         "CL-IDEAL sheet's loop) and closed_loop (the CL sheet's: sensor, actuators, noise) run the "
                         "609-day dynamic influent, minutes of one core each, stored and reused)")
    ap.add_argument("--out", default=str(OUT_DIR), help=f"folder of the JSON and table (default {shown(OUT_DIR)}); "
                                                        "the open-loop run is stored in its store/")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    s = BSM2_REFERENCE_SOLVER
    add_plant_options(ap, solver_default=f"IDAS at rtol {s.rtol:g}, atol {s.atol:g}, linear solver {s.linear_solver}, "
                                         "the ring test's set-up; for the open loop")
    args = ap.parse_args(argv)
    units = [u.strip() for u in args.units.split(",") if u.strip()]
    unknown = [u for u in units if u not in UNITS and u not in DYNAMIC_UNITS]
    if unknown or not units:
        ap.error(f"--units: unknown {', '.join(unknown) or '(none given)'}; expected some of "
                 f"{', '.join((*UNITS, *DYNAMIC_UNITS))}")
    try:  # the references and the settings, checked before any computation
        for name in SHEETS:
            check_sheet(RINGTEST_DIR / name)
        solver = solver_from(args, BSM2_REFERENCE_SOLVER)
        check_solver(solver)
        check_writable(Path(args.out))
    except (ValueError, OSError, StoreError) as exc:
        ap.error(str(exc).splitlines()[0])
    results = run_units([u for u in units if u in UNITS])
    for unit in DYNAMIC_UNITS:
        if unit in units:
            results.append(_in_time(unit, Path(args.out) / "store", solver, progress=not args.no_progress))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "validation.json").write_text(json.dumps(results, indent=1))
    (out / "table.md").write_text(table_md(results))
    for res in results:
        print(summary(res))
    print(f"wrote {shown(out / 'validation.json')} and {shown(out / 'table.md')}")


__all__ = ["main", "summary", "table_md"]
