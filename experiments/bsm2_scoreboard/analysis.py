"""The BSM2 scoreboard's numbers, from the stored runs only: per row the ring test's indices over the
evaluation window (``plant.bsm2.evaluation.dynamic_performance``), the closed loop's controller figures,
the published case where the row is one, and the targets."""
from __future__ import annotations

from plant.bsm2.evaluation import controller_performance, dynamic_performance
from plant.bsm2.parameters import BSM2_CARBON, BSM2_LINE

from ..core.store import Store
from ..setups.bsm2 import ClosedLoopSettings, load_stored
from ..setups.bsm2_ringtest import REFERENCE_PLATFORM, read_indices
from .settings import LABELS, PUBLISHED, BSM2ScoreboardSettings

V_DIGESTER_M3 = 3400.0
FIELDS = {"EQI_kgPU_d": "kg PU/d", "OCI_SP_flow_only": "-", "AE_kWh_d": "kWh/d", "PE_kWh_d": "kWh/d",
          "ME_kWh_d": "kWh/d", "HE_kWh_d": "kWh/d", "SP_disposal_flow_kgSS_d": "kg SS/d", "EC_kgCOD_d": "kg COD/d",
          "CH4_kg_d": "kg CH4/d", "S_NH_violation_percent": "% of time", "N_tot_violation_percent": "% of time",
          "TSS_violation_percent": "% of time", "SNH95_g_m3": "g N/m3", "TN95_g_m3": "g N/m3",
          "TSS95_g_m3": "g SS/m3", "effluent_S_NH_g_m3": "g N/m3", "effluent_N_tot_g_m3": "g N/m3"}
"""The indices of a row [their units]; OCI counts the sludge as its disposal flow (``OCI_SP_flow_only``:
the definition whose value MATLAB's sheets match within 1e-3, ``experiments.bsm2_validation``)."""
CONTROL_FIELDS = {"DO_IAE_g_m3_d": "g/m3 d", "DO_error_max_g_m3": "g O2/m3", "KLa4_mean_d": "1/d",
                  "KLa4_step_std_d": "1/d", "Q_w_mean_m3_d": "m3/d"}
PUBLISHED_TOLERANCE = 1e-3
"""The default and open-loop rows agree with their sheets' MATLAB EQI and OCI within this (relative)."""
PUBLISHED_NAMES = {"EQI_kgPU_d": "Effluent quality (E.Q.) index",
                   "OCI_SP_flow_only": "Total Operational Cost Index (OCI)"}


def row_values(samples, settings: BSM2ScoreboardSettings, closed: bool) -> dict:
    carbon = BSM2_CARBON
    perf = dynamic_performance(samples, BSM2_LINE, carbon_kgCOD_d=carbon.Q_m3_d * carbon.COD_g_m3 / 1000.0,
                               V_digester_m3=V_DIGESTER_M3, t_start_d=settings.t_start_d, t_end_d=settings.days)
    out = {k: perf[k] for k in FIELDS}
    if closed:
        ctl = controller_performance(samples, t_start_d=settings.t_start_d, t_end_d=settings.days)
        out.update({k: ctl[k] for k in CONTROL_FIELDS})
        win = (samples.t_d >= settings.t_start_d - 1e-9) & (samples.t_d < settings.days - 1e-9)
        out["DO_setpoint_mean_g_m3"] = float(samples.column("DO_setpoint_g_m3")[win].mean())
    return out


def collect(settings: BSM2ScoreboardSettings, store: Store) -> dict:
    """{'rows': {name: {label, values, published}}, 'targets': [...], settings}: a run not stored raises
    ``FileNotFoundError`` naming it."""
    rows = {}
    for name in settings.rows:
        run = settings.run(name)
        samples = load_stored(run, store)
        if samples is None:
            raise FileNotFoundError(f"bsm2_scoreboard: the {name} row's run is not stored in {store.root}; run the "
                                    "command without --plot-only")
        values = row_values(samples, settings, isinstance(run, ClosedLoopSettings))
        protocol = settings.days == 609.0 and settings.t_start_d == 245.0  # the sheets' window
        rows[name] = {"label": LABELS[name], "values": values,
                      "published": published_values(name) if protocol else None}
    return {"rows": rows, "targets": targets(settings, rows), "days": settings.days, "t_start_d": settings.t_start_d,
            "nh4_setpoint_g_m3": settings.nh4_setpoint_g_m3}


def published_values(row: str) -> dict | None:
    """{index: MATLAB's value} of the sheet ``row`` is the published case of (None for the others)."""
    if row not in PUBLISHED:
        return None
    sheet = read_indices(PUBLISHED[row])
    return {k: sheet[v].values[REFERENCE_PLATFORM].value for k, v in PUBLISHED_NAMES.items()}


def targets(settings: BSM2ScoreboardSettings, rows: dict) -> list:
    """[{target, measured, met}]: the published rows within ``PUBLISHED_TOLERANCE`` of MATLAB; each ABAC row
    below the default in aeration energy at no more S_NH violation time."""
    out = []
    for name in ("default", "open_loop"):
        if name not in rows or rows[name]["published"] is None:
            continue
        v, pub = rows[name]["values"], rows[name]["published"]
        err = {k: abs(v[k] / pub[k] - 1) for k in pub}
        out.append({"target": f"the {LABELS[name]} row reproduces {PUBLISHED[name]}'s MATLAB EQI and OCI within "
                              f"{PUBLISHED_TOLERANCE:g}",
                    "measured": ", ".join(f"{k.split('_')[0]} {v[k]:.1f} against {pub[k]:.1f} ({err[k]:.1e})"
                                          for k in pub),
                    "met": bool(max(err.values()) <= PUBLISHED_TOLERANCE)})
    if "default" in rows:
        b = rows["default"]["values"]
        for name in ("abac", "abac_ff"):
            if name not in rows:
                continue
            v = rows[name]["values"]
            ok = v["AE_kWh_d"] < b["AE_kWh_d"] and v["S_NH_violation_percent"] <= b["S_NH_violation_percent"]
            out.append({"target": f"{LABELS[name]}: less aeration energy than the default at no more S_NH "
                                  "violation time",
                        "measured": f"AE {v['AE_kWh_d']:.0f} against {b['AE_kWh_d']:.0f} kWh/d "
                                    f"({100 * (v['AE_kWh_d'] / b['AE_kWh_d'] - 1):+.1f} %), S_NH violated "
                                    f"{v['S_NH_violation_percent']:.2f} against {b['S_NH_violation_percent']:.2f} % of "
                                    f"the time, EQI {v['EQI_kgPU_d']:.0f} against {b['EQI_kgPU_d']:.0f} kg PU/d, OCI "
                                    f"{v['OCI_SP_flow_only']:.0f} against {b['OCI_SP_flow_only']:.0f}",
                        "met": bool(ok)})
    return out


__all__ = ["collect", "targets", "row_values", "FIELDS", "CONTROL_FIELDS", "PUBLISHED_TOLERANCE"]
