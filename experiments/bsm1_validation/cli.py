"""The validation's command line: its inputs checked before any simulation, then the run, the JSON and the figures."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from experiments.core.cli import add_plant_options, solver_from
from experiments.core.paths import shown
from plant.inputs.influent import WEATHERS, read_influent
from plant.simulation.solver import SolverSettings

from .figures import leaves, plot
from .run import run
from .settings import DATA_JSON, DEFAULT_DATA, DEFAULT_REFS, FIGURE, NOISY_METRICS


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m experiments.bsm1_validation",
                                 description="Validate the plant against the published BSM1 results.")
    ap.add_argument("--refs", default=str(DEFAULT_REFS), help="folder with bsm1_reference.json")
    ap.add_argument("--data", default=str(DEFAULT_DATA), help="folder with the BSM1 influent files")
    add_plant_options(ap, solver_default=f"{SolverSettings().describe()}, the reference; any other method writes "
                                         f"its own JSON beside {shown(DATA_JSON)}")
    args = ap.parse_args(argv)
    try:
        solver = solver_from(args, SolverSettings())
    except ValueError as exc:
        ap.error(str(exc))
    needed = [Path(args.refs) / "bsm1_reference.json"] + [Path(args.data) / f"{w}influent.ascii"
                                                          for w in ("const", *WEATHERS)]
    missing = [str(f) for f in needed if not f.is_file()]
    if missing:  # checked before any simulation
        ap.error(f"missing input file(s): {', '.join(missing)}; --refs must hold bsm1_reference.json and --data the "
                 "official BSM1 influent files (default: the copies shipped with the package)")
    try:
        json.loads(needed[0].read_text())
        for f in needed[1:]:
            read_influent(f)
    except (ValueError, OSError) as exc:
        ap.error(str(exc))
    out = json_path(solver.method_name)
    data = run(args.refs, args.data, out, solver=solver)
    fig = plot(out, FIGURE if solver.fixed_step is None else FIGURE.with_name(f"{out.stem}.png"))
    print(f"integration: {solver.method_name}")
    ss = max(n["rel_err"] for _, n in leaves(data["steady_state_open_loop"]))
    print(f"open-loop steady state: worst relative error {ss:.2e}")
    for key in ("open_loop_performance", "closed_loop_performance"):
        for w in WEATHERS:
            c = data[key][w]
            print(f"{key:24s} {w:5s}  EQI {c['EQI_kgPU_d']['value']:9.2f} ({100 * c['EQI_kgPU_d']['rel_err']:.3f} %)"
                  f"  OCI {c['OCI']['value']:9.2f} ({100 * c['OCI']['rel_err']:.3f} %)"
                  f"  SP {c['SP_sludge_for_disposal_kg_d']['value']:8.2f} "
                  f"({100 * c['SP_sludge_for_disposal_kg_d']['rel_err']:.3f} %)")
    for w in WEATHERS:
        c = data["closed_loop_performance"][w]["default_with_sensor_noise"]
        print(f"closed loop, official noise {w:5s}  " + "  ".join(
            f"{m.split('_')[0]} {c[m]['value']:9.3f} ({c[m]['rel_err']:.1e})" for m in NOISY_METRICS))
    print(f"wrote {shown(out)}, {shown(fig)} and {shown(fig.with_name('builtin_influent.png'))}")




def json_path(method: str):
    """The validation's JSON of an integration method: ``DATA_JSON`` for CVODES, beside it for another."""
    return DATA_JSON if method == "cvodes" else DATA_JSON.with_name(f"{DATA_JSON.stem}_{method.split()[0]}.json")


__all__ = ["main", "json_path"]
