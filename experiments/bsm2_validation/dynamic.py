"""The BSM2 open loop in time against the ring test's OL sheet: 609 days of the dynamic influent from
the steady state of the constant influent, evaluated over days 245-609.

The run is stored under the hash of its settings and of the source of every plant module it runs,
with its settings inside the file, and is reused only for exactly those (``load_or_run``).

Tolerance: the indices of a 609-day run are compared with MATLAB's within ``DYNAMIC_RELTOL``
(1e-3 relative, the target the issue sets for EQI, OCI and the energy terms; the platforms differ by
2e-4 in EQI and 7e-4 in sludge production) or MATLAB's printed half unit, whichever is larger; the
platforms' range is reported beside.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from plant.bsm2 import BSM2_LINE, CarbonDosing, plant_steady_state
from plant.bsm2_dynamic import Samples, build_bsm2_model, simulate, state_of
from plant.bsm2_evaluation import dynamic_performance
from plant.bsm2_influent import CONSTANT, DYNAMIC, read_bsm2_influent

from .reference import REFERENCE_PLATFORM, read_indices
from .run import PERFORMANCE_NAMES, spread

OPEN_LOOP_SHEET = "bsm2_ol_1_year.csv"
DYNAMIC_RELTOL = 1e-3
PLANT_SOURCES = ("adm1.py", "digester.py", "interfaces.py", "primary.py", "separators.py", "temperature.py",
                 "bsm2.py", "bsm2_dynamic.py", "model.py", "bsm2_influent.py")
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


@dataclass(frozen=True)
class OpenLoopSettings:
    """The open-loop run.

    Attributes:
        days: Simulated days of the dynamic influent [d] (609: the whole file).
        t_start_d: Start of the evaluation [d].
        reltol: IDAS relative tolerance [-].
        abstol: IDAS absolute tolerance [state units].
    """

    days: float = 609.0
    t_start_d: float = 245.0
    reltol: float = 1e-6
    abstol: float = 1e-8

    def __post_init__(self):
        if not 1.0 / 96 <= self.days <= 609.0:
            raise ValueError(f"OpenLoopSettings.days must be within 1/96..609 d, got {self.days!r}")
        if not 0 <= self.t_start_d < self.days:
            raise ValueError(f"OpenLoopSettings.t_start_d must be within [0, days), got {self.t_start_d!r}")


def _key(settings: OpenLoopSettings) -> tuple[str, dict]:
    plant_dir = Path(__file__).resolve().parents[2] / "plant"
    code = {name: hashlib.sha256((plant_dir / name).read_bytes()).hexdigest() for name in PLANT_SOURCES}
    data = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in (DYNAMIC, CONSTANT)}
    meta = {"settings": asdict(settings), "code": code, "data": data}
    return hashlib.sha256(json.dumps(meta, sort_keys=True).encode()).hexdigest()[:20], meta


def load_or_run(settings: OpenLoopSettings, store: Path, progress=None) -> Samples:
    """The stored run of exactly ``settings`` (and this plant code and these files), or a new one, stored."""
    key, meta = _key(settings)
    path = Path(store) / f"bsm2_open_loop-{key}.npz"
    if path.is_file():
        with np.load(path, allow_pickle=False) as f:
            if json.loads(str(f["meta"])) == meta:
                return Samples(**{k: f[k] for k in ("t_d", "influent", "effluent", "sludge", "named", "x_end",
                                                     "z_end")})
    ss = plant_steady_state(read_bsm2_influent(CONSTANT).row(0))
    x0, z0 = state_of(ss)
    dyn = read_bsm2_influent(DYNAMIC)
    n = int(round(settings.days * 96)) + 1
    rows = np.column_stack([dyn.influent.data[:n, :13], dyn.influent.data[:n, 13], dyn.T_C[:n]])
    samples = simulate(build_bsm2_model(), rows, dyn.influent.t_d[:n], x0, z0, reltol=settings.reltol,
                       abstol=settings.abstol, progress=progress)
    Path(store).mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, meta=json.dumps(meta, sort_keys=True), **{k: getattr(samples, k) for k in
                                                            ("t_d", "influent", "effluent", "sludge", "named",
                                                             "x_end", "z_end")})
    tmp.replace(path)
    return samples


def compare_open_loop(samples: Samples, settings: OpenLoopSettings) -> dict:
    """Every index of the OL sheet that the run gives, against MATLAB, with the platforms beside."""
    carbon = CarbonDosing()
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
