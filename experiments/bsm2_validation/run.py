"""Running the BSM2 validation: each unit run alone on the ring test's input, compared value by value.

A unit is fed the MATLAB column of the table that is its input in the ring test's modular steady
state (the integrated plant's steady state, stream by stream) and solved to its own steady state;
every value of its output tables is compared with the MATLAB column, with every other platform that
prints it, and with the platforms' range.

The tolerance of a value is what the sheet itself allows: MATLAB prints 4-6 significant digits, so
a value agrees when our error is within the half unit of MATLAB's last printed digit, plus the
printed rounding of MATLAB's input carried through our unit (one perturbed run per input value),
plus MATLAB's solver tolerance (the sheet's set-up: ode45, reltol 1e-5) of the value. The other
platforms print full precision; the closest of them is reported beside, and the unit is run a second
time on WEST's input column and compared with WEST's output (``west_fed_rel_err``): the agreement of
two implementations, free of the printed rounding.
"""
from __future__ import annotations

import statistics
from collections.abc import Callable
from dataclasses import dataclass

from plant.bsm2.evaluation import steady_state_performance
from plant.bsm2.parameters import BSM2_LINE, CarbonDosing
from plant.bsm2.steady_state import activated_sludge_steady_state, plant_steady_state
from plant.units.adm1 import LIQUID, build_digester_model
from plant.units.digester import digester_steady_state
from plant.units.interfaces import adm_to_asm, asm_to_adm
from plant.units.primary import primary_steady_state
from plant.units.separators import DEWATERING, THICKENER, separate
from plant.units.streams import mix

from ..setups.bsm2_ringtest import ADM1_NAMES, ASM1_NAMES, REFERENCE_PLATFORM, read_indices, read_sheet, rows

MODULAR = "bsm2_ss_modular.csv"
STEADY_INDICES = "bsm2_ss_1_year.csv"
INDICES = "PERFORMANCE (BSM2 SS 1 YEAR)"  # the title under which the performance sheet's rows are read
# The performance sheet's variables, as ``plant.bsm2.evaluation.steady_state_performance`` names them.
PERFORMANCE_NAMES = {
    "Effluent average flow rate": "effluent_Q_m3_d",
    "Effluent average Kjeldahl N concentration": "effluent_TKN_g_m3",
    "Effluent average total N concentration (limit = 18 g N/l)": "effluent_N_tot_g_m3",
    "Effluent average total COD concentration (limit = 100 g COD/m3)": "effluent_COD_g_m3",
    "Effluent average BOD5 concentration (limit = 10 g/m3)": "effluent_BOD5_g_m3",
    "Effluent average TSS concentration (limit = 30 g SS/m3)": "effluent_TSS_g_m3",
    "Influent quality (I.Q.) index": "IQI_kgPU_d",
    "Effluent quality (E.Q.) index": "EQI_kgPU_d",
    "Average sludge production for disposal per day": "SP_disposal_kgSS_d",
    "Average sludge production released into effluent per day": "SP_effluent_kgSS_d",
    "Total average sludge production per day": "SP_total_kgSS_d",
    "Average aeration energy": "AE_kWh_d",
    "Average pumping energy": "PE_kWh_d",
    "Average carbon source dosage": "EC_kgCOD_d",
    "Average mixing energy": "ME_kWh_d",
    "Average heating energy": "HE_kWh_d",
    "Average methane gas production (1 kg = 13.8928 kWh)": "CH4_kg_d",
    "Average hydrogen gas production": "H2_kg_d",
    "Average carbon dioxide gas production": "CO2_kg_d",
    "Average total gas flow rate from AD (normalized to P_atm)": "q_gas_m3_d",
    "Total Operational Cost Index (OCI)": "OCI",
}
# The modular sheet's streams, as ``plant.bsm2.steady_state.PlantSteadyState.streams`` names them, and their names.
STREAMS = {
    "EFFLUENT WATER": ("effluent", ASM1_NAMES), "SLUDGE FOR DISPOSAL": ("sludge_disposal", ASM1_NAMES),
    "PRIMARY EFFLUENT": ("primary_effluent", ASM1_NAMES), "PRIMARY UNDERFLOW": ("primary_underflow", ASM1_NAMES),
    "ANOXIC REACTOR NO 2": ("tank2", ASM1_NAMES), "AEROBIC REACTOR NO 2": ("tank4", ASM1_NAMES),
    "SECONDARY WASTAGE SLUDGE": ("wastage", ASM1_NAMES), "THICKENER EFFLUENT": ("thickener_effluent", ASM1_NAMES),
    "THICKENER UNDERFLOW": ("thickener_underflow", ASM1_NAMES), "ASM2ADM OUTPUT": ("digester_feed", ADM1_NAMES),
    "DIGESTER OUTPUT": ("digester", ADM1_NAMES), "ADM2ASM OUTPUT": ("digested", ASM1_NAMES),
    "DEWATERING EFFLUENT": ("dewatering_effluent", ASM1_NAMES),
}
# What of the digester's output is compared, beyond its liquid states (``plant.units.adm1.OUTPUTS`` names).
DIGESTER_EXTRA = ("pH", "p_gas_h2", "p_gas_ch4", "p_gas_co2", "P_gas", "q_gas")
# A number is compared relatively above this size, absolutely below (S_cat is 0 up to round-off).
ABS_FLOOR = 1e-12
# Values of every platform below this are zero printed with round-off (S_cat: 0 to 5e-12 kmol/m3).
ZERO = 1e-9
# The platform printing full precision whose input column is complete in every table compared here.
FULL_PRECISION = "WEST"
# The MATLAB platform's solver tolerance, written in the sheet's set-up ("ode45, reltol=1e-5").
MATLAB_RELTOL = 1e-5
# Values the sheet misprints in its MATLAB column, found by its own consistency: (unit, value): why.
_SND_MISPRINT = ("MATLAB's S_ND of the sludge (0.54232 g N/m3) differs from its S_ND of the dewatering's inflow "
                 "(ADM2ASM OUTPUT, 0.5432), which a separator passes unchanged; SIMBA 0.5432247, WEST 0.5432289")
MISPRINTS = {("dewatering", "SLUDGE FOR DISPOSAL.S_ND"): _SND_MISPRINT,
             ("plant", "SLUDGE FOR DISPOSAL.S_ND"): _SND_MISPRINT}


def spread(values: dict) -> tuple[float, list]:
    """The range [same unit] of the platforms that agree within a factor 2 of their median, and the
    platforms left out as misprints (the sheet has a few, e.g. a FORTRAN Q_gas of 15 m3/d)."""
    nums = {pl: v.value for pl, v in values.items()}
    if not nums:
        return float("nan"), []
    if max(abs(v) for v in nums.values()) < ZERO:
        return max(nums.values()) - min(nums.values()), []
    med = statistics.median(nums.values())
    keep = {pl: v for pl, v in nums.items() if med != 0 and 0.5 <= v / med <= 2.0}
    out = sorted(set(nums) - set(keep))
    return (max(keep.values()) - min(keep.values())) if keep else float("nan"), out


@dataclass(frozen=True)
class UnitCheck:
    """One unit validated alone.

    Attributes:
        name: The unit's name on the command line and in the JSON.
        inputs: {input table: {sheet name: our name}}: the tables that make its input.
        outputs: {output table: {sheet name: our name}}: what is compared.
        run: {"TABLE.name": value} of the inputs -> {output table: {our name: value}}.
    """

    name: str
    inputs: dict
    outputs: dict
    run: Callable


def _inputs(check: UnitCheck, tables: dict, platform: str) -> dict:
    """{"TABLE.name": ``Value``} of ``check``'s inputs in ``platform``'s column."""
    out = {}
    for table, names in check.inputs.items():
        for name, row in rows(tables, table, names).items():
            if platform in row.values:
                out[f"{table}.{name}"] = row.values[platform]
    return out


def _propagated(check: UnitCheck, raw: dict, half_units: dict, base: dict) -> dict:
    """{(table, name): the change of each output when each input moves by its printed half unit, summed}."""
    tol = {(t, n): 0.0 for t, vals in base.items() for n in vals}
    for key, h in half_units.items():
        if h <= 0 or raw[key] == 0:
            continue
        moved = check.run(dict(raw, **{key: raw[key] + h}))
        for t, vals in base.items():
            for n, v in vals.items():
                tol[(t, n)] += abs(moved[t][n] - v)
    return tol


def validate(check: UnitCheck, tables=None) -> dict:
    """Every compared value of ``check``'s unit: ours, MATLAB's, the tolerance, the other platforms."""
    tables = ring_tables() if tables is None else tables
    ref_in = _inputs(check, tables, REFERENCE_PLATFORM)
    raw = {k: v.value for k, v in ref_in.items()}
    half = {k: v.half_unit for k, v in ref_in.items() if not k.endswith(".T")}  # T: a set-up value
    base = check.run(raw)
    carried = _propagated(check, raw, half, base)
    # the same unit fed the full-precision column of WEST, against WEST's own output
    west_in = {k: v.value for k, v in _inputs(check, tables, FULL_PRECISION).items()}
    west_filled = sorted(set(raw) - set(west_in))  # cells WEST leaves blank (a T, a TSS): MATLAB's
    west = check.run({**raw, **west_in})
    records = []
    for table, names in check.outputs.items():
        out_rows = rows(tables, table, names)
        for name, row in out_rows.items():
            if name not in base[table]:
                continue
            rec = _record(check.name, table, name, base[table][name], row, carried[(table, name)])
            w = row.values.get(FULL_PRECISION)
            if west is not None and w is not None and abs(w.value) > ZERO:
                rec["west_fed_rel_err"] = abs(west[table][name] - w.value) / abs(w.value)
            records.append(rec)
    checked = [r for r in records if r["within"] is not None and not r["misprint"]]
    return {"unit": check.name, "input": " + ".join(check.inputs) + " (MATLAB column)",
            "outputs": list(check.outputs), "records": records, "west_inputs_from_matlab": west_filled,
            "all_within_tolerance": all(r["within"] for r in checked)}


def _record(unit: str, table: str, name: str, ours: float, row, carried: float) -> dict:
    ref = row.values.get(REFERENCE_PLATFORM)
    rng, outliers = spread(row.values)
    key = f"{table}.{name}"
    rec = {"name": name, "table": table, "unit": row.unit, "value": float(ours), "where": row.where,
           "platforms": {pl: v.value for pl, v in row.values.items()}, "platform_range": rng,
           "outliers": outliers, "misprint": MISPRINTS.get((unit, key))}
    if ref is None:
        rec.update(matlab=None, abs_err=None, rel_err=None, tolerance=None, within=None)
        return rec
    err = abs(float(ours) - ref.value)
    rel = err / abs(ref.value) if abs(ref.value) > ABS_FLOOR else None
    tol = (ref.half_unit + carried + MATLAB_RELTOL * abs(ref.value)) * (1 + 1e-9) + ABS_FLOOR
    rec.update(matlab=ref.value, abs_err=err, rel_err=rel, matlab_half_unit=ref.half_unit,
               carried_input_rounding=carried, tolerance=tol, within=err <= tol,
               within_platform_range=bool(err <= rng) if rng == rng else None)
    others = {pl: v.value for pl, v in row.values.items() if pl != REFERENCE_PLATFORM and pl not in outliers}
    if others:
        best = min(others, key=lambda pl: abs(others[pl] - float(ours)))
        b = others[best]
        rec["closest_platform"] = best
        rec["closest_rel_err"] = abs(float(ours) - b) / abs(b) if abs(b) > ABS_FLOOR else abs(float(ours) - b)
    return rec


def _table(raw: dict, table: str) -> dict:
    """{our name: value} of one input table from the raw inputs."""
    prefix = table + "."
    return {k[len(prefix):]: v for k, v in raw.items() if k.startswith(prefix)}




def _mix_tables(raw: dict, *tables: str) -> dict:
    """The flow-weighted mix of input tables (every quantity of the first table but Q, by flow)."""
    streams = [_table(raw, t) for t in tables]
    return mix(streams, [k for k in streams[0] if k != "Q"])


_DIGESTER_MODEL = []  # built on first use, once


def _digester_run(raw: dict) -> dict:
    if not _DIGESTER_MODEL:
        _DIGESTER_MODEL.append(build_digester_model())
    ss = digester_steady_state(_DIGESTER_MODEL[0], _table(raw, "ASM2ADM OUTPUT"))
    return {"DIGESTER OUTPUT": {**ss.liquid, **{k: ss.outputs[k] for k in DIGESTER_EXTRA}}}


def _separator(params, in_table: str, under_table: str, over_table: str) -> Callable:
    def run(raw: dict) -> dict:
        under, over = separate(_table(raw, in_table), params)
        return {under_table: under, over_table: over}
    return run


def _sludge_fed(raw: dict) -> dict:
    """The sludge fed to the digester: the primary underflow and the thickened secondary sludge."""
    return _mix_tables(raw, "PRIMARY UNDERFLOW", "THICKENER UNDERFLOW")


def _asm2adm_run(raw: dict) -> dict:
    return {"ASM2ADM OUTPUT": asm_to_adm(_sludge_fed(raw), raw["DIGESTER OUTPUT.pH"])}


def _adm2asm_run(raw: dict) -> dict:
    digested = _table(raw, "DIGESTER OUTPUT")
    return {"ADM2ASM OUTPUT": adm_to_asm(digested, digested["pH"], _sludge_fed(raw)["T"])}


def _primary_run(raw: dict) -> dict:
    """The primary clarifier fed the influent and the reject water of the thickener and dewatering."""
    fed = _mix_tables(raw, "INPUT WASTEWATER", "THICKENER EFFLUENT", "DEWATERING EFFLUENT")
    sludge, effluent = primary_steady_state(fed)
    return {"PRIMARY UNDERFLOW": sludge, "PRIMARY EFFLUENT": effluent}


def _line_run(raw: dict) -> dict:
    """The reactors and the settler at BSM2 sizes, fed the primary effluent with the carbon dose."""
    fed = _table(raw, "PRIMARY EFFLUENT")
    ss = activated_sludge_steady_state(fed, fed["T"])
    return {"EFFLUENT WATER": ss.effluent, "ANOXIC REACTOR NO 2": ss.tanks[2], "AEROBIC REACTOR NO 2": ss.tanks[4],
            "SECONDARY WASTAGE SLUDGE": ss.wastage}


def _plant_run(raw: dict) -> dict:
    """The whole plant from the influent alone, every unit at steady state, the recycle loop closed."""
    ss = plant_steady_state(_table(raw, "INPUT WASTEWATER"))
    carbon = CarbonDosing()
    perf = steady_state_performance(ss, BSM2_LINE, carbon_kgCOD_d=carbon.Q_m3_d * carbon.COD_g_m3 / 1000.0,
                                    V_digester_m3=3400.0)
    out = {title: ss.streams[key] for title, (key, _) in STREAMS.items()}
    out[INDICES] = perf
    return out


_DIGESTER_OUT = {v: k for v, k in ADM1_NAMES.items() if k in LIQUID or k in DIGESTER_EXTRA}
_PH = {"pH": "pH"}
_SLUDGE = {"PRIMARY UNDERFLOW": ASM1_NAMES, "THICKENER UNDERFLOW": ASM1_NAMES}
UNITS = {
    "primary": UnitCheck("primary", dict.fromkeys(("INPUT WASTEWATER", "THICKENER EFFLUENT", "DEWATERING EFFLUENT"),
                                                  ASM1_NAMES),
                         {"PRIMARY EFFLUENT": ASM1_NAMES, "PRIMARY UNDERFLOW": ASM1_NAMES}, _primary_run),
    "activated_sludge": UnitCheck("activated_sludge", {"PRIMARY EFFLUENT": ASM1_NAMES},
                                  dict.fromkeys(("EFFLUENT WATER", "ANOXIC REACTOR NO 2", "AEROBIC REACTOR NO 2",
                                                 "SECONDARY WASTAGE SLUDGE"), ASM1_NAMES), _line_run),
    "thickener": UnitCheck("thickener", {"SECONDARY WASTAGE SLUDGE": ASM1_NAMES},
                           {"THICKENER UNDERFLOW": ASM1_NAMES, "THICKENER EFFLUENT": ASM1_NAMES},
                           _separator(THICKENER, "SECONDARY WASTAGE SLUDGE", "THICKENER UNDERFLOW",
                                      "THICKENER EFFLUENT")),
    "asm2adm": UnitCheck("asm2adm", {**_SLUDGE, "DIGESTER OUTPUT": _PH}, {"ASM2ADM OUTPUT": ADM1_NAMES},
                         _asm2adm_run),
    "digester": UnitCheck("digester", {"ASM2ADM OUTPUT": ADM1_NAMES}, {"DIGESTER OUTPUT": _DIGESTER_OUT},
                          _digester_run),
    "adm2asm": UnitCheck("adm2asm", {**_SLUDGE, "DIGESTER OUTPUT": ADM1_NAMES}, {"ADM2ASM OUTPUT": ASM1_NAMES},
                         _adm2asm_run),
    "plant": UnitCheck("plant", {"INPUT WASTEWATER": ASM1_NAMES},
                       {**{t: names for t, (_, names) in STREAMS.items()}, INDICES: PERFORMANCE_NAMES}, _plant_run),
    "dewatering": UnitCheck("dewatering", {"ADM2ASM OUTPUT": ASM1_NAMES},
                            {"SLUDGE FOR DISPOSAL": ASM1_NAMES, "DEWATERING EFFLUENT": ASM1_NAMES},
                            _separator(DEWATERING, "ADM2ASM OUTPUT", "SLUDGE FOR DISPOSAL", "DEWATERING EFFLUENT")),
}


def validate_digester(tables=None) -> dict:
    """The ADM1 digester alone: fed the ASM2ADM output, its output against the ring test's."""
    return validate(UNITS["digester"], tables)


def ring_tables() -> dict:
    """The modular sheet's tables and, under ``INDICES``, the steady-state performance sheet's rows."""
    tables = read_sheet(MODULAR)
    tables[INDICES] = read_indices(STEADY_INDICES)
    return tables


def run_units(units) -> list:
    """The validation records of each named unit (``UNITS``), in order."""
    tables = ring_tables()
    return [validate(UNITS[u], tables) for u in units]
