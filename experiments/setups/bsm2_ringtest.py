"""The BSM2 ring-test sheets shipped in ``experiments/data/bsm2_ringtest/``, read into named tables.

A sheet is a sequence of tables, each headed by a line ``CONCENTRATION values,...,<STREAM>`` or
``LOAD values,...,<STREAM>`` and a line of column names; each row gives a variable (with its unit in
brackets), one value per platform, and the platforms' average, standard deviation and range. A
value is kept with the text it was printed as, since the MATLAB column of some tables is rounded and
a comparison with it is bounded by that rounding (``Value.half_unit``).
"""
from __future__ import annotations

import csv
import hashlib
import re
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation
from pathlib import Path

RINGTEST_DIR = Path(__file__).resolve().parents[1] / "data" / "bsm2_ringtest"
PLATFORMS = ("GPS-X", "FORTRAN", "MATLAB", "SIMBA", "WEST")
REFERENCE_PLATFORM = "MATLAB"
# The recorded SHA-256 of each sheet (its README.md); a sheet that differs is refused.
SHEETS = {
    "bsm2_ss_modular.csv": "0d983dbbac210bc9c53b65afc41f7ead049b8559948ea33f4e50130aba08df1a",
    "bsm2_ss_1_year.csv": "4357ebef5e42db3204bbc5355d167e059529777d6c00341ef77d39d63b07b5e7",
    "bsm2_ol_1_year.csv": "9854755e913c55dc8e25b3d2cc4284b57888d59358a2692c2e66e4f07149c385",
    "bsm2_cl_ideal_1_year.csv": "11cd37d79befadf086565a82055870c9710167644f8714415e77f35bdae626e9",
    "bsm2_cl_1_year.csv": "bf902fd1c9f1edd6d9f8f9e56f6d82832c120995848a05336486b19c884f74bf",
}
# The sheet's ADM1 variable names, as ``plant.units.adm1`` names them.
ADM1_NAMES = {
    "Ssu": "S_su", "Saa": "S_aa", "Sfa": "S_fa", "Sva": "S_va", "Sbu": "S_bu", "Spro": "S_pro",
    "Sac": "S_ac", "Sh2": "S_h2", "Sch4": "S_ch4", "SIC": "S_IC", "SIN": "S_IN", "SI": "S_I",
    "Xc": "X_c", "Xch": "X_ch", "Xpr": "X_pr", "Xli": "X_li", "Xsu": "X_su", "Xaa": "X_aa",
    "Xfa": "X_fa", "Xc4": "X_c4", "Xpro": "X_pro", "Xac": "X_ac", "Xh2": "X_h2", "XI": "X_I",
    "Scat": "S_cat", "San": "S_an", "Q": "Q", "T": "T", "pH": "pH",
    "Sgas,h2": "S_gas_h2", "Sgas,ch4": "S_gas_ch4", "Sgas,co2": "S_gas_co2",
    "p_gas,h2": "p_gas_h2", "p_gas,ch4": "p_gas_ch4", "p_gas,co2": "p_gas_co2",
    "p_gas,total": "P_gas", "Q_gas": "q_gas",
}
# The sheet's ASM1 variable names, as ``plant.units.components`` names them.
ASM1_NAMES = {
    "SI": "S_I", "SS": "S_S", "XI": "X_I", "XS": "X_S", "XBH": "X_BH", "XBA": "X_BA", "XP": "X_P",
    "SO": "S_O", "SNO": "S_NO", "SNH": "S_NH", "SND": "S_ND", "XND": "X_ND", "SALK": "S_ALK",
    "TSS": "TSS", "Q": "Q", "T": "T",
}


@dataclass(frozen=True)
class Value:
    """One platform's number as the sheet prints it.

    Attributes:
        value: The number.
        text: The cell's text.
        exact: The value of an input file (the influent), not a rounded result.
        half_unit: Half a unit of its last printed digit (the rounding it may carry), same unit.
    """

    value: float
    text: str
    exact: bool = False

    @property
    def half_unit(self) -> float:
        """Half a unit of the last printed digit; a cell holding a whole number (``15340.0``, the
        export's form of a typed ``15340``) was typed to the unit at best, so 0.5."""
        if self.exact:
            return 0.0
        d = Decimal(self.text)
        half = 0.5 * float(Decimal(1).scaleb(d.as_tuple().exponent))
        if d == d.to_integral_value() and d != 0:
            half = max(half, 0.5)
        return half


@dataclass(frozen=True)
class Row:
    """One variable of one table.

    Attributes:
        variable: The sheet's name, e.g. ``Sac``.
        unit: The unit in its brackets, e.g. ``kg COD/m3`` ('' if none).
        values: {platform: ``Value``} of the platforms that report it.
        std: The platforms' standard deviation (same unit; None if the sheet gives none).
        where: ``file:line`` of the row.
    """

    variable: str
    unit: str
    values: dict
    std: float | None
    where: str


def _number(text: str) -> Value | None:
    text = text.strip()
    try:
        Decimal(text)
        return Value(float(text), text)
    except (InvalidOperation, ValueError):
        return None


def _split_name(cell: str) -> tuple[str, str]:
    m = re.match(r"^\s*(.*?)\s*\((.*)\)\s*$", cell)
    return (m.group(1), m.group(2)) if m else (cell.strip(), "")


def check_sheet(path: Path) -> None:
    """Refuse a shipped sheet whose content differs from its recorded SHA-256."""
    want = SHEETS.get(path.name)
    if want is None:
        raise ValueError(f"{path}: not a ring-test sheet; expected one of {', '.join(SHEETS)}")
    got = hashlib.sha256(path.read_bytes()).hexdigest()
    if got != want:
        raise ValueError(f"{path}: SHA-256 {got} differs from the recorded {want} "
                         f"({RINGTEST_DIR / 'README.md'}); restore the file from the repository")


def read_sheet(name: str, folder: Path = RINGTEST_DIR) -> dict:
    """{table title: {variable: ``Row``}} of one sheet; titles are the stream (``DIGESTER OUTPUT``),
    with `` (load)`` appended for the tables of loads; the plant's influent (``INPUT WASTEWATER``),
    printed once beside the effluent, gives every platform the same value."""
    path = Path(folder) / name
    if not path.is_file():
        raise FileNotFoundError(f"{path}: ring-test sheet not found (shipped in {RINGTEST_DIR})")
    check_sheet(path)
    tables: dict = {}
    current = influent = None
    with path.open(newline="") as fh:
        for lineno, cells in enumerate(csv.reader(fh), start=1):
            cells = cells + [""] * (11 - len(cells))
            head = cells[0].strip()
            if head in ("CONCENTRATION values", "LOAD values"):
                title = cells[2].strip() + (" (load)" if head == "LOAD values" else "")
                current = tables.setdefault(title, {})
                # the plant's influent, in the first two columns beside the effluent (one value for all)
                influent = (tables.setdefault(cells[1].strip(), {})
                            if head == "CONCENTRATION values" and cells[1].strip() else None)
                continue
            if influent is not None and (v := _number(cells[1])) is not None:
                name, unit = _split_name(cells[0])
                v = Value(v.value, v.text, exact=True)  # the influent file's own values
                influent[name] = Row(name, unit, dict.fromkeys(PLATFORMS, v), 0.0, f"{path}:{lineno}")
            if current is None or not cells[2].strip() or cells[2].strip() == "Output variables":
                if not cells[2].strip():
                    current = influent = None
                continue
            variable, unit = _split_name(cells[2])
            values = {pl: v for pl, c in zip(PLATFORMS, cells[3:8], strict=True)
                      if (v := _number(c)) is not None}
            std = _number(cells[9])
            current[variable] = Row(variable, unit, values, None if std is None else std.value,
                                    f"{path}:{lineno}")
    return tables


def rows(tables: dict, title: str, names: dict = ADM1_NAMES) -> dict:
    """{our name: ``Row``} of one table (``names``: the sheet's variable names to ours)."""
    if title not in tables:
        raise KeyError(f"ring-test table {title!r} not found; the sheet has {', '.join(tables)}")
    return {names[v]: row for v, row in tables[title].items() if v in names}


def stream(tables: dict, title: str, platform: str = REFERENCE_PLATFORM, names: dict = ADM1_NAMES) -> dict:
    """{our name: value} of one table's rows in ``platform``'s column."""
    return {k: row.values[platform].value for k, row in rows(tables, title, names).items()
            if platform in row.values}


def read_indices(name: str, folder: Path = RINGTEST_DIR) -> dict:
    """{variable: ``Row``} of a performance sheet (``bsm2_ss_1_year.csv``, ...): the rows of its
    tables headed ``Variable,,Unit,<platforms>``; the variable is the sheet's text, stripped (the
    rows under a limit's "Maximum effluent ... was violated" are named ``<what> limit violated, <row>``);
    the closed-loop sheets' controller tables, headed ``<X> controller,,Unit,<platforms>``, give rows
    named ``<X> controller: <row>`` (their columns after the platforms: average, range, standard
    deviation)."""
    path = Path(folder) / name
    if not path.is_file():
        raise FileNotFoundError(f"{path}: ring-test sheet not found (shipped in {RINGTEST_DIR})")
    check_sheet(path)
    out: dict = {}
    in_table = False
    heading = prefix = ""
    std_col = 9
    with path.open(newline="") as fh:
        for lineno, cells in enumerate(csv.reader(fh), start=1):
            cells = cells + [""] * (11 - len(cells))
            head = cells[0].strip()
            if cells[3].strip() == "GPS-X" and (head.startswith("Variable") or head.endswith(" controller")):
                in_table = True
                prefix, std_col = (f"{head}: ", 10) if head.endswith(" controller") else ("", 9)
                continue
            if not cells[0].strip():
                in_table = False
                continue
            if not in_table:
                continue
            variable = " ".join(cells[0].split())
            if variable.startswith("Maximum effluent"):
                heading = variable.split(" limit")[0].replace("Maximum effluent ", "")
            elif variable in ("during:", "% of total evaluation time:", "number of violations:"):
                variable = f"{heading} limit violated, {variable.rstrip(':')}"  # one block per limit
            variable = prefix + variable
            values = {pl: v for pl, c in zip(PLATFORMS, cells[3:8], strict=True) if (v := _number(c)) is not None}
            if values:
                std = _number(cells[std_col])
                out.setdefault(variable, Row(variable, cells[2].strip(), values,
                                             None if std is None else std.value, f"{path}:{lineno}"))
    return out
