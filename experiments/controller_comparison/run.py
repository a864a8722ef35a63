"""Making the comparison into the store: the start states and trainings, the set-point sweep, every
(scenario, controller) run (``run``), and the NMPC's prediction check (``prediction_check``, stored
beside the runs as JSON under the key of everything it depends on)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.registry import ControllerContext, ControllerSpec
from plant.bsm1.evaluation import stream_samples, tkn
from plant.bsm1.simulator import PlantSetup
from plant.economics.cost import CostParameters, StepCost
from plant.inputs.influent import STEPS_PER_DAY
from plant.simulation.contract import Observation
from plant.simulation.loop import simulate
from plant.units.components import IDX

from ..core.errors import MissingRunError
from ..core.parallel import run_all
from ..core.paths import shown
from ..core.progress import step_weight
from ..core.runs import execute
from ..core.store import Store
from .settings import ComparisonSettings, PredictionCheck


def run(settings: ComparisonSettings, store: Store, *, workers: int | None = None, progress: bool = True,
        executor=None) -> dict:
    """Make everything the report needs that the store lacks; returns {(scenario, controller): path}.

    First the runs the others build on (pre-runs, trainings) with the set-point sweep, then the
    evaluated runs (longest first), then the prediction check."""
    first = settings.prerequisites() + (list(settings.sweep.runs().values()) if settings.sweep else [])
    run_all(store, first, workers=workers, executor=executor, progress=progress,
            label=f"controller_comparison: start states, training, sweep ({len(first)} runs)")
    runs = settings.runs()
    n_steps = {rs: rs.days * STEPS_PER_DAY * step_weight(rs) for rs in runs.values()}
    order = sorted(runs.values(), key=lambda rs: -n_steps[rs])
    paths = run_all(store, order, workers=workers, executor=executor, progress=progress,
                    weights={rs: step_weight(rs) for rs in order},
                    label=f"controller_comparison: evaluated windows ({len(order)} runs)")
    if settings.prediction is not None:
        prediction_check(settings, store)
    return {k: paths[rs] for k, rs in runs.items()}


def missing_runs(settings: ComparisonSettings, store: Store) -> list:
    """The (scenario, controller) keys whose run the store does not hold."""
    return [k for k, rs in settings.runs().items() if not store.has(rs)]


def load_results(settings: ComparisonSettings, store: Store, command: str = "") -> dict:
    """{(scenario, controller): SimulationResult} from the store: only runs made with exactly these
    settings (the store compares the stored settings). A missing run raises MissingRunError naming it
    and the command that makes it."""
    out, missing = {}, []
    for key, rs in settings.runs().items():
        res = store.load(rs)
        if res is None:
            missing.append(key)
        else:
            out[key] = res
    if missing:
        names = ", ".join(f"{s}/{c}" for s, c in missing[:6]) + (", ..." if len(missing) > 6 else "")
        raise MissingRunError(
            f"controller_comparison: {len(missing)} of {len(out) + len(missing)} runs are not in the store "
            f"{shown(store.root)} with these settings ({names}); make them with "
            f"{make_command(command)}")
    return out


def make_command(command: str) -> str:
    """``command``: the command line that makes the runs (the CLI passes its own, without --plot-only)."""
    return command or "python -m experiments.controller_comparison (the same options, without --plot-only)"


# ----------------------------------------------------------------------------- prediction check

@dataclass(frozen=True)
class PredictionCheckRun:
    """Everything the prediction check's numbers depend on (its store key)."""

    plant: PlantSetup
    cost: CostParameters
    nmpc: ControllerSpec
    check: PredictionCheck
    seed: int


def check_settings(settings: ComparisonSettings) -> PredictionCheckRun:
    return PredictionCheckRun(settings.plant, settings.cost, settings.nmpc_check_spec(), settings.prediction,
                              settings.seed)


def check_path(settings: ComparisonSettings, store: Store):
    """Where the prediction check of ``settings`` is stored."""
    return store.artifact_paths(check_settings(settings))[0]


def load_prediction_check(settings: ComparisonSettings, store: Store) -> dict | None:
    """The stored check of exactly these settings, or None."""
    found = store.load_artifact(check_settings(settings))
    return None if found is None else found[0]


def prediction_check(settings: ComparisonSettings, store: Store) -> dict:
    """The stored check, or the check computed and stored now: the NMPC (perfect forecast) plans at
    each time; the full plant follows each plan over one horizon; the prediction errors of the
    effluent S_NH and N_tot [g/m3] and of the cost over the horizon."""
    data = load_prediction_check(settings, store)
    if data is not None:
        return data
    pc = settings.prediction
    sim = settings.plant.simulator()
    inf = pc.scenario.source.influent()
    nmpc = settings.nmpc_check_spec().build(ControllerContext.of_run(sim, inf, settings.cost, settings.plant))
    s = nmpc.settings
    n_follow = int(round(s.horizon_d * STEPS_PER_DAY))
    per_move = int(round(s.move_d * STEPS_PER_DAY))
    rows = []
    for t in pc.times_d:
        xs = store.get_or_run(pc.state_run(settings.plant, t, settings.seed), execute, store=store).final_state
        k = int(round(t * STEPS_PER_DAY))  # the sample at t (the week's samples are at k / STEPS_PER_DAY d)
        obs = Observation(t, xs, inf.data[k], None if inf.weather is None else inf.weather[k], None)
        plan = nmpc.plan(obs)
        pred = nmpc.predicted(obs, plan)
        sps = np.repeat(plan["setpoints_g_m3"], per_move)[:n_follow]
        window = inf.slice(k, min(len(inf), k + n_follow + 1))  # simulate holds the last sample beyond
        res = simulate(sim, _Schedule(nmpc.base, sps), window, xs, n_steps=n_follow,
                       step_summary=StepCost(settings.cost))
        eff, _ = stream_samples(sim, res, 0, len(res.t_d))
        snh = eff[:, IDX["S_NH"]]
        ntot = tkn(eff, sim.params.asm1) + eff[:, IDX["S_NO"]]
        tt = pred["t_d"]
        real_snh, real_nt = np.interp(tt, res.t_d, snh), np.interp(tt, res.t_d, ntot)
        pred_cost = float(np.sum(np.diff(np.r_[t, tt]) * pred["cost_rate"]))
        real_cost = float(np.sum(res.trace("cost_EUR")))
        rows.append({"t_d": t, "solver": plan["status"],
                     "rmse_S_NH_g_m3": float(np.sqrt(np.mean((pred["S_NH_e"] - real_snh) ** 2))),
                     "rmse_N_tot_g_m3": float(np.sqrt(np.mean((pred["N_tot_e"] - real_nt) ** 2))),
                     "mean_S_NH_g_m3": float(real_snh.mean()), "mean_N_tot_g_m3": float(real_nt.mean()),
                     "predicted_cost_EUR": pred_cost, "realised_cost_EUR": real_cost,
                     "cost_rel_err": pred_cost / real_cost - 1})
    data = {"horizon_d": s.horizon_d, "scenario": pc.scenario.source.describe(), "rows": rows}
    store.save_artifact(check_settings(settings), data)
    return data


class _Schedule:
    """Plays back a set-point per step (the full plant following an NMPC plan)."""

    name = "schedule"

    def __init__(self, base, setpoints):
        self.base, self.setpoints, self.k = base, list(setpoints), 0

    def reset(self, *, seed=None):
        self.k = 0

    def act(self, obs):
        sp = self.setpoints[min(self.k, len(self.setpoints) - 1)]
        self.k += 1
        return self.base.with_do_setpoint(sp), {}


__all__ = ["run", "load_results", "missing_runs", "prediction_check", "load_prediction_check", "check_settings",
           "MissingRunError", "PredictionCheckRun"]
