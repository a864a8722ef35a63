"""ASM1 component order and the index layout of the BSM1 state vector.

The component order is the one of the official Matlab BSM1 (asm1init.m):
S_I, S_S, X_I, X_S, X_BH, X_BA, X_P, S_O, S_NO, S_NH, S_ND, X_ND, S_ALK.
Units: COD components g COD/m3, S_O g (-COD)/m3, nitrogen components g N/m3, S_ALK mol HCO3-/m3.
"""
from __future__ import annotations

COMPONENTS = ("S_I", "S_S", "X_I", "X_S", "X_BH", "X_BA", "X_P",
              "S_O", "S_NO", "S_NH", "S_ND", "X_ND", "S_ALK")
N_COMP = len(COMPONENTS)
IDX = {name: i for i, name in enumerate(COMPONENTS)}

SOLUBLES = ("S_I", "S_S", "S_O", "S_NO", "S_NH", "S_ND", "S_ALK")
PARTICULATES = ("X_I", "X_S", "X_BH", "X_BA", "X_P", "X_ND")
SOLUBLE_IDX = tuple(IDX[c] for c in SOLUBLES)
PARTICULATE_IDX = tuple(IDX[c] for c in PARTICULATES)
# Particulates that make up TSS (X_ND is nitrogen, not solids).
TSS_COMPONENTS = ("X_I", "X_S", "X_BH", "X_BA", "X_P")
X_TO_TSS = 0.75  # g SS/g COD

# Influent vector: the 13 components followed by Q [m3/d].
INFLUENT_FIELDS = COMPONENTS + ("Q",)
N_INFLUENT = len(INFLUENT_FIELDS)


__all__ = ["COMPONENTS", "IDX"]
