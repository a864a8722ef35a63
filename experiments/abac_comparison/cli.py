"""The comparison's command line."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from controllers.abac import ABACSettings
from experiments.core.cli import add_plant_options, check_writable, solver_from
from experiments.core.paths import DATA, shown
from experiments.core.store import StoreError
from plant.simulation.solver import SolverSettings

from .report import table
from .run import compare


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.abac_comparison",
                                 description="The BSM1 default control against ABAC without and with feedforward.")
    default = ABACSettings().nh4_setpoint_g_m3
    ap.add_argument("--nh4", type=float, default=default,
                    help=f"the ABAC's tank-5 NH4 set-point [g N/m3] (default {default:g})")
    ap.add_argument("--out", default=str(DATA / "abac_comparison.json"),
                    help=f"the JSON written (default {shown(DATA / 'abac_comparison.json')})")
    add_plant_options(ap, solver_default=SolverSettings().describe())
    args = ap.parse_args(argv)
    if not 0 < args.nh4 <= 20:
        ap.error(f"--nh4 must be in (0, 20] g N/m3, got {args.nh4}")
    try:
        solver = solver_from(args, SolverSettings())
        check_writable(Path(args.out).parent)
    except (ValueError, StoreError) as exc:
        ap.error(str(exc).splitlines()[0])
    res = compare(args.nh4, solver=solver)
    print(table(res))
    print(json.dumps(res["tuning"], indent=1))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=1))
    print(f"wrote {shown(out)}")
    return 0


__all__ = ["main"]
