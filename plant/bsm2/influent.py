"""The BSM2 influent files (``plant/data/bsm2/``): 22 comma-separated columns, optionally gzip'd.

Columns: t [d]; the 13 ASM1 components (g/m3, S_ALK mol/m3); TSS [g/m3]; Q [m3/d]; T [deg C]; five
dummy states. The reader returns the ASM1 part as an ``plant.inputs.influent.Influent`` (its TSS column is
recomputed from the particulates where the plant needs it, as for BSM1) and the temperature beside
it. Errors name the file and the line; a shipped file that is not the one its provenance records
gives a ``ShippedDataWarning``.
"""
from __future__ import annotations

import gzip
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from plant.infrastructure import shipped
from plant.inputs.influent import MAX_LINE_CHARS, Influent, InfluentFileError
from plant.units.components import INFLUENT_FIELDS

BSM2_DATA_DIR = shipped.DATA_DIR / "bsm2"
DYNAMIC = BSM2_DATA_DIR / "dyninfluent_bsm2.csv.gz"
CONSTANT = BSM2_DATA_DIR / "constinfluent_bsm2.csv.gz"
N_COLUMNS = 22
_Q, _T = 15, 16  # 0-based columns of Q and T


@dataclass(frozen=True)
class BSM2Influent:
    """A BSM2 influent.

    Attributes:
        influent: The 13 ASM1 components and Q (``plant.inputs.influent.Influent``; g/m3, m3/d).
        T_C: The wastewater's temperature per sample [deg C].
    """

    influent: Influent
    T_C: np.ndarray

    def row(self, k: int) -> dict:
        """{component: value, Q, T} of sample ``k``."""
        out = dict(zip(INFLUENT_FIELDS, self.influent.data[k].tolist(), strict=True))
        out["T"] = float(self.T_C[k])
        return out


def read_bsm2_influent(path=DYNAMIC) -> BSM2Influent:
    """Read a BSM2 influent file (``DYNAMIC`` or ``CONSTANT`` or a user's of the same layout)."""
    path = Path(path)
    shipped.check(path)
    opener = gzip.open if path.suffix == ".gz" else open
    rows = []
    try:
        with opener(path, "rt", encoding="ascii") as fh:
            for lineno, line in enumerate(fh, start=1):
                if len(line) > MAX_LINE_CHARS:
                    raise InfluentFileError(f"{path}:{lineno}: line longer than {MAX_LINE_CHARS} characters; "
                                            f"expected {N_COLUMNS} comma-separated numbers")
                if not line.strip():
                    continue
                cells = line.split(",")
                if len(cells) != N_COLUMNS:
                    raise InfluentFileError(f"{path}:{lineno}: expected {N_COLUMNS} comma-separated columns (t, 13 "
                                            f"ASM1 components, TSS, Q, T, 5 dummies), got {len(cells)}")
                try:
                    values = [float(c) for c in cells]
                except ValueError:
                    bad = next(i for i, c in enumerate(cells, 1) if not _is_number(c))
                    raise InfluentFileError(f"{path}:{lineno}: column {bad} is not a number: "
                                            f"{cells[bad - 1].strip()!r}") from None
                if not all(np.isfinite(values)) or min(values[1:_T]) < 0:
                    raise InfluentFileError(f"{path}:{lineno}: every value must be finite and the concentrations "
                                            "and Q >= 0")
                if rows and values[0] <= rows[-1][0]:
                    raise InfluentFileError(f"{path}:{lineno}: time {values[0]:g} d does not increase")
                rows.append(values)
    except (OSError, EOFError, UnicodeDecodeError, gzip.BadGzipFile) as exc:
        raise InfluentFileError(f"{path}: cannot read a BSM2 influent file: {exc}") from None
    if not rows:
        raise InfluentFileError(f"{path}: no rows; expected {N_COLUMNS} comma-separated numbers per line")
    a = np.array(rows)
    data = np.column_stack([a[:, 1:14], a[:, _Q]])
    return BSM2Influent(Influent(a[:, 0], data, source=str(path)), a[:, _T].copy())


def _is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False
