"""The BSM1 default control against ammonia-based aeration control (ABAC) without and with the
influent-load feedforward, over the BSM1 protocol in the three weathers.

    python -m experiments.abac_comparison [--nh4 G_M3] [--out FILE]

prints the table and writes the numbers and the tuning as JSON (default ``reports/data/abac_comparison.json``).

The protocol is the validation's (``experiments.core.protocol.run_dynamic``): steady state on the
constant influent under the controller compared, 14 days of the dry file, then the 14-day weather
file evaluated over its days 7-14. Two plants: ideal sensors, and the BSM1 sensors and KLa5
actuator without noise plus the influent NH4 sensor (``controllers.abac.ABAC_SENSORS``).

Choices made here:
- one cascade tuning for both plants: ``tune_abac`` on the plant with sensors (the tuning a plant
  would get; on ideal sensors the fitted dead time is a fifth and SIMC's tight tuning seven times
  as aggressive);
- the default runs on the plant without the cascade (the validated BSM1 default, to the last bit);
  the ABAC's steady state starts from the default's, the cascade's integral at zero.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from controllers.abac import ABAC_SENSORS, ABACSettings, abac_operation, abac_setup, tune_abac
from experiments.core.paths import DATA, shown
from experiments.core.protocol import run_dynamic
from plant.influent import OFFICIAL_DATA_DIR, read_influent
from plant.operation import DEFAULT_CLOSED_LOOP
from plant.sensors import IDEAL
from plant.simulator import PlantSetup
from plant.steady_state import steady_state

WEATHERS = ("dry", "rain", "storm")
CONTROLLERS = ("default", "abac", "abac_ff")
METRICS = ("EQI_kgPU_d", "OCI", "AE_kWh_d")


def summary(ev: dict) -> dict:
    """The compared numbers of one evaluation: EQI [kg PU/d], OCI [-], AE [kWh/d], S_NH violation [% of time]."""
    return {**{m: float(ev[m]) for m in METRICS}, "S_NH_violation_percent": float(ev["violations"]["S_NH"]
                                                                                   ["percent_of_time"])}


def compare(nh4_setpoint_g_m3: float, *, weathers=WEATHERS, plants=(("ideal", IDEAL), ("sensors", ABAC_SENSORS)),
            tuning=None) -> dict:
    """{plant: {weather: {controller: summary}}} and the tuning used, under ``"tuning"``.

    ``tuning``: an ``ABACTuning`` (default: ``tune_abac`` on the plant with sensors)."""
    tuning = tuning or tune_abac(PlantSetup(instrumentation=ABAC_SENSORS))
    const = read_influent(OFFICIAL_DATA_DIR / "constinfluent.ascii").data[0]
    ops = {"default": DEFAULT_CLOSED_LOOP, "abac": abac_operation(nh4_setpoint_g_m3),
           "abac_ff": abac_operation(nh4_setpoint_g_m3, feedforward=True)}
    out: dict = {}
    for label, inst in plants:
        plain = PlantSetup(instrumentation=inst).simulator()
        sim = abac_setup(PlantSetup(instrumentation=inst), tuning.cascade).simulator()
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


def table(result: dict) -> str:
    """The comparison as a plain-text table."""
    lines = [f"{'plant':8} {'weather':7} {'controller':10} {'EQI kgPU/d':>11} {'OCI':>9} {'AE kWh/d':>9} "
             f"{'S_NH viol %':>11}"]
    for plant, by_weather in result.items():
        if plant == "tuning":
            continue
        for w, rows in by_weather.items():
            for name, r in rows.items():
                lines.append(f"{plant:8} {w:7} {name:10} {r['EQI_kgPU_d']:11.1f} {r['OCI']:9.1f} {r['AE_kWh_d']:9.1f} "
                             f"{r['S_NH_violation_percent']:11.2f}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default = ABACSettings().nh4_setpoint_g_m3
    ap.add_argument("--nh4", type=float, default=default,
                    help=f"the ABAC's tank-5 NH4 set-point [g N/m3] (default {default:g})")
    ap.add_argument("--out", default=str(DATA / "abac_comparison.json"),
                    help=f"the JSON written (default {shown(DATA / 'abac_comparison.json')})")
    args = ap.parse_args(argv)
    if not 0 < args.nh4 <= 20:
        ap.error(f"--nh4 must be in (0, 20] g N/m3, got {args.nh4}")
    res = compare(args.nh4)
    print(table(res))
    print(json.dumps(res["tuning"], indent=1))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=1))
    print(f"wrote {shown(out)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
