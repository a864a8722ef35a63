"""Running the BSM2 validation: each unit run alone on the ring test's input, compared value by value.

A unit is fed the MATLAB column of the table that is its input in the ring test's modular steady
state and solved to its own steady state; every value of its output table is then compared with the
MATLAB column (our error beside its tolerance: the half unit of MATLAB's last printed digit or its solver's
relative tolerance, whichever is larger), with every other
platform that prints it, and with the platforms' spread.
"""
from __future__ import annotations

import statistics

from plant.adm1 import LIQUID, build_digester_model
from plant.digester import steady_state

from .reference import ADM1_NAMES, REFERENCE_PLATFORM, read_sheet, stream

MODULAR = "bsm2_ss_modular.csv"
# What of the digester's output is compared, beyond its liquid states (``plant.adm1.OUTPUTS`` names).
DIGESTER_EXTRA = ("pH", "p_gas_h2", "p_gas_ch4", "p_gas_co2", "P_gas", "q_gas")
# A number is compared relatively above this size, absolutely below (S_cat is 0 up to round-off).
ABS_FLOOR = 1e-12
# Values of every platform below this are zero printed with round-off (S_cat: 0 to 5e-12 kmol/m3).
ZERO = 1e-9
# The MATLAB platform's solver tolerance, written in the sheet's set-up ("ode45, reltol=1e-5"): its
# steady state is as exact as that, so a value agrees when within this or MATLAB's printed rounding.
MATLAB_RELTOL = 1e-5


def spread(values: dict) -> tuple[float, list]:
    """The range [same unit] of the platforms that agree within a factor 2 of their median, and the
    platforms left out as misprints (the sheet has a few, e.g. a FORTRAN Q_gas of 15 m3/d)."""
    nums = {pl: v.value for pl, v in values.items()}
    if not nums:
        return float("nan"), []
    med = statistics.median(nums.values())
    if max(abs(v) for v in nums.values()) < ZERO:
        return max(nums.values()) - min(nums.values()), []
    keep = {pl: v for pl, v in nums.items() if med != 0 and 0.5 <= v / med <= 2.0}
    out = sorted(set(nums) - set(keep))
    return (max(keep.values()) - min(keep.values())) if keep else float("nan"), out


def compare(name: str, unit: str, ours: float, row) -> dict:
    """One compared value: ours, MATLAB's with its rounding, the other platforms, the spread."""
    ref = row.values.get(REFERENCE_PLATFORM)
    rng, outliers = spread(row.values)
    rec = {"name": name, "unit": unit, "value": float(ours), "where": row.where,
           "platforms": {pl: v.value for pl, v in row.values.items()},
           "platform_range": rng, "outliers": outliers}
    if ref is None:
        rec.update(matlab=None, abs_err=None, rel_err=None, matlab_half_unit=None, tolerance=None, within=None)
        return rec
    err = abs(float(ours) - ref.value)
    rel = err / abs(ref.value) if abs(ref.value) > ABS_FLOOR else None
    rec.update(matlab=ref.value, abs_err=err, rel_err=rel, matlab_half_unit=ref.half_unit,
               tolerance=max(ref.half_unit, MATLAB_RELTOL * abs(ref.value)) * (1 + 1e-9) + ABS_FLOOR)
    rec["within"] = err <= rec["tolerance"]
    others = {pl: v.value for pl, v in row.values.items() if pl != REFERENCE_PLATFORM and pl not in outliers}
    if others:
        best = min(others, key=lambda pl: abs(others[pl] - float(ours)))
        b = others[best]
        rec["closest_platform"] = best
        rec["closest_rel_err"] = abs(float(ours) - b) / abs(b) if abs(b) > ABS_FLOOR else abs(float(ours) - b)
    return rec


def validate_digester(folder=None) -> dict:
    """The ADM1 digester alone: fed the ASM2ADM output, its output against the ring test's."""
    tables = read_sheet(MODULAR) if folder is None else read_sheet(MODULAR, folder)
    inflow = stream(tables, "ASM2ADM OUTPUT")
    model = build_digester_model()
    ss = steady_state(model, inflow)
    by_adm1 = {ADM1_NAMES[v]: row for v, row in tables["DIGESTER OUTPUT"].items() if v in ADM1_NAMES}
    records = []
    for name in LIQUID:
        row = by_adm1[name]
        records.append(compare(name, row.unit, ss.liquid[name], row))
    for name in DIGESTER_EXTRA:
        row = by_adm1[name]
        records.append(compare(name, row.unit, ss.outputs[name], row))
    return {"unit": "digester", "input": "ASM2ADM OUTPUT (MATLAB column)",
            "output": "DIGESTER OUTPUT", "records": records,
            "all_within_tolerance": all(r["within"] for r in records if r["within"] is not None)}


UNITS = {"digester": validate_digester}


def run_units(units) -> list:
    """The validation records of each named unit (``UNITS``), in order."""
    return [UNITS[u]() for u in units]
