"""Running the validation: every compared value with its reference and relative error, into the JSON."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from experiments.setups.protocol import dry_run, run_dynamic
from plant.bsm1.evaluation import stream_samples
from plant.bsm1.layout import N_PLANT_STATES, reactor_index, settler_tss_index
from plant.bsm1.simulator import PlantSetup
from plant.bsm1.steady_state import steady_state
from plant.inputs.builtin_influent import builtin_influent
from plant.inputs.influent import STEPS_PER_DAY, WEATHERS, read_influent
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP, OPEN_LOOP
from plant.instrumentation.sensors import BSM1_NOISE_FREE, BSM1_OFFICIAL_NOISE
from plant.simulation.solver import SolverSettings
from plant.units.components import COMPONENTS, INFLUENT_FIELDS

from .settings import DATA_JSON, DEFAULT_DATA, DEFAULT_REFS, EFFLUENT_KEYS, METRICS, NOISY_METRICS


def leaf(value, reference):
    value = float(value)
    if reference is None:
        return {"value": value, "reference": None, "rel_err": None}
    reference = float(reference)
    rel = abs(value - reference) / abs(reference) if reference != 0 else abs(value - reference)
    return {"value": value, "reference": reference, "rel_err": rel}


def _ref_value(node):
    return node["value"] if isinstance(node, dict) else node


def steady_state_section(sim, x, influent_row, ref) -> dict:
    """Tank, effluent, underflow and settler-profile values of the open-loop steady state."""
    ss_ref = ref["steady_state_open_loop"]
    out = {}
    for tank in range(1, 6):
        r = ss_ref["reactors_full_precision"][f"tank{tank}"]
        out[f"tank{tank}"] = {c: leaf(x[reactor_index(tank, c)], r[c]) for c in COMPONENTS}
    u = sim.applied_inputs(x, OPEN_LOOP.vector(), influent_row)[0]
    streams = sim.model.streams(x[:N_PLANT_STATES], u, influent_row)
    eff, und = (np.asarray(streams[i]).T for i in (0, 1))
    for name, arr, key in (("settler_effluent", eff[0], "settler_effluent"),
                           ("settler_underflow", und[0], "settler_underflow")):
        r = ss_ref[key]
        out[name] = {c: leaf(arr[i], r[c]) for i, c in enumerate(COMPONENTS) if c in r}
    profile = ss_ref["settler_TSS_layers_top_to_bottom_gSS_m3"]["values"]
    out["settler_TSS_layers_top_to_bottom"] = [leaf(x[settler_tss_index(j)], profile[j])
                                               for j in range(10)]
    return out


def performance_section(result_eval: dict, ref_case: dict) -> dict:
    out = {m: leaf(result_eval[m], _ref_value(ref_case[m])) for m in METRICS}
    out["effluent_avg"] = {k: leaf(result_eval["effluent_avg"][k], _ref_value(ref_case["effluent_avg"][k]))
                           for k in EFFLUENT_KEYS}
    out["violations"] = {}
    for k, v in result_eval["violations"].items():
        rv = ref_case["violations"][k]
        out["violations"][k] = {
            "percent_of_time": leaf(v["percent_of_time"], _ref_value(rv["percent_of_time"])),
            "occurrences": leaf(v["occurrences"], _ref_value(rv["occurrences"]))}
    out["percentile95"] = {k: leaf(v, _ref_value(ref_case["percentile95"][k]))
                           for k, v in result_eval["percentile95"].items()}
    return out


def sensor_section(sim_noisy, sim_quiet, data_dir: Path, ref: dict) -> dict:
    """``default_with_sensor_noise`` (the official noise file; with the ring-test platforms' spread)
    and ``sensors_no_noise`` per weather."""
    const = read_influent(data_dir / "constinfluent.ascii")
    x_ss = steady_state(sim_quiet, DEFAULT_CLOSED_LOOP, const.data[0])  # noise-free: the same system
    x_noisy = dry_run(sim_noisy, DEFAULT_CLOSED_LOOP, x_ss, data_dir)
    x_quiet = dry_run(sim_quiet, DEFAULT_CLOSED_LOOP, x_ss, data_dir)
    out = {}
    for w in WEATHERS:
        ref_case = ref["closed_loop_performance"][w]["default_with_sensor_noise"]
        ev = run_dynamic(sim_noisy, DEFAULT_CLOSED_LOOP, x_ss, data_dir, w, x_noisy)[0]
        quiet = run_dynamic(sim_quiet, DEFAULT_CLOSED_LOOP, x_ss, data_dir, w, x_quiet)[0]
        noisy = {}
        for m in NOISY_METRICS:
            node = ref_case[m]
            lo, hi = (node.get("platform_min"), node.get("platform_max")) if isinstance(node, dict) else (None, None)
            noisy[m] = {**leaf(ev[m], _ref_value(node)), "platform_min": lo, "platform_max": hi,
                        "platform_spread": None if lo is None else float(hi - lo)}
        noisy["effluent_avg"] = {k: leaf(ev["effluent_avg"][k], _ref_value(ref_case["effluent_avg"][k]))
                                 for k in ("S_NH", "S_NO", "TSS")}
        noisy["Q_a_mean_m3_d"] = leaf(ev["Q_a_mean_m3_d"], _ref_value(ref_case["controllers"]["NO3_tank2"]["Qa_mean"]))
        out[w] = {"default_with_sensor_noise": noisy,
                  "sensors_no_noise": {m: leaf(quiet[m], _ref_value(ref_case[m])) for m in NOISY_METRICS}}
    return out


def influent_overlay(data_dir: Path) -> dict:
    """Built-in and official influent of one week each: dry, rain (rain event) and storm days."""
    days = ["dry", "rain", "rain", "dry", "storm", "dry", "dry"]
    built = builtin_influent(days)
    out = {"built_in_days": days, "t_d": built.t_d.tolist(), "built_in_Q": built.Q.tolist(),
           "built_in_X_S": built.column("X_S").tolist(), "built_in_S_NH": built.column("S_NH").tolist()}
    for w in WEATHERS:
        f = read_influent(data_dir / f"{w}influent.ascii").slice(7 * STEPS_PER_DAY, 14 * STEPS_PER_DAY)
        out[f"official_{w}_Q"] = f.Q.tolist()
        out[f"official_{w}_X_S"] = f.column("X_S").tolist()
        out[f"official_{w}_S_NH"] = f.column("S_NH").tolist()
    return out


def run(refs_dir=DEFAULT_REFS, data_dir=DEFAULT_DATA, out_path=DATA_JSON, sim=None, sensors: bool = True,
        solver: SolverSettings | None = None) -> dict:
    """Compute every validation case and write the JSON; returns its content. ``sim``: the plant with ideal
    sensors (default: ``PlantSetup(solver=solver).simulator()``, built once per process); the plants with the
    BSM1 sensors integrate as it does.
    ``sensors=False`` leaves out the cases with the BSM1 sensors (item 4), whose 8 runs take most of the
    time."""
    refs_dir, data_dir = Path(refs_dir), Path(data_dir)
    ref = json.loads((refs_dir / "bsm1_reference.json").read_text())
    sim = sim or PlantSetup(solver=solver or SolverSettings()).simulator()
    const = read_influent(data_dir / "constinfluent.ascii")
    x_ol = steady_state(sim, OPEN_LOOP, const.data[0])
    x_cl = steady_state(sim, DEFAULT_CLOSED_LOOP, const.data[0])
    out = {"meta": {"interpolation": sim.interpolation, "rtol": sim.rtol, "atol": sim.atol,
                    "method": sim.solver.method_name,
                    "protocol": "steady state on the constant influent, 14 d dry, then the 14-d "
                                "weather file, evaluated over its days 7-14 (15-min samples)"},
           "steady_state_open_loop": steady_state_section(sim, x_ol, const.data[0], ref),
           "open_loop_performance": {}, "closed_loop_performance": {}}
    traces = {}
    for key, op, x0 in (("open_loop_performance", OPEN_LOOP, x_ol),
                        ("closed_loop_performance", DEFAULT_CLOSED_LOOP, x_cl)):
        for w in WEATHERS:
            ev, res = run_dynamic(sim, op, x0, data_dir, w)
            ref_case = ref[key][w]
            if key == "closed_loop_performance":
                ref_case = ref_case["ideal_sensors_no_noise"]
            section = performance_section(ev, ref_case)
            if key == "closed_loop_performance":
                ctl = ref_case["controllers"]
                section["Q_a_mean_m3_d"] = leaf(ev["Q_a_mean_m3_d"], _ref_value(ctl["NO3_tank2"]["Qa_mean"]))
                section["KLa5_mean_d"] = leaf(ev["KLa5_mean_d"], _ref_value(ctl["DO_tank5"]["KLa5_mean"]))
            out[key][w] = section
            eff, _ = stream_samples(sim, res, 0, len(res.t_d) - 1)
            traces[f"{key}.{w}"] = {"t_d": res.t_d[:-1].tolist(),
                                    "S_NH_e": eff[:, COMPONENTS.index("S_NH")].tolist(),
                                    "S_O5": res.trace("tank5.S_O")[:-1].tolist(),
                                    "KLa5": res.trace("KLa5")[:-1].tolist(),
                                    "Q_in": res.influent[:-1, INFLUENT_FIELDS.index("Q")].tolist()}
    if sensors:
        section = sensor_section(PlantSetup(instrumentation=BSM1_OFFICIAL_NOISE, solver=sim.solver).simulator(),
                                 PlantSetup(instrumentation=BSM1_NOISE_FREE, solver=sim.solver).simulator(),
                                 data_dir, ref)
        for w in WEATHERS:
            out["closed_loop_performance"][w].update(section[w])
        out["meta"]["sensors"] = {"noisy": BSM1_OFFICIAL_NOISE.describe(), "noise_free": BSM1_NOISE_FREE.describe()}
    out["traces"] = traces
    out["influent_overlay"] = influent_overlay(data_dir)
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(out, indent=1))
    return out
