"""Four controllers on the same plant: fixed DO 2 g/m3, the operator, the trained ITPI agent and
the economic NMPC in each forecast mode.

    python -m experiments.controller_comparison [--data ../shared/data/bsm1] [--workers N]

Scenarios: the BSM1 dry, rain and storm weeks (7 dry days, then 7 days of the weather; evaluated
over days 7-14) and 28 days (days 400-428) of the two-year random-weather scenario of the ITPI
study (seed 0). Every controller starts the evaluated window from the same plant state: the
BSM1 default control (DO 2 g/m3) until day 7 for the weeks, the operator until day 400 for the
random window. The influent is built in; ``--data`` uses the official BSM1 weeks instead.
The ITPI agent is trained as in the study (90 days of instruction, then its own learning, on the
first 365 days of the random scenario) and frozen for the evaluation.

``run()`` caches every (scenario, controller) run under ``reports/data/controller_comparison/``
and resumes; ``plot()`` reads only the cache and writes the figures, the table and
``reports/controller_comparison.pdf`` (with the set-point check of ``experiments.setpoint_sweep``).
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "reports" / "data" / "controller_comparison"
FIG_DIR = ROOT / "reports" / "figures"
REPORT = ROOT / "reports" / "controller_comparison.pdf"
SCENARIOS = ("dry", "rain", "storm", "random")
CONTROLLERS = ("fixed_2.0", "operator", "itpi", "nmpc_perfect", "nmpc_diurnal", "nmpc_persistence")
RANDOM_WINDOW_D = (400, 428)
WEEK_EVAL_D = (7, 14)
ITPI_TRAIN_D = 365
STEPS_PER_DAY = 96
VERSION = 1


def label_of(c: str) -> str:
    return {"fixed_2.0": "fixed DO 2.0", "operator": "operator", "itpi": "ITPI (90 d, frozen)",
            "nmpc_perfect": "NMPC perfect", "nmpc_diurnal": "NMPC diurnal",
            "nmpc_persistence": "NMPC persistence"}[c]


def scenario_influent(scenario: str, data_dir: Path | None):
    """(influent, start of the evaluation [d], end [d]) of a scenario."""
    from plant.builtin_influent import builtin_influent
    from plant.influent import Influent, read_influent
    from plant.weather import weather_influent
    if scenario == "random":
        return weather_influent(RANDOM_WINDOW_D[1], seed=0), *RANDOM_WINDOW_D
    if scenario not in ("dry", "rain", "storm"):
        raise ValueError(f"controller_comparison: unknown scenario {scenario!r}; expected one of {SCENARIOS}")
    if data_dir is None:
        inf = builtin_influent(["dry"] * 7 + [scenario] * 7)
        labels = tuple("dry" if t < 7 else scenario for t in inf.t_d)
        return Influent(inf.t_d, inf.data, labels, source=f"built-in {scenario} week"), *WEEK_EVAL_D
    dry = read_influent(Path(data_dir) / "dryinfluent.ascii", weather="dry")
    week = read_influent(Path(data_dir) / f"{scenario}influent.ascii", weather=scenario)
    inf = Influent.concatenate([dry.slice(0, 7 * STEPS_PER_DAY), week.slice(7 * STEPS_PER_DAY, 14 * STEPS_PER_DAY + 1)],
                               source=f"official BSM1 {scenario} week")
    return inf, *WEEK_EVAL_D


def _start_state(sim, scenario, inf, t0, cache: Path | None = None):
    """The plant state at the start of the evaluation window (same for every controller); cached
    per scenario and influent source under ``cache`` so that each scenario's pre-run is done once."""
    path = None if cache is None else Path(cache) / f"start_{scenario}_{inf.source.replace(' ', '_')}.npy"
    if path is not None and path.exists():
        x = np.load(path)
        if x.shape == (sim.f.size1_in(0),) and np.all(np.isfinite(x)):
            return x
    x = _pre_run(sim, scenario, inf, t0)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp.npy")
        np.save(tmp, x)
        tmp.replace(path)
    return x


def _pre_run(sim, scenario, inf, t0):
    from controllers.base import FixedOperation
    from controllers.operator import Operator
    from plant.simulate import simulate
    from plant.steady_state import steady_state
    from plant.system import DEFAULT_CLOSED_LOOP
    op = DEFAULT_CLOSED_LOOP if scenario != "random" else DEFAULT_CLOSED_LOOP.with_do_setpoint(1.2)
    xs = steady_state(sim, op, inf.data[:7 * STEPS_PER_DAY].mean(axis=0))
    ctrl = FixedOperation(DEFAULT_CLOSED_LOOP) if scenario != "random" else Operator()
    res = simulate(sim, ctrl, inf.slice(0, int(t0 * STEPS_PER_DAY) + 1), xs)
    return res.final_state


def trained_itpi(sim, cache: Path = CACHE):
    """The ITPI agent after 90 days of instruction and its own learning up to day 365, frozen."""
    from controllers.itpi import ITPIAgent, ITPISettings
    from plant.cost import StepCost
    from plant.simulate import simulate
    from plant.steady_state import steady_state
    from plant.system import DEFAULT_CLOSED_LOOP
    from plant.weather import weather_influent
    path = Path(cache) / "itpi_weights.npy"
    agent = ITPIAgent(ITPISettings(instruction_time_d=90.0))
    if path.exists():
        agent.weights = np.load(path)
    else:
        inf = weather_influent(ITPI_TRAIN_D, seed=0)
        xs = steady_state(sim, DEFAULT_CLOSED_LOOP.with_do_setpoint(1.2), inf.data[:7 * STEPS_PER_DAY].mean(axis=0))
        simulate(sim, agent, inf, xs, step_summary=StepCost(), seed=0)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.save(path, agent.weights)
    return agent.frozen("ITPI (90 d, frozen)")


def make_controller(name: str, sim, inf, cache: Path = CACHE):
    from controllers.base import FixedOperation
    from controllers.nmpc import EconomicNMPC, NMPCSettings, make_forecast
    from controllers.operator import Operator
    from plant.system import DEFAULT_CLOSED_LOOP
    if name == "fixed_2.0":
        return FixedOperation(DEFAULT_CLOSED_LOOP, name="fixed DO 2.0")
    if name == "operator":
        return Operator()
    if name == "itpi":
        return trained_itpi(sim, cache)
    if name.startswith("nmpc_"):
        mode = name[5:]
        return EconomicNMPC(sim.model, NMPCSettings(forecast=mode), forecast=make_forecast(mode, inf))
    raise ValueError(f"controller_comparison: unknown controller {name!r}; expected one of {CONTROLLERS}")


def cache_path(cache: Path, scenario: str, controller: str) -> Path:
    return Path(cache) / f"{scenario}_{controller}.npz"


def load_run(path: Path, data_source: str) -> dict | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            if meta.get("version") != VERSION or meta.get("data") != data_source:
                return None
            out = {k: z[k] for k in z.files if k != "meta"}
    except (OSError, KeyError, ValueError, EOFError):
        return None
    out["meta"] = meta
    return out


def run_one(scenario: str, controller: str, data_dir: str | None, cache: Path = CACHE, progress_queue=None) -> Path:
    from plant.components import reactor_index
    from plant.cost import StepCost
    from plant.simulate import evaluate, simulate
    from plant.system import Simulator
    sim = Simulator()
    inf, t0, t1 = scenario_influent(scenario, Path(data_dir) if data_dir else None)
    x0 = _start_state(sim, scenario, inf, t0, cache)
    window = inf.slice(int(t0 * STEPS_PER_DAY), int(t1 * STEPS_PER_DAY) + 1)
    ctrl = make_controller(controller, sim, window if controller == "nmpc_perfect" else inf, cache)
    sc = StepCost(record=True)

    def summary(*a):
        out = sc(*a)
        if progress_queue is not None and len(sc) % STEPS_PER_DAY == 0:
            progress_queue.put(((scenario, controller), len(sc)))
        return out

    res = simulate(sim, ctrl, window, x0, step_summary=summary, seed=0, n_steps=int((t1 - t0) * STEPS_PER_DAY))
    ev = evaluate(sim, res, res.t_d[0], res.t_d[-1])
    c = sc.recorded()
    infos = res.infos
    meta = {"version": VERSION, "data": data_dir or "built-in", "scenario": scenario, "controller": controller,
            "label": label_of(controller), "t0_d": t0, "t1_d": t1, "influent": window.source,
            "EQI_kgPU_d": ev["EQI_kgPU_d"], "OCI": ev["OCI"],
            "violations_percent": {k: v["percent_of_time"] for k, v in ev["violations"].items()},
            "n_fallbacks": int(getattr(ctrl, "n_fallbacks", 0)),
            "failures": [list(map(str, f)) for f in getattr(ctrl, "failures", [])][:50]}
    path = cache_path(cache, scenario, controller)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(
        tmp, meta=np.array(json.dumps(meta)), t_d=res.t_d[:-1], cost=c, DO_setpoint=res.operations[:-1, 10],
        S_O5=res.states[:-1, reactor_index(5, "S_O")], S_NH5=res.states[:-1, reactor_index(5, "S_NH")],
        KLa5=res.inputs[:-1, 7], decision_time_s=infos.get("decision_time_s", np.full(len(c), np.nan)),
        solve_time_s=infos.get("solve_time_s", np.full(len(c), np.nan)),
        iterations=infos.get("iterations", np.full(len(c), np.nan)),
        fallback=infos.get("fallback", np.zeros(len(c))))
    tmp.replace(path)
    return path


def run(scenarios=SCENARIOS, controllers=CONTROLLERS, data_dir: str | None = None, cache: Path = CACHE,
        workers: int | None = None, progress: bool = True) -> dict:
    from plant.system import Simulator

    from .parallel import run_jobs
    for s in scenarios:
        if s not in SCENARIOS:
            raise ValueError(f"controller_comparison: unknown scenario {s!r}; expected one of {SCENARIOS}")
    for c in controllers:
        if c not in CONTROLLERS:
            raise ValueError(f"controller_comparison: unknown controller {c!r}; expected one of {CONTROLLERS}")
    if "itpi" in controllers:
        trained_itpi(Simulator(), cache)  # train once, before the workers need it
    jobs = [(s, c) for s in scenarios for c in controllers]
    source = data_dir or "built-in"
    done = {j: cache_path(cache, *j) for j in jobs if load_run(cache_path(cache, *j), source) is not None}
    todo = sorted((j for j in jobs if j not in done), key=lambda j: (not j[1].startswith("nmpc"), j[0] != "random"))
    days = {s: (RANDOM_WINDOW_D[1] - RANDOM_WINDOW_D[0]) if s == "random" else (WEEK_EVAL_D[1] - WEEK_EVAL_D[0])
            for s in SCENARIOS}
    # the NMPC decides ~100x slower than the others: weigh its steps so that the ETA means something
    steps = {j: days[j[0]] * STEPS_PER_DAY for j in todo}
    weights = {j: 100.0 if j[1].startswith("nmpc") else 1.0 for j in todo}
    done.update(run_jobs(_RunOne(data_dir, cache), todo, steps, workers=workers, progress=progress,
                         weights=weights, label=f"controller_comparison: {len(todo)} runs ({len(done)} cached)"))
    return done


class _RunOne:
    def __init__(self, data_dir, cache):
        self.data_dir, self.cache = data_dir, cache

    def __call__(self, scenario, controller, progress_queue=None):
        return run_one(scenario, controller, self.data_dir, self.cache, progress_queue)


# ----------------------------------------------------------------------------- prediction check

class _Schedule:
    """Plays back a set-point per step (for checking the NMPC's prediction on the full plant)."""

    name = "schedule"

    def __init__(self, base, setpoints):
        self.base, self.setpoints, self.k = base, list(setpoints), 0

    def reset(self, *, seed=None):
        self.k = 0

    def act(self, obs):
        sp = self.setpoints[min(self.k, len(self.setpoints) - 1)]
        self.k += 1
        return self.base.with_do_setpoint(sp), {}


def prediction_check(sim, times_d=(7.25, 8.0, 9.5, 10.75), scenario: str = "rain") -> dict:
    """NMPC (perfect forecast) plans at a few times of a week; the full plant follows each plan for
    24 h with its DO loop; returns the prediction errors of effluent S_NH, N_tot and the 24-h cost."""
    from controllers.base import FixedOperation, Observation
    from controllers.nmpc import EconomicNMPC, NMPCSettings, PerfectForecast
    from plant.cost import StepCost
    from plant.evaluation import tkn
    from plant.simulate import simulate, stream_samples
    from plant.system import DEFAULT_CLOSED_LOOP
    from plant.components import IDX, N_COMP
    inf, t0, _ = scenario_influent(scenario, None)
    x0 = _start_state(sim, scenario, inf, t0)
    k0 = int(t0 * STEPS_PER_DAY)
    to_first = simulate(sim, FixedOperation(DEFAULT_CLOSED_LOOP), inf.slice(k0, int(max(times_d) * STEPS_PER_DAY) + 1), x0)
    nmpc = EconomicNMPC(sim.model, NMPCSettings(forecast="perfect"), forecast=PerfectForecast(inf))
    rows = []
    for t in times_d:
        k = int(round((t - t0) * STEPS_PER_DAY))
        xs = to_first.states[k]
        obs = Observation(t, xs, inf.data[k0 + k], None, None)
        plan = nmpc.plan(obs)
        pred = nmpc.predicted(obs, plan)
        sps = np.repeat(plan["setpoints_g_m3"], int(round(nmpc.settings.move_d * STEPS_PER_DAY)))[:STEPS_PER_DAY]
        sc = StepCost(record=True)
        window = inf.slice(k0 + k, k0 + k + STEPS_PER_DAY + 1)
        res = simulate(sim, _Schedule(DEFAULT_CLOSED_LOOP, sps), window, xs, step_summary=sc)
        costs = sc.recorded()[:, 3]
        eff, _ = stream_samples(sim, res, 0, len(res.t_d))
        snh = eff[:, IDX["S_NH"]]
        ntot = tkn(eff[:, :N_COMP], sim.params.asm1) + eff[:, IDX["S_NO"]]
        tt = pred["t_d"]
        real_snh, real_nt = np.interp(tt, res.t_d, snh), np.interp(tt, res.t_d, ntot)
        pred_cost = float(np.sum(np.diff(np.r_[t, tt]) * pred["cost_rate"]))
        rows.append({"t_d": t, "solver": plan["status"],
                     "rmse_S_NH_g_m3": float(np.sqrt(np.mean((pred["S_NH_e"] - real_snh) ** 2))),
                     "rmse_N_tot_g_m3": float(np.sqrt(np.mean((pred["N_tot_e"] - real_nt) ** 2))),
                     "mean_S_NH_g_m3": float(real_snh.mean()), "mean_N_tot_g_m3": float(real_nt.mean()),
                     "predicted_cost_EUR": pred_cost, "realised_cost_EUR": float(np.sum(costs)),
                     "cost_rel_err": pred_cost / float(np.sum(costs)) - 1})
    return {"scenario": scenario, "rows": rows}


# ----------------------------------------------------------------------------- figures and report

def load_all(cache: Path = CACHE, data_source: str = "built-in") -> dict:
    out = {}
    for s in SCENARIOS:
        for c in CONTROLLERS:
            r = load_run(cache_path(cache, s, c), data_source)
            if r is None:
                raise FileNotFoundError(f"controller_comparison: no valid cached run for scenario {s!r}, "
                                        f"controller {c!r} in {cache}; run python -m experiments.controller_comparison")
            out.setdefault(s, {})[c] = r
    return out


def summary_rows(runs: dict) -> list[dict]:
    rows = []
    for s, by in runs.items():
        for c, r in by.items():
            days = len(r["cost"]) / STEPS_PER_DAY
            tot = r["cost"].sum(axis=0) / days
            dt = r["solve_time_s"] if np.isfinite(r["solve_time_s"]).any() else r["decision_time_s"]
            m = r["meta"]
            rows.append({"scenario": s, "controller": c, "label": label_of(c), "days": days,
                         "cost_EUR_d": float(tot[3]), "energy_EUR_d": float(tot[0]), "sludge_EUR_d": float(tot[1]),
                         "fines_EUR_d": float(tot[2]), "OCI": m["OCI"], "EQI_kgPU_d": m["EQI_kgPU_d"],
                         "S_NH_violation_percent": m["violations_percent"]["S_NH"],
                         "N_tot_violation_percent": m["violations_percent"]["N_tot"],
                         "mean_KLa5_1_d": float(r["KLa5"].mean()), "mean_S_O5_g_m3": float(r["S_O5"].mean()),
                         "median_decision_ms": float(np.nanmedian(dt) * 1e3),
                         "p95_decision_ms": float(np.nanpercentile(dt, 95) * 1e3),
                         "fallbacks": int(m["n_fallbacks"])})
    return rows


def figure_cost_eqi(rows):
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(13, 5))
    width = 0.8 / len(CONTROLLERS)
    colors = plt.cm.tab10(np.arange(len(CONTROLLERS)))
    for k, c in enumerate(CONTROLLERS):
        cost, eqi = [], []
        for s in SCENARIOS:
            r = next(r for r in rows if r["scenario"] == s and r["controller"] == c)
            ref = next(r for r in rows if r["scenario"] == s and r["controller"] == "fixed_2.0")
            cost.append(100 * (r["cost_EUR_d"] / ref["cost_EUR_d"] - 1))
            eqi.append(100 * (r["EQI_kgPU_d"] / ref["EQI_kgPU_d"] - 1))
        x = np.arange(len(SCENARIOS)) + (k - (len(CONTROLLERS) - 1) / 2) * width
        axes[0].bar(x, cost, width, color=colors[k], label=label_of(c))
        axes[1].bar(x, eqi, width, color=colors[k], label=label_of(c))
    for ax, what in zip(axes, ("operation cost", "EQI")):
        ax.set_xticks(np.arange(len(SCENARIOS)), [f"{s} week" if s != "random" else "random 28 d" for s in SCENARIOS])
        ax.axhline(0, color="black", lw=0.8)
        ax.set_ylabel(f"{what} against fixed DO 2.0 [%]")
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Operation cost and effluent quality index (lower is better), relative to the BSM1 default DO 2 g/m3")
    fig.tight_layout()
    return fig


def figure_setpoints(runs, scenario="rain", days=(8.0, 10.0)):
    import matplotlib.pyplot as plt
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    colors = plt.cm.tab10(np.arange(len(CONTROLLERS)))
    for k, c in enumerate(CONTROLLERS):
        r = runs[scenario][c]
        m = (r["t_d"] >= days[0]) & (r["t_d"] < days[1])
        ax1.step(r["t_d"][m], r["DO_setpoint"][m], where="post", color=colors[k], lw=1.4, label=label_of(c))
        ax2.plot(r["t_d"][m], r["S_NH5"][m], color=colors[k], lw=1.2)
    ax1.set_ylabel("DO set-point, tank 5 [g O2/m3]")
    ax2.set_ylabel("NH4 (S_NH), tank 5 [g N/m3]")
    ax2.set_xlabel("time [d]")
    ax1.legend(fontsize=8, ncol=6, loc="lower center", bbox_to_anchor=(0.5, 1.0), frameon=False)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.suptitle(f"DO set-points of all controllers over two days of the {scenario} week")
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    return fig


def findings(rows, pred) -> list[str]:
    out = []
    for s in SCENARIOS:
        rs = sorted((r for r in rows if r["scenario"] == s), key=lambda r: r["cost_EUR_d"])
        ref = next(r for r in rs if r["controller"] == "operator")
        out.append(f"{s if s != 'random' else 'random 28 d'}: cheapest first: " + ", ".join(
            f"{r['label']} {r['cost_EUR_d']:.0f} EUR/d ({100 * (r['cost_EUR_d'] / ref['cost_EUR_d'] - 1):+.1f} % vs operator)"
            for r in rs) + ".")
    for c in ("nmpc_perfect", "nmpc_diurnal", "nmpc_persistence"):
        rs = [r for r in rows if r["controller"] == c]
        out.append(f"{label_of(c)}: decision time median {np.median([r['median_decision_ms'] for r in rs]):.0f} ms, "
                   f"worst 95th percentile {max(r['p95_decision_ms'] for r in rs):.0f} ms, fallbacks "
                   f"{sum(r['fallbacks'] for r in rs)} over {sum(int(r['days'] * STEPS_PER_DAY) for r in rs)} decisions.")
    for s in SCENARIOS:
        rs = {r["controller"]: r for r in rows if r["scenario"] == s}
        best_eqi = min(rs.values(), key=lambda r: r["EQI_kgPU_d"])
        out.append(f"{s}: best effluent quality (EQI) {best_eqi['label']} {best_eqi['EQI_kgPU_d']:.0f} kg PU/d; "
                   f"NMPC perfect {rs['nmpc_perfect']['EQI_kgPU_d']:.0f}, operator {rs['operator']['EQI_kgPU_d']:.0f}.")
    oci = {s: {r["controller"]: r["OCI"] for r in rows if r["scenario"] == s} for s in SCENARIOS}
    out.append("Where the NMPC loses: the BSM1 OCI (energy and sludge, no fines) against the operator: " + ", ".join(
        f"{s} {100 * (oci[s]['nmpc_perfect'] / oci[s]['operator'] - 1):+.1f} %" for s in SCENARIOS)
        + " (NMPC perfect): it buys its lower fines with aeration energy.")
    if pred:
        r = pred["rows"]
        out.append("NMPC prediction model against the full plant (24-h plans, perfect forecast, "
                   f"{pred['scenario']} week, {len(r)} plans): RMS error of the effluent S_NH "
                   f"{np.mean([x['rmse_S_NH_g_m3'] for x in r]):.2f} g/m3 (mean level "
                   f"{np.mean([x['mean_S_NH_g_m3'] for x in r]):.2f}), N_tot {np.mean([x['rmse_N_tot_g_m3'] for x in r]):.2f} "
                   f"g/m3 (mean {np.mean([x['mean_N_tot_g_m3'] for x in r]):.1f}); 24-h cost "
                   + ", ".join(f"{100 * x['cost_rel_err']:+.1f} %" for x in r) + ".")
    return out


def plot(cache: Path = CACHE, fig_dir: Path = FIG_DIR, report_path: Path = REPORT, data_source: str = "built-in") -> dict:
    from .report import PdfPages, add_figure_pages, git_commit, save_figure, table_page, text_page
    from . import setpoint_sweep
    runs = load_all(cache, data_source)
    rows = summary_rows(runs)
    (Path(cache) / "table.json").write_text(json.dumps(rows, indent=1))
    pred_path = Path(cache) / "prediction_check.json"
    pred = json.loads(pred_path.read_text()) if pred_path.exists() else None
    figs = {"controller_comparison_cost_eqi": figure_cost_eqi(rows),
            "controller_comparison_setpoints": figure_setpoints(runs)}
    try:
        figs["setpoint_sweep"] = setpoint_sweep.figure(setpoint_sweep.load())
        opt = {f: setpoint_sweep.optimal_setpoints(f) for f in setpoint_sweep.FORMS}
    except FileNotFoundError:
        opt = None
    outputs = {n: save_figure(f, fig_dir, n) for n, f in figs.items()}
    with PdfPages(report_path) as pdf:
        sweep_text = ([f"Cheapest constant set-point per weather ({f} cost): " + ", ".join(
            f"{w} {v:.3g} g/m3" for w, v in o.items()) + " (the paper: dry 1.20, rain 1.85, storm 1.50)."
            for f, o in opt.items()] if opt else ["Set-point sweep not run (python -m experiments.setpoint_sweep)."])
        text_page(pdf, "Controller comparison: fixed, operator, ITPI, economic NMPC", [
            ("Set-up", [
                f"Scenarios: {data_source} dry, rain and storm weeks (days 7-14 evaluated) and days {RANDOM_WINDOW_D[0]}-"
                f"{RANDOM_WINDOW_D[1]} of the ITPI study's random weather (seed 0). Each controller starts the window "
                "from the same plant state. Cost: the consistent form of plant/cost.py.",
                "ITPI: 90 days of instruction, then its own learning up to day 365 of the random scenario, then frozen "
                "(greedy, no learning). It does not see the weather; the operator does.",
                "NMPC: 24-h horizon, 1-h set-point moves in [0.5, 3] g/m3, decision every 15 min, reduced prediction model "
                "(controllers/nmpc.py docstring), Radau collocation (degree 2, 1-h elements), IPOPT warm-started; "
                "forecasts: perfect, the dry-weather diurnal profile, persistence; state from the plant (oracle).",
                f"Built from commit {git_commit()}."]),
            ("Set-point check", sweep_text),
            ("Where each controller wins and loses", findings(rows, pred))], fontsize=8.8, width_chars=104)
        cols = ["scenario", "controller", "cost\n[EUR/d]", "energy\n[EUR/d]", "fines\n[EUR/d]", "OCI", "EQI\n[kg PU/d]",
                "S_NH > 4\n[% time]", "N_tot > 18\n[% time]", "KLa5\n[1/d]", "S_O,5\n[g/m3]", "decision\nmedian [ms]",
                "decision\np95 [ms]", "fall-\nbacks"]
        body = [[r["scenario"], r["label"], f"{r['cost_EUR_d']:.0f}", f"{r['energy_EUR_d']:.0f}", f"{r['fines_EUR_d']:.0f}",
                 f"{r['OCI']:.0f}", f"{r['EQI_kgPU_d']:.0f}", f"{r['S_NH_violation_percent']:.1f}",
                 f"{r['N_tot_violation_percent']:.1f}", f"{r['mean_KLa5_1_d']:.0f}", f"{r['mean_S_O5_g_m3']:.2f}",
                 f"{r['median_decision_ms']:.3g}", f"{r['p95_decision_ms']:.3g}", str(r["fallbacks"])] for r in rows]
        per_page = 2 * len(CONTROLLERS)
        for k in range(0, len(body), per_page):
            table_page(pdf, "Per scenario: cost, quality, computation", cols, body[k:k + per_page], fontsize=7.2,
                       col_widths=[0.07, 0.13] + [0.0657] * 12,
                       notes=["Costs are means per day over the evaluated window; OCI, EQI and violations as BSM1 "
                              "over the window.",
                              "Decision time: the NMPC's IPOPT solve, the other controllers' whole decision."])
        add_figure_pages(pdf, figs)
    outputs["report"] = report_path
    return outputs


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help="folder with the official BSM1 weeks (default: built-in influent)")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--plot-only", action="store_true")
    args = ap.parse_args(argv)
    source = args.data or "built-in"
    if not args.plot_only:
        run(data_dir=args.data, workers=args.workers)
        from plant.system import Simulator
        path = CACHE / "prediction_check.json"
        if not path.exists():
            path.write_text(json.dumps(prediction_check(Simulator()), indent=1))
    for name, p in plot(data_source=source).items():
        for q in (p if isinstance(p, list) else [p]):
            print(f"{name}: {Path(q).relative_to(ROOT)}")


if __name__ == "__main__":
    main()


__all__ = ["run", "run_one", "SCENARIOS", "CONTROLLERS", "scenario_influent", "trained_itpi"]
