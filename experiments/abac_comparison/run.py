"""Running the comparison: the three controllers on the protocol in each weather, on both plants."""
from __future__ import annotations

import numpy as np

from controllers.abac import ABAC_SENSORS, abac_operation, abac_setup, tune_abac
from experiments.setups.protocol import run_dynamic
from plant.bsm1.simulator import PlantSetup
from plant.bsm1.steady_state import steady_state
from plant.inputs.influent import OFFICIAL_DATA_DIR, WEATHERS, read_influent
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
from plant.instrumentation.sensors import IDEAL
from plant.simulation.solver import SolverSettings

CONTROLLERS = ("default", "abac", "abac_ff")
METRICS = ("EQI_kgPU_d", "OCI", "AE_kWh_d")


def summary(ev: dict) -> dict:
    """The compared numbers of one evaluation: EQI [kg PU/d], OCI [-], AE [kWh/d], S_NH violation [% of time]."""
    return {**{m: float(ev[m]) for m in METRICS}, "S_NH_violation_percent": float(ev["violations"]["S_NH"]
                                                                                   ["percent_of_time"])}


def compare(nh4_setpoint_g_m3: float, *, weathers=WEATHERS, plants=(("ideal", IDEAL), ("sensors", ABAC_SENSORS)),
            tuning=None, solver: SolverSettings | None = None) -> dict:
    """{plant: {weather: {controller: summary}}} and the tuning used, under ``"tuning"``.

    ``tuning``: an ``ABACTuning`` (default: ``tune_abac`` on the plant with sensors); ``solver``: how the
    plants are integrated (default ``SolverSettings()``, CVODES)."""
    solver = solver or SolverSettings()
    tuning = tuning or tune_abac(PlantSetup(instrumentation=ABAC_SENSORS))
    const = read_influent(OFFICIAL_DATA_DIR / "constinfluent.ascii").data[0]
    ops = {"default": DEFAULT_CLOSED_LOOP, "abac": abac_operation(nh4_setpoint_g_m3),
           "abac_ff": abac_operation(nh4_setpoint_g_m3, feedforward=True)}
    out: dict = {}
    for label, inst in plants:
        plain = PlantSetup(instrumentation=inst, solver=solver).simulator()
        sim = abac_setup(PlantSetup(instrumentation=inst, solver=solver), tuning.cascade).simulator()
        x_default = steady_state(plain, DEFAULT_CLOSED_LOOP, const)
        out[label] = {w: {} for w in weathers}
        for name in CONTROLLERS:
            op = ops[name]
            if name == "default":
                sim_, x_ss = plain, x_default
            else:
                sim_, x_ss = sim, steady_state(sim, op, const, x0=np.r_[x_default, 0.0])
            for w in weathers:
                ev, _ = run_dynamic(sim_, op, x_ss, OFFICIAL_DATA_DIR, w)
                out[label][w][name] = summary(ev)
    c = tuning.cascade
    out["tuning"] = {"K_gO2_per_gN": c.pi.K, "Ti_d": c.pi.Ti_d, "Tt_d": c.pi.Tt_d, "offset_g_m3": c.pi.offset,
                     "ff_gain_g_m3": c.ff_gain_g_m3, "ff_reference_load_kg_d": c.ff_reference_load_kg_d,
                     "fopdt": {"gain": tuning.fopdt.gain, "tau_d": tuning.fopdt.tau_d, "theta_d": tuning.fopdt.theta_d},
                     "margins": tuning.margins, "nh4_setpoint_g_m3": float(nh4_setpoint_g_m3)}
    return out


__all__ = ["compare", "summary", "CONTROLLERS", "METRICS"]
