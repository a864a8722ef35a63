"""The study's command line: builds the ``ITPIStudySettings``, checks everything before any work, runs
what the store lacks, then writes the outputs from the store."""
from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from controllers.itpi import ITPISettings
from controllers.operator import OperatorSettings
from controllers.registry import parse_settings, spec
from plant.economics.cost import COST_FORMS

from ..core.cli import (
    add_plant_options,
    add_store_options,
    command_line,
    parse_arms,
    parse_warmup,
    prepare,
    replaced,
    run_then_report,
    sensors_from,
    solver_from,
)
from ..core.cli import default_out as study_default_out
from ..core.paths import ITPI_STORE as DEFAULT_STORE
from ..setups.itpi import DEFAULT_ARMS, ITPIStudySettings, arm_specs, cost_of_form
from ..setups.presets import ITPI_SENSOR_SETS, PRESETS, SENSOR_SETS, STUDY_SOLVER, preset
from .report import plot
from .run import MissingRunError, run

ITPI_SENSORS = {k: SENSOR_SETS[k] for k in ITPI_SENSOR_SETS}
"""The sensor sets the ITPI studies take (``--sensors``)."""


def build_settings(args) -> ITPIStudySettings:
    base = preset(args.preset)
    agent = replaced(base.agent_settings() or ITPISettings(), args.itpi, "--itpi")
    operator = replaced(OperatorSettings(), args.operator, "--operator")
    user = []
    if len(args.set or []) > len(args.controller or []):
        raise ValueError("--set gives the settings of the --controller before it; there is a --set without one")
    for k, path in enumerate(args.controller or []):
        sets = (args.set or [])[k] if args.set and k < len(args.set) else []
        name = path.rsplit(":", 1)[-1]
        settings = parse_settings(sets)
        s = spec(path, **settings)
        s.build()  # a user controller that does not take these settings fails here, before any work
        user.append((name, s, settings))
    names = [n for n, _, _ in user]
    # the same class twice (with other settings): each arm named by its settings too
    user = [(n if names.count(n) == 1 else n + "_" + "_".join(f"{k}{v}" for k, v in sorted(kw.items())), s)
            for n, s, kw in user]
    arms = parse_arms(args.settings, DEFAULT_ARMS)
    if "operator" not in arms:
        arms = arms + ("operator",)  # every saving is measured against the operator
    cost = replaced(cost_of_form(args.cost) if args.cost is not None else base.cost, args.cost_set, "--cost-set")
    solver = solver_from(args, base.plant.solver)
    warm = parse_warmup(args.warmup)
    warmup_d = warm.get("warmup_constant_d", base.warmup_constant_d) + warm.get("warmup_dry_d", base.warmup_dry_d)
    if args.days <= warmup_d:
        raise ValueError(f"--days {args.days} must be longer than the warm-up ({warmup_d} d); give more days or a "
                         "shorter warm-up with --warmup CONSTANT_DAYS,DRY_DAYS")
    inst = sensors_from(args, ITPI_SENSORS, base.plant.instrumentation)
    return dataclasses.replace(base, days=args.days, seeds=args.seeds, **warm,
                               arms=arm_specs(arms, agent, operator, tuple(user)),
                               plant=dataclasses.replace(base.plant, solver=solver, instrumentation=inst), cost=cost)


def default_out(settings: ITPIStudySettings, store_dir: Path) -> Path:
    """Where the outputs go by default: ``reports/`` for the main job (default settings and store);
    for anything else a folder beside the store named by the study's key, so that a scaled-down or
    varied study never overwrites the main report."""
    return study_default_out(settings, PRESETS["paper"], store_dir, DEFAULT_STORE)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m experiments.instruction_time",
                                 description="The ITPI instruction-time study and its PDF report.")
    ap.add_argument("--preset", default="paper", metavar="NAME",
                    help=f"the study's environment: {', '.join(PRESETS)} (default paper: the authors' set-up, "
                         "see experiments/setups/presets.py)")
    ap.add_argument("--days", type=int, default=730,
                    help="simulated days per run, counting the preset's warm-up (default 730)")
    ap.add_argument("--warmup", default=None, metavar="CONSTANT_DAYS,DRY_DAYS",
                    help="the warm-up before the random weather, on the official constant then dry influent "
                         "(default: the preset's; paper 84,28)")
    ap.add_argument("--seeds", type=int, default=5, help="number of seeds 0..N-1 (default 5)")
    ap.add_argument("--settings", default=None,
                    help=f"comma-separated arms (default {','.join(DEFAULT_ARMS)}; the operator is always added)")
    ap.add_argument("--cost", default=None, metavar="FORM",
                    help=f"operation-cost form, one of {', '.join(COST_FORMS)} (default: the preset's)")
    ap.add_argument("--cost-set", nargs="+", metavar="KEY=VALUE", default=[],
                    help="cost parameters, e.g. price_energy_EUR_kWh=0.2")
    ap.add_argument("--itpi", nargs="+", metavar="KEY=VALUE", default=[], help="ITPI agent settings, e.g. step=0.1")
    ap.add_argument("--operator", nargs="+", metavar="KEY=VALUE", default=[],
                    help="operator set-points, e.g. rain_g_m3=2.0")
    add_plant_options(ap, solver_default=f"the preset's, {STUDY_SOLVER.describe()}", sensors=ITPI_SENSORS,
                      sensors_help="default: the preset's; authors: the authors' class-A DO and class-B nitrate/NH4 "
                                   "sensors and the KLa5 actuator, no noise; authors_noisy: with the BSM1 noise, about "
                                   "5 times slower; ideal: true values")
    ap.add_argument("--controller", action="append", metavar="MODULE:OBJECT",
                    help="add a user controller as an arm (import path); repeatable")
    ap.add_argument("--set", action="append", nargs="+", metavar="KEY=VALUE",
                    help="settings of the preceding --controller (key=value items or one JSON object)")
    add_store_options(ap, DEFAULT_STORE)
    return ap


def main(argv=None) -> dict:
    ap = parser()
    args = ap.parse_args(argv)
    settings, store, out, executor = prepare(ap, args, build_settings, default_out)
    command = command_line(ap, argv)
    outputs = run_then_report(
        ap, run=lambda: run(settings, store, workers=args.workers, progress=not args.no_progress,
                            executor=executor),
        plot=lambda: plot(settings, store, out, command=command.strip()), store=store, plot_only=args.plot_only,
        missing=(MissingRunError,))
    return outputs
