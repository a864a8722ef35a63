"""The set-point sweep, shared by the studies that show it (the set-point sweep study and the
controller comparison): is 1.20 / 1.85 / 1.50 g/m3 (dry / rain / storm) the cheapest DO set-point?

For each weather, a constant DO set-point of tank 5 from 0.5 to 3.0 g/m3 on the BSM1 week of that
weather (7 dry days, then days 7-14 of the weather; built in, or the official files with
``--data``), from the steady state at that set-point; operation cost over days 7-14 in each cost
form (``plant.economics.cost.COST_FORMS``: consistent and the ITPI authors' two). Every (weather, set-point,
cost form) is one ``RunSettings``
in the store of the study that shows it (``experiments.core.store``), made by ``run()``; ``load()`` reads them
back, ``figure()`` draws them. ``optimal_setpoints(form, data)`` returns the optimum per weather, for
``Operator(optimal_setpoints(...))``.
"""
from __future__ import annotations

import shlex
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from controllers.operator import PAPER_SETPOINTS
from controllers.registry import spec
from plant.bsm1.simulator import PlantSetup
from plant.economics.cost import COST_FORMS, CostParameters
from plant.inputs.influent import STEPS_PER_DAY, WEATHERS
from plant.inputs.scenarios import WeatherWeek

from ..core.pages import plt
from ..core.parallel import run_all
from ..core.paths import shown
from ..core.runs import RunSettings, SteadyStart
from ..core.store import Store

SETPOINTS_G_M3 = tuple(float(x) for x in np.round(np.arange(0.5, 3.0001, 0.125), 3))
FORMS = tuple(COST_FORMS)
TERMS = (("energy_EUR_d", "energy_EUR"), ("sludge_EUR_d", "sludge_EUR"), ("fines_EUR_d", "fines_EUR"),
         ("total_EUR_d", "cost_EUR"))
"""(the sweep's per-day term, the run's per-step cost term it sums)."""


def form_costs(cost: CostParameters | None = None) -> tuple:
    """((form name, CostParameters), ...): ``cost`` under its form's name and the other forms'
    default parameters, so that the sweep shows every cost form."""
    cost = cost or CostParameters()
    return tuple((f, cost if f == cost.form else CostParameters.of_form(f)) for f in FORMS)


@dataclass(frozen=True)
class SweepSettings:
    """The set-point sweep. Each (week, set-point, cost) run starts from the steady state at its set-point
    on the mean influent of the first ``start_mean_days``.

    Attributes:
        plant: The plant (``PlantSetup``).
        weeks: The ``WeatherWeek`` scenarios swept (their data source is part of them).
        setpoints_g_m3: The constant DO set-points of tank 5 [g O2/m3].
        costs: ((form name, ``CostParameters``), ...).
        eval_from_d: The cost is averaged from this time to the end of the week [d].
        start_mean_days: The days of influent the start's steady state averages [d].
    """

    plant: PlantSetup = PlantSetup()
    weeks: tuple = tuple(WeatherWeek(w) for w in WEATHERS)
    setpoints_g_m3: tuple = SETPOINTS_G_M3
    costs: tuple = form_costs()
    eval_from_d: float = 7.0
    start_mean_days: float = 7.0

    def __post_init__(self):
        if not self.weeks or not all(isinstance(w, WeatherWeek) for w in self.weeks):
            raise ValueError(f"SweepSettings.weeks must be WeatherWeek scenarios, got {self.weeks!r}")
        if len({w.weather for w in self.weeks}) != len(self.weeks):
            raise ValueError(f"SweepSettings.weeks: one week per weather, got {[w.weather for w in self.weeks]}")
        sps = self.setpoints_g_m3
        if len(sps) < 2 or not all(isinstance(x, (int, float)) and 0 < x <= 8 for x in sps):
            raise ValueError(f"SweepSettings.setpoints_g_m3 must be at least 2 set-points in (0, 8] g O2/m3, "
                             f"got {sps!r}")
        names = [n for n, _ in self.costs]
        if not names or len(set(names)) != len(names) or not all(isinstance(c, CostParameters)
                                                               for _, c in self.costs):
            raise ValueError(f"SweepSettings.costs must be ((unique name, CostParameters), ...), got {names!r}")
        if not 0 <= self.eval_from_d < 14:
            raise ValueError(f"SweepSettings.eval_from_d must be in [0, 14) d, got {self.eval_from_d!r}")

    @property
    def weathers(self) -> tuple:
        return tuple(w.weather for w in self.weeks)

    @property
    def forms(self) -> tuple:
        return tuple(n for n, _ in self.costs)

    def run_settings(self, weather: str, setpoint: float, form: str) -> RunSettings:
        week = {w.weather: w for w in self.weeks}[weather]
        cost = dict(self.costs)[form]
        return RunSettings(self.plant, week, spec("fixed", do_setpoint_g_m3=float(setpoint)), cost,
                           SteadyStart(float(setpoint), self.start_mean_days), traces=(),
                           label=f"sweep-{weather}-{float(setpoint):.3f}-{form}")

    def runs(self) -> dict:
        """{(weather, set-point, form): RunSettings} of every point of the sweep."""
        return {(w, sp, f): self.run_settings(w, sp, f)
                for w in self.weathers for sp in self.setpoints_g_m3 for f in self.forms}


def sweep_settings(data: str | Path | None = None, weathers=WEATHERS, *, plant: PlantSetup | None = None,
                   setpoints=SETPOINTS_G_M3, cost: CostParameters | None = None) -> SweepSettings:
    """The sweep on the built-in weeks, or on the official files in ``data`` (each file's content is
    hashed now: a missing file is a FileNotFoundError naming it); ``plant`` default ``PlantSetup()``,
    ``cost`` (with the other form) default ``CostParameters()``."""
    unknown = [w for w in weathers if w not in WEATHERS]
    if unknown:
        raise ValueError(f"setpoint_sweep: unknown weather {unknown}; expected some of {list(WEATHERS)}")
    official = None if data is None else str(data)
    return SweepSettings(plant=plant or PlantSetup(), weeks=tuple(WeatherWeek(w, official) for w in weathers),
                         setpoints_g_m3=tuple(float(x) for x in setpoints), costs=form_costs(cost))


def point_costs(res, eval_from_d: float) -> dict:
    """Mean cost terms [EUR/d] of a stored sweep run over t >= eval_from_d."""
    t = res.t_d[:-1]  # the start of each step
    m = t >= eval_from_d - 1e-9
    days = m.sum() / STEPS_PER_DAY
    return {term: float(np.sum(res.steps[step][m]) / days) for term, step in TERMS}


def run(settings: SweepSettings, store: Store, *, workers: int | None = None, progress: bool = True,
        executor=None) -> dict:
    """Make every run of the sweep the store lacks (on ``executor`` if given, e.g. a Dask cluster's);
    returns the sweep (``load``)."""
    runs = settings.runs()
    run_all(store, list(runs.values()), workers=workers, progress=progress, executor=executor,
            label=f"setpoint_sweep ({len(runs)} runs)")
    return load(settings, store)


def load(settings: SweepSettings, store: Store, command: str = "") -> dict:
    """The sweep from the store: {'setpoints_g_m3', 'weathers', 'forms', 'eval_d', 'results':
    {weather: [{form: {energy_EUR_d, sludge_EUR_d, fines_EUR_d, total_EUR_d}} per set-point]},
    'run_settings': {(weather, set-point, form): RunSettings}}. Missing runs: FileNotFoundError naming
    them and the command that makes them."""
    runs = settings.runs()
    loaded = {k: store.load(rs) for k, rs in runs.items()}
    missing = [k for k, r in loaded.items() if r is None]
    if missing:
        names = ", ".join(f"{w} {sp:g} g/m3 ({f})" for w, sp, f in missing[:4]) + (", ..." if len(missing) > 4 else "")
        command = command or f"python -m experiments.setpoint_sweep --store {shlex.quote(shown(store.root))}"
        raise FileNotFoundError(
            f"setpoint_sweep: {len(missing)} of {len(runs)} sweep runs are not in the store {shown(store.root)} "
            f"({names}); make them with {command}")
    any_run = next(iter(loaded.values()))
    out = {"setpoints_g_m3": list(settings.setpoints_g_m3), "weathers": list(settings.weathers),
           "forms": list(settings.forms), "eval_d": (settings.eval_from_d, round(float(any_run.t_d[-1]), 6)),
           "results": {w: [{f: point_costs(loaded[(w, sp, f)], settings.eval_from_d) for f in settings.forms}
                           for sp in settings.setpoints_g_m3] for w in settings.weathers},
           "run_settings": runs}
    return out


def optimal_setpoints(form: str, data: dict) -> dict:
    """{weather: the swept set-point with the lowest total cost [g/m3]} of ``data`` (``load``)."""
    forms = data.get("forms", FORMS)
    if form not in forms:
        raise ValueError(f"setpoint_sweep: cost form {form!r} unknown; expected one of {list(forms)}")
    sps = np.array(data["setpoints_g_m3"])
    return {w: float(sps[int(np.argmin([r[form]["total_EUR_d"] for r in rows]))])
            for w, rows in data["results"].items()}


def figure(data: dict):
    """Cost terms against the set-point, one panel per (cost form, weather)."""
    paper = PAPER_SETPOINTS.setpoints_g_m3
    sps = np.array(data["setpoints_g_m3"])
    weathers, forms = list(data["results"]), list(data.get("forms", FORMS))
    a, b = data.get("eval_d", (7.0, 14.0))
    size = (max(9.0, 4.4 * len(weathers) + 0.4), 3.75 * len(forms))
    fig, axes = plt.subplots(len(forms), len(weathers), figsize=size, sharex=True, squeeze=False)
    for j, w in enumerate(weathers):
        for i, f in enumerate(forms):
            ax = axes[i, j]
            rows = data["results"][w]
            total = np.array([r[f]["total_EUR_d"] for r in rows])
            ax.plot(sps, total, "k-o", ms=3, label="total")
            for key, c in (("energy_EUR_d", "#1f77b4"), ("fines_EUR_d", "#d62728"), ("sludge_EUR_d", "#8c564b")):
                v = np.array([r[f][key] for r in rows])
                ax.plot(sps, v - v.min() + total.min(), color=c, lw=1, label=f"{key.split('_')[0]} (shifted)")
            k = int(np.argmin(total))
            ax.axvline(sps[k], color="#2ca02c", lw=1.5, label=f"optimum {sps[k]:.3g} g/m3")
            ax.axvline(paper[w], color="black", ls="--", lw=1, label=f"paper {paper[w]:.2f} g/m3")
            ax.set_title(f"{w}, {f} cost form", fontsize=10)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
            if j == 0:
                ax.set_ylabel(f"cost, days {a:g}-{b:g} [EUR/d]")
            if i == len(forms) - 1:
                ax.set_xlabel("constant DO set-point, tank 5 [g O2/m3]")
    fig.suptitle("Operation cost against a constant DO set-point (terms shifted to the total's minimum)")
    fig.tight_layout()
    return fig


__all__ = ["SweepSettings", "sweep_settings", "form_costs", "run", "load", "optimal_setpoints", "figure",
           "point_costs", "SETPOINTS_G_M3", "WEATHERS", "FORMS"]
