"""The BSM2 in time against the ring test's OL, CL-IDEAL and CL sheets: the 609-day runs of
``experiments.setups.bsm2`` (open loop, and the closed loop of ``plant.bsm2.control`` from its steady
state with the loop closed), evaluated over days 245-609.

Tolerance: the indices of a 609-day run are compared with MATLAB's within ``DYNAMIC_RELTOL``
(1e-3 relative, the target the issue sets for EQI, OCI and the energy terms; the platforms differ by
2e-4 in EQI and 7e-4 in sludge production) or MATLAB's printed half unit, whichever is larger; the
platforms' range is reported beside.
"""
from __future__ import annotations

from plant.bsm2.evaluation import controller_performance, dynamic_performance
from plant.bsm2.parameters import BSM2_CARBON, BSM2_LINE
from plant.bsm2.simulation import Samples

from ..setups.bsm2 import ClosedLoopSettings, OpenLoopSettings
from ..setups.bsm2_ringtest import REFERENCE_PLATFORM, read_indices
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
CONTROLLER_NAMES = {
    "DO controller: Average of eSO4": "DO_error_mean_g_m3",
    "DO controller: Average of |eSO4|": "DO_error_abs_mean_g_m3",
    "DO controller: IAE eSO4": "DO_IAE_g_m3_d",
    "DO controller: ISE eSO4": "DO_ISE_g2_m6_d",
    "DO controller: Max eSO4": "DO_error_max_g_m3",
    "DO controller: Standard deviation of eSO4": "DO_error_std_g_m3",
    "DO controller: Max deviation of KLa4": "KLa4_range_d",
    "DO controller: Max deviation of KLa4 in 1 sample": "KLa4_max_step_d",
    "DO controller: Average value of KLa4": "KLa4_mean_d",
    "DO controller: Standard deviation of KLa4": "KLa4_step_std_d",
    "Qw controller: Max deviation of Qw": "Q_w_range_m3_d",
    "Qw controller: Average value of Qw": "Q_w_mean_m3_d",
}
"""The controller-performance rows of the closed-loop sheets, as ``plant.bsm2.evaluation.controller_performance``
names them (the sheet's 'Standard deviation of KLa4' is that of its change from sample to sample)."""
FLOW_ONLY = {"Average sludge production for disposal per day": "SP_disposal_flow_kgSS_d",
             "Total Operational Cost Index (OCI)": "OCI_SP_flow_only"}


CLOSED_LOOP_SHEETS = {"ideal": "bsm2_cl_ideal_1_year.csv", "A": "bsm2_cl_1_year.csv"}
"""The sheet of a closed loop, by its DO sensor."""


def compare_open_loop(samples: Samples, settings: OpenLoopSettings) -> dict:
    """Every index of the OL sheet that the run gives, against MATLAB, with the platforms beside."""
    return compare_run(samples, settings, OPEN_LOOP_SHEET, "open_loop", "PERFORMANCE (BSM2 OL 1 YEAR)")


def compare_closed_loop(samples: Samples, settings: ClosedLoopSettings) -> dict:
    """Every index and controller-performance figure of the closed loop's sheet that the run gives, against
    MATLAB, with the platforms beside."""
    unit = "closed_loop_ideal" if settings.control.do_sensor == "ideal" else "closed_loop"
    sheet = CLOSED_LOOP_SHEETS[settings.control.do_sensor]
    perf = controller_performance(samples, t_start_d=settings.t_start_d, t_end_d=settings.days)
    return compare_run(samples, settings, sheet, unit, f"PERFORMANCE ({sheet})", extra=(perf, CONTROLLER_NAMES))


def compare_run(samples: Samples, settings, sheet_name: str, unit: str, table: str, extra=None) -> dict:
    """The run's indices against the sheet ``sheet_name``: one record per value the run gives."""
    carbon = BSM2_CARBON
    perf = dynamic_performance(samples, BSM2_LINE, carbon_kgCOD_d=carbon.Q_m3_d * carbon.COD_g_m3 / 1000.0,
                               V_digester_m3=3400.0, t_start_d=settings.t_start_d, t_end_d=settings.days)
    names = {**PERFORMANCE_NAMES, **EXTRA_NAMES}
    if extra is not None:
        perf = {**perf, **extra[0]}
        names.update(extra[1])
    sheet = read_indices(sheet_name)
    records = []
    pairs = list(names.items()) + list(FLOW_ONLY.items())
    for variable, name in pairs:
        row = sheet.get(variable)
        if row is None or name not in perf or REFERENCE_PLATFORM not in row.values:
            continue
        ref = row.values[REFERENCE_PLATFORM]
        ours = perf[name]
        err = abs(ours - ref.value)
        tol = max(ref.half_unit, DYNAMIC_RELTOL * abs(ref.value)) * (1 + 1e-9) + 1e-12
        rng, outliers = spread(row.values)
        others = {pl: v.value for pl, v in row.values.items() if pl != REFERENCE_PLATFORM and v.value}
        closest = min(others, key=lambda pl: abs(ours / others[pl] - 1)) if others else None
        records.append({"name": name, "table": table, "unit": row.unit, "value": ours,
                        **({"closest_platform": closest, "closest_rel_err": abs(ours / others[closest] - 1)}
                           if closest else {}),
                        "matlab": ref.value, "abs_err": err,
                        "rel_err": err / abs(ref.value) if ref.value else None, "tolerance": tol,
                        "within": err <= tol, "platforms": {pl: v.value for pl, v in row.values.items()},
                        "platform_range": rng, "outliers": outliers, "misprint": None,
                        "within_platform_range": bool(err <= rng) if rng == rng else None, "where": row.where})
    return {"unit": unit, "input": f"the 609-day influent from the steady state, days {settings.t_start_d:g}-"
                                   f"{settings.days:g}", "outputs": [sheet_name], "records": records,
            "all_within_tolerance": all(r["within"] for r in records), "west_inputs_from_matlab": []}
