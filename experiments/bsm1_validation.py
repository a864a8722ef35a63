"""Validate the plant against the published BSM1 results.

    python -m experiments.bsm1_validation [--refs DIR] [--data DIR]

1. open-loop steady state (constant influent);
2. open-loop dynamic dry, rain, storm (Q_a = 55338 m3/d, KLa5 = 84 1/d);
3. closed-loop dynamic dry, rain, storm with the default PI loops and ideal sensors;
4. the same with the BSM1 sensors and actuator (DO class A, nitrate class B0, KLa5 actuator) and the
   measurement noise of the official BSM1 noise file (``plant.sensors.BSM1_OFFICIAL_NOISE``), against
   the published ``default_with_sensor_noise``; and with the noise off (the noise-free sensor dynamics).
The benchmark protocol: steady state on the constant influent, 14 days of the dry file, then the
14-day weather file, evaluated over its days 7-14. Each of the two 14-day simulations starts at its
own time 0, so with the official noise each reads the noise file from its start (as Simulink's From
Workspace block does in every simulation). The dry run is made once and shared by the three weathers.
Writes ``reports/data/bsm1_validation.json`` (each leaf {value, reference, rel_err}) and
``reports/figures/bsm1_validation.png``; ``plot()`` only reads the JSON.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from experiments.core.pages import docs_table, plt  # matplotlib with the file backend
from experiments.core.paths import DATA, FIGURES, shown
from experiments.core.protocol import dry_run, run_dynamic
from plant.builtin_influent import builtin_influent
from plant.components import COMPONENTS, INFLUENT_FIELDS, N_PLANT_STATES, reactor_index, settler_tss_index
from plant.influent import OFFICIAL_DATA_DIR, STEPS_PER_DAY, read_influent
from plant.operation import DEFAULT_CLOSED_LOOP, OPEN_LOOP
from plant.sensors import BSM1_NOISE_FREE, BSM1_OFFICIAL_NOISE
from plant.simulate import stream_samples
from plant.simulator import Simulator
from plant.steady_state import steady_state

DATA_JSON = DATA / "bsm1_validation.json"
FIGURE = FIGURES / "bsm1_validation.png"
DEFAULT_REFS = Path(__file__).resolve().parent / "data"  # the shipped copy of the reference numbers
DEFAULT_DATA = OFFICIAL_DATA_DIR
WEATHERS = ("dry", "rain", "storm")
METRICS = ("EQI_kgPU_d", "IQI_kgPU_d", "SP_sludge_for_disposal_kg_d", "AE_kWh_d", "PE_kWh_d",
           "ME_kWh_d", "OCI")
EFFLUENT_KEYS = ("S_NH", "S_NO", "N_tot", "TKN", "COD_tot", "BOD5", "TSS", "Q")
NOISY_METRICS = ("EQI_kgPU_d", "OCI", "SP_sludge_for_disposal_kg_d", "AE_kWh_d", "PE_kWh_d", "ME_kWh_d")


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


def run(refs_dir=DEFAULT_REFS, data_dir=DEFAULT_DATA, out_path=DATA_JSON, sim=None, sensors: bool = True) -> dict:
    """Compute every validation case and write the JSON; returns its content. ``sensors=False`` leaves out
    the cases with the BSM1 sensors (item 4), whose 8 runs take most of the time."""
    refs_dir, data_dir = Path(refs_dir), Path(data_dir)
    ref = json.loads((refs_dir / "bsm1_reference.json").read_text())
    sim = sim or Simulator()
    const = read_influent(data_dir / "constinfluent.ascii")
    x_ol = steady_state(sim, OPEN_LOOP, const.data[0])
    x_cl = steady_state(sim, DEFAULT_CLOSED_LOOP, const.data[0])
    out = {"meta": {"interpolation": sim.interpolation, "rtol": sim.rtol, "atol": sim.atol,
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
        section = sensor_section(Simulator(instrumentation=BSM1_OFFICIAL_NOISE),
                                 Simulator(instrumentation=BSM1_NOISE_FREE), data_dir, ref)
        for w in WEATHERS:
            out["closed_loop_performance"][w].update(section[w])
        out["meta"]["sensors"] = {"noisy": BSM1_OFFICIAL_NOISE.describe(), "noise_free": BSM1_NOISE_FREE.describe()}
    out["traces"] = traces
    out["influent_overlay"] = influent_overlay(data_dir)
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(out, indent=1))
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


def plot_influent(data: dict, out_path: Path) -> Path:
    ov = data["influent_overlay"]
    t = np.asarray(ov["t_d"])
    fig, axes = plt.subplots(3, 1, figsize=(12, 9), sharex=True)
    for ax, key, ylabel in ((axes[0], "Q", "Q [m3/d]"), (axes[1], "S_NH", "S_NH [g N/m3]"),
                            (axes[2], "X_S", "X_S [g COD/m3]")):
        for w, color in zip(WEATHERS, ("0.5", "tab:blue", "tab:red"), strict=True):
            ax.plot(t, ov[f"official_{w}_{key}"], color=color, lw=0.7,
                    label=f"official {w} file, days 7-14")
        ax.plot(t, ov[f"built_in_{key}"], color="k", lw=1.4, label="built-in: " + ", ".join(ov["built_in_days"]))
        ax.set_ylabel(ylabel)
    axes[0].legend(fontsize=8, loc="upper right")
    axes[0].set_title("Built-in influent (no files) against the official BSM1 influent files")
    axes[2].set_xlabel("time [d] (day 0 = first weekday; days 5-6 weekend)")
    fig.tight_layout()
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_path, dpi=120)
    plt.close(fig)
    return out_path


def leaves(node, path=""):
    """(path, leaf) for every {value, reference, rel_err} leaf below ``node``."""
    if isinstance(node, dict) and "rel_err" in node:
        yield path, node
    elif isinstance(node, dict):
        for k, v in node.items():
            yield from leaves(v, f"{path}.{k}" if path else k)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from leaves(v, f"{path}[{i}]")


def plot(in_path=DATA_JSON, out_path=FIGURE) -> Path:
    """Figure: simulated vs reference EQI/OCI per case, and the closed-loop traces."""
    data = json.loads(Path(in_path).read_text())
    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    cases = [(k, w) for k in ("open_loop_performance", "closed_loop_performance") for w in WEATHERS]
    labels = [f"{'OL' if k.startswith('open') else 'CL'} {w}" for k, w in cases]
    for ax, metric, unit in ((axes[0, 0], "EQI_kgPU_d", "kg PU/d"), (axes[0, 1], "OCI", "-")):
        sim_v = [data[k][w][metric]["value"] for k, w in cases]
        ref_v = [data[k][w][metric]["reference"] for k, w in cases]
        pos = np.arange(len(cases))
        ax.bar(pos - 0.2, ref_v, 0.4, label="BSM1 reference (Matlab)")
        ax.bar(pos + 0.2, sim_v, 0.4, label="wwtp-bench")
        for p, s, r in zip(pos, sim_v, ref_v, strict=True):
            ax.text(p, max(s, r) * 1.01, f"{100 * (s / r - 1):+.2f}%", ha="center", fontsize=8)
        ax.set_xticks(pos, labels)
        ax.set_ylabel(f"{metric.split('_')[0]} [{unit}]")
        ax.set_title(f"{metric.split('_')[0]}: days 7-14, simulated vs reference")
        ax.legend(loc="lower right", fontsize=8)
        ax.set_ylim(0, max(ref_v) * 1.12)
    for w in WEATHERS:
        tr = data["traces"][f"closed_loop_performance.{w}"]
        axes[1, 0].plot(tr["t_d"], tr["S_NH_e"], lw=0.8, label=w)
        axes[1, 1].plot(tr["t_d"], tr["Q_in"], lw=0.8, label=w)
    axes[1, 0].axhline(4.0, color="k", ls="--", lw=0.8, label="limit 4 g N/m3")
    axes[1, 0].set(xlabel="time in weather file [d]", ylabel="effluent S_NH [g N/m3]",
                   title="Closed loop (default PI): effluent ammonium")
    axes[1, 1].set(xlabel="time in weather file [d]", ylabel="influent Q [m3/d]",
                   title="Official influent flow of the three weather files")
    for ax in axes[1]:
        ax.axvspan(7, 14, color="0.9", zorder=0)
        ax.legend(fontsize=8)
    fig.tight_layout()
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_path, dpi=120)
    plt.close(fig)
    plot_influent(data, out_path.with_name("builtin_influent.png"))
    # beside the JSON it reads (reports/data/ for the command's default): a test's plot stays in its folder
    docs_table(Path(in_path).resolve().parent.parent, "bsm1_validation", validation_tables(data),
               "python -m experiments.bsm1_validation",
               notes=[f"Integrator: CVODES, rtol {data['meta']['rtol']:g}, atol {data['meta']['atol']:g}, influent "
                      f"read {data['meta']['interpolation']} between its samples. "
                      f"Protocol: {data['meta']['protocol']}."])
    return out_path


def validation_tables(data: dict) -> list:
    """The documentation's tables of the validation JSON: ours against the reference per case."""
    def cell(leaf_, digits=1):
        v, r = leaf_["value"], leaf_["reference"]
        return f"{v:.{digits}f} ({100 * (v / r - 1):+.3f} %)" if r else f"{v:.{digits}f}"

    def viol(case, k):
        v = case["violations"][k]["percent_of_time"]
        return f"{v['value']:.2f} / {v['reference']:.2f}"

    rows = []
    for key, name in (("open_loop_performance", "open loop"), ("closed_loop_performance", "closed loop")):
        for w in WEATHERS:
            c = data[key][w]
            rows.append([f"{name} {w}", cell(c["EQI_kgPU_d"]), cell(c["OCI"]), cell(c["SP_sludge_for_disposal_kg_d"]),
                         cell(c["AE_kWh_d"]), viol(c, "N_tot"), viol(c, "S_NH")])
    tables = [("Ideal sensors: ours (relative error against the official Matlab/Simulink BSM1)",
               ["case", "EQI [kg PU/d]", "OCI [-]", "SP [kg SS/d]", "AE [kWh/d]", "N_tot viol. [% ours / ref]",
                "S_NH viol. [% ours / ref]"], rows)]
    noisy = [[f"closed loop {w}"] + [cell(data["closed_loop_performance"][w]["default_with_sensor_noise"][m], d)
                                     for m, d in (("EQI_kgPU_d", 1), ("OCI", 1), ("SP_sludge_for_disposal_kg_d", 1),
                                                  ("AE_kWh_d", 2), ("PE_kWh_d", 2))]
             for w in WEATHERS if "default_with_sensor_noise" in data["closed_loop_performance"][w]]
    if noisy:
        tables.append(("The BSM1 sensors, KLa5 actuator and the official noise file (default_with_sensor_noise)",
                       ["case", "EQI [kg PU/d]", "OCI [-]", "SP [kg SS/d]", "AE [kWh/d]", "PE [kWh/d]"], noisy))
    return tables


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--refs", default=str(DEFAULT_REFS), help="folder with bsm1_reference.json")
    ap.add_argument("--data", default=str(DEFAULT_DATA), help="folder with the BSM1 influent files")
    args = ap.parse_args(argv)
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
    data = run(args.refs, args.data)
    fig = plot()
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
    print(f"wrote {shown(DATA_JSON)}, {shown(fig)} and {shown(fig.with_name('builtin_influent.png'))}")


if __name__ == "__main__":
    main()
