"""The BSM2 open loop in time against the ring test's OL sheet: 609 days of the dynamic influent from
the steady state of the constant influent, evaluated over days 245-609.

The run is stored in the store every study uses (``experiments.core.store``), under the key of its
settings (the days, the integration, the influent files' hashes) and of the plant's code, and is
reused only for exactly those (``load_or_run``).

Tolerance: the indices of a 609-day run are compared with MATLAB's within ``DYNAMIC_RELTOL``
(1e-3 relative, the target the issue sets for EQI, OCI and the energy terms; the platforms differ by
2e-4 in EQI and 7e-4 in sludge production) or MATLAB's printed half unit, whichever is larger; the
platforms' range is reported beside.
"""
from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass, field

import numpy as np

from experiments.core.store import Store
from plant.bsm2.evaluation import dynamic_performance
from plant.bsm2.influent import CONSTANT, DYNAMIC, read_bsm2_influent
from plant.bsm2.parameters import BSM2_CARBON, BSM2_LINE
from plant.bsm2.simulation import BSM2_REFERENCE_SOLVER, Samples, check_solver, integrate
from plant.bsm2.steady_state import plant_steady_state, state_of
from plant.bsm2.system import build_bsm2_model
from plant.simulation.solver import SolverSettings

from .reference import REFERENCE_PLATFORM, read_indices
from .run import PERFORMANCE_NAMES, spread

OPEN_LOOP_SHEET = "bsm2_ol_1_year.csv"
DYNAMIC_RELTOL = 1e-3
EXTRA_NAMES = {
    "Effluent average SNH concentration (limit = 4 g N/m3)": "effluent_S_NH_g_m3",
    "Effluent average SNO concentration": "effluent_S_NO_g_m3",
    "95% percentile of effluent SNH (Ammonia95)": "SNH95_g_m3",
    "95% percentile of effluent total N (TN95)": "TN95_g_m3",
    "95% percentile of effluent TSS (TSS95)": "TSS95_g_m3",
    "total N limit violated, % of total evaluation time": "N_tot_violation_percent",
    "ammonia limit violated, % of total evaluation time": "S_NH_violation_percent",
    "TSS limit violated, % of total evaluation time": "TSS_violation_percent",
}


# The sludge production counted as its disposal flow alone (without the change of the solids held in
# the plant), compared with the same rows: the ring test's platforms count that inventory otherwise.
FLOW_ONLY = {"Average sludge production for disposal per day": "SP_disposal_flow_kgSS_d",
             "Total Operational Cost Index (OCI)": "OCI_SP_flow_only"}


def influent_files() -> tuple:
    """((name, SHA-256), ...) of the influent files the open loop reads (its steady state's and its run's)."""
    return tuple((p.name, hashlib.sha256(p.read_bytes()).hexdigest()) for p in (CONSTANT, DYNAMIC))


@dataclass(frozen=True)
class OpenLoopSettings:
    """The open-loop run.

    Attributes:
        days: Simulated days of the dynamic influent [d] (609: the whole file).
        t_start_d: Start of the evaluation [d].
        solver: How the plant is integrated (IDAS at ``rtol``, ``atol``, ``linear_solver``;
            ``plant.bsm2.simulation.BSM2_REFERENCE_SOLVER``).
        influent: The influent files' names and SHA-256 (``influent_files``), so that a changed file
            makes the run again.
    """

    days: float = 609.0
    t_start_d: float = 245.0
    solver: SolverSettings = BSM2_REFERENCE_SOLVER
    influent: tuple = field(default_factory=influent_files)

    def __post_init__(self):
        if not 1.0 / 96 <= self.days <= 609.0:
            raise ValueError(f"OpenLoopSettings.days must be within 1/96..609 d, got {self.days!r}")
        if not 0 <= self.t_start_d < self.days:
            raise ValueError(f"OpenLoopSettings.t_start_d must be within [0, days), got {self.t_start_d!r}")
        check_solver(self.solver)

    def label(self) -> str:
        return "bsm2_open_loop"


SAMPLE_FIELDS = tuple(f.name for f in dataclasses.fields(Samples))


def run_open_loop(settings: OpenLoopSettings, progress=None) -> Samples:
    """The 609-day (``settings.days``) open loop from the steady state of the constant influent."""
    ss = plant_steady_state(read_bsm2_influent(CONSTANT).row(0))
    x0, z0 = state_of(ss)
    dyn = read_bsm2_influent(DYNAMIC)
    n = int(round(settings.days * 96)) + 1
    rows = np.column_stack([dyn.influent.data[:n, :13], dyn.influent.data[:n, 13], dyn.T_C[:n]])
    return integrate(build_bsm2_model(), rows, dyn.influent.t_d[:n], x0, z0, solver=settings.solver,
                     progress=progress)


def load_or_run(settings: OpenLoopSettings, store: Store, progress=None) -> Samples:
    """The stored run of exactly ``settings`` (and this plant code), or a new one, stored."""
    found = store.load_artifact(settings)
    if found is not None and set(found[1]) == set(SAMPLE_FIELDS):
        return Samples(**found[1])
    samples = run_open_loop(settings, progress)
    store.save_artifact(settings, {"days": settings.days}, {k: getattr(samples, k) for k in SAMPLE_FIELDS})
    return samples


def compare_open_loop(samples: Samples, settings: OpenLoopSettings) -> dict:
    """Every index of the OL sheet that the run gives, against MATLAB, with the platforms beside."""
    carbon = BSM2_CARBON
    perf = dynamic_performance(samples, BSM2_LINE, carbon_kgCOD_d=carbon.Q_m3_d * carbon.COD_g_m3 / 1000.0,
                               V_digester_m3=3400.0, t_start_d=settings.t_start_d, t_end_d=settings.days)
    sheet = read_indices(OPEN_LOOP_SHEET)
    records = []
    pairs = list({**PERFORMANCE_NAMES, **EXTRA_NAMES}.items()) + list(FLOW_ONLY.items())
    for variable, name in pairs:
        row = sheet.get(variable)
        if row is None or name not in perf or REFERENCE_PLATFORM not in row.values:
            continue
        ref = row.values[REFERENCE_PLATFORM]
        ours = perf[name]
        err = abs(ours - ref.value)
        tol = max(ref.half_unit, DYNAMIC_RELTOL * abs(ref.value)) * (1 + 1e-9) + 1e-12
        rng, outliers = spread(row.values)
        records.append({"name": name, "table": "PERFORMANCE (BSM2 OL 1 YEAR)", "unit": row.unit, "value": ours,
                        "matlab": ref.value, "abs_err": err,
                        "rel_err": err / abs(ref.value) if ref.value else None, "tolerance": tol,
                        "within": err <= tol, "platforms": {pl: v.value for pl, v in row.values.items()},
                        "platform_range": rng, "outliers": outliers, "misprint": None,
                        "within_platform_range": bool(err <= rng) if rng == rng else None, "where": row.where})
    return {"unit": "open_loop", "input": f"the 609-day influent from the steady state, days {settings.t_start_d:g}-"
                                         f"{settings.days:g}", "outputs": [OPEN_LOOP_SHEET], "records": records,
            "all_within_tolerance": all(r["within"] for r in records), "west_inputs_from_matlab": []}
