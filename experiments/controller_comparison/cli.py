"""The comparison's command line: builds the ``ComparisonSettings``, checks every input before any
work (one-line errors naming the option and what it expects), makes what the store lacks, then
writes the outputs from the store only.

    python -m experiments.controller_comparison --help
"""
from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
from pathlib import Path

from controllers.nmpc import NMPCSettings
from controllers.registry import ControllerContext
from plant.economics.cost import CostParameters
from plant.inputs.scenarios import OFFICIAL_FILES

from ..core.cli import (
    ControllerOption,
    SetOption,
    add_plant_options,
    add_store_options,
    named_controllers,
    prepare,
    replaced,
    run_then_report,
    sensors_from,
    solver_from,
    split_names,
)
from ..setups.tariffs import TARIFFS, tariff
from .report import plot
from .run import MissingRunError, run
from .settings import (
    CONTROLLER_KEYS,
    DEFAULT_CONTROLLER_KEYS,
    DEFAULT_PLANT,
    ESTIMATOR_STARTS,
    NMPC_KEYS,
    SCENARIO_KEYS,
    SENSOR_SETS,
    STORE,
    comparison_settings,
    default_out,
)

PROG = "python -m experiments.controller_comparison"


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog=PROG, description="Fixed DO, the operator, the trained ITPI agent and the economic NMPC (three "
        "forecasts) on the BSM1 weeks and a random-weather window, and the PDF report.")
    ap.add_argument("--data", default=None, metavar="DIR",
                    help="folder of the official BSM1 weeks (" + ", ".join(OFFICIAL_FILES.values())
                    + "); default: the built-in influent. The random window always uses the built-in influent.")
    ap.add_argument("--scenarios", default=",".join(SCENARIO_KEYS),
                    help=f"comma-separated scenarios (default {','.join(SCENARIO_KEYS)})")
    ap.add_argument("--controllers", default=",".join(DEFAULT_CONTROLLER_KEYS),
                    help=f"comma-separated controllers of the comparison, some of {','.join(CONTROLLER_KEYS)} "
                         f"(default {','.join(DEFAULT_CONTROLLER_KEYS)}; nmpc_<forecast> plans from the true state, "
                         "the oracle, nmpc_<forecast>_ekf from an extended Kalman filter of the sensors)")
    ap.add_argument("--controller", action=ControllerOption, metavar="[KEY=]NAME_OR_IMPORT_PATH",
                    help="add a controller: a registered name (fixed, operator, itpi, nmpc) or an import path "
                         "'package.module:Object'; repeatable")
    ap.add_argument("--set", action=SetOption, nargs="+", metavar="KEY=VALUE",
                    help="settings of the preceding --controller (key=value items with JSON values, or a JSON object)")
    ap.add_argument("--nmpc", action="extend", nargs="+", default=[], metavar="KEY=VALUE",
                    help="settings of the NMPC (controllers.nmpc.NMPCSettings), e.g. horizon_d=0.5 decision_d=1/48")
    ap.add_argument("--cost", action="extend", nargs="+", default=[], metavar="KEY=VALUE",
                    help="cost parameters (plant.economics.cost.CostParameters), e.g. price_energy_EUR_kWh=0.2 "
                         "fine_N_tot.limit=12 form=authors_fines_div10")
    ap.add_argument("--tariff", default="flat", metavar="NAME",
                    help=f"the energy price in time, one of {', '.join(TARIFFS)} (default flat: the cost's one price; "
                         "tou: off-peak / shoulder / peak bands; day_ahead: the 2023 day-ahead prices); add "
                         "--controllers ...,price_rule for the price-rule baseline")
    add_plant_options(ap, solver_default=DEFAULT_PLANT.solver.describe(), sensors=SENSOR_SETS, sensors_default="bsm1",
                      sensors_help="default bsm1: the BSM1 sensors, KLa5 actuator and noise; ideal: every controller "
                                   "reads true values")
    ap.add_argument("--days", type=float, default=None,
                    help="evaluate only the first DAYS of each window (a scaled-down comparison)")
    ap.add_argument("--estimator-start", default="twin", choices=ESTIMATOR_STARTS,
                    help="where the NMPC's EKF starts each window: twin (the plant's noise-free model run alongside "
                         "the plant over the window's pre-run; default) or nominal (the BSM1 default's steady state on "
                         "the mean dry day)")
    ap.add_argument("--no-sweep", action="store_true",
                    help="leave out the set-point sweep (63 runs per week) that the report shows beside the "
                         "controllers")
    add_store_options(ap, STORE)
    return ap


def user_controllers(args, taken: set) -> tuple:
    """((key, ControllerSpec), ...) of the --controller options (settings checked now)."""
    return named_controllers(args, taken)


def build_settings(args):
    """ComparisonSettings from the parsed options (ValueError/FileNotFoundError naming the option)."""
    if args.data is not None:
        if not Path(args.data).is_dir():
            raise ValueError(f"--data: {args.data} is not a folder; expected the folder of the official BSM1 files "
                             f"({', '.join(OFFICIAL_FILES.values())})")
    per_controller = {"forecast=": f"the forecast is one per NMPC controller ({', '.join(NMPC_KEYS)})",
                      "state_source=": "the state source is one per NMPC controller (nmpc_<forecast> the oracle, "
                                       "nmpc_<forecast>_ekf the estimator)"}
    for prefix, why in per_controller.items():
        if any(i.strip().startswith(prefix) for i in args.nmpc):
            raise ValueError(f"--nmpc: {why}; choose them with --controllers")
    nmpc = replaced(NMPCSettings(), args.nmpc, "--nmpc")
    cost = replaced(CostParameters(), args.cost, "--cost")
    energy_tariff = tariff(args.tariff)
    if energy_tariff is not None:
        if cost.price_energy_EUR_kWh != CostParameters().price_energy_EUR_kWh:
            raise ValueError("--cost price_energy_EUR_kWh and --tariff both set the energy price; give one")
        cost = dataclasses.replace(cost, tariff=energy_tariff, price_energy_EUR_kWh=None)
    plant = dataclasses.replace(DEFAULT_PLANT, instrumentation=sensors_from(args, SENSOR_SETS),
                                solver=solver_from(args, DEFAULT_PLANT.solver))
    controllers = split_names(args.controllers)
    extra = user_controllers(args, set(controllers))
    try:
        return comparison_settings(data=args.data, scenarios=split_names(args.scenarios), controllers=controllers,
                                   extra=extra, nmpc=nmpc, cost=cost, days=args.days, plant=plant,
                                   sweep=not args.no_sweep, estimator_start=args.estimator_start)
    except FileNotFoundError as exc:
        raise ValueError(f"--data: {exc}") from None
    except ValueError as exc:
        msg = str(exc)
        option = ("--scenarios" if "scenario" in msg else "--days" if msg.startswith("days")
                  else "--nmpc" if "NMPC" in msg else "--controllers")
        raise ValueError(f"{option}: {msg}") from None


def check_user_controllers(settings) -> None:
    """Build each user controller given by import path once (cheap), so that a constructor that refuses
    its settings fails now, not in a worker after hours."""
    first = settings.scenario(settings.scenario_keys[0]).window().influent()
    for _, s in settings.controllers:
        if ":" in s.name:
            try:
                s.build(ControllerContext.of_run(settings.plant.simulator(), first, settings.cost, settings.plant))
            except Exception as exc:  # whatever the user's code raises is a bad input here
                raise ValueError(f"--controller {s.name}: building it failed: {type(exc).__name__}: {exc}") from None


def main(argv=None) -> dict:
    ap = parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = ap.parse_args(argv)
    settings, store, out, executor = prepare(ap, args, build_settings, default_out, check=check_user_controllers)
    command = f"{PROG} " + shlex.join(a for a in argv if a != "--plot-only")
    outputs = run_then_report(
        ap, run=lambda: run(settings, store, workers=args.workers, progress=not args.no_progress, executor=executor),
        plot=lambda: plot(settings, store, out, command=command.strip()), store=store, plot_only=args.plot_only,
        missing=(MissingRunError, FileNotFoundError))
    return outputs

