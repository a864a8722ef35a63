"""The BSM2 plant's state vector and the rows its DAE reads and writes.

States (``STATE_LAYOUT``): the primary clarifier's tank (13 ASM1 components), its smoothed inflow
[m3/d] and temperature [deg C]; the 145 states of the activated-sludge line (the BSM1 layout,
``plant.bsm1.layout``) and the temperature of each reactor [deg C]; the digester's 28 differential
states. Algebraic: the digester's pH and ln S_h2. The influent is linear between its 15-min samples.
"""
from __future__ import annotations

from itertools import accumulate

from plant.bsm1.layout import N_PLANT_STATES, N_TANKS
from plant.units.adm1 import N_DIFFERENTIAL
from plant.units.components import COMPONENTS, N_COMP

N_PRIMARY = N_COMP + 2
"""States of the primary clarifier: its 13 components, smoothed inflow and temperature."""
STATE_LAYOUT = (("primary", N_COMP), ("primary_Q_m", 1), ("primary_T", 1), ("line", N_PLANT_STATES),
                ("tank_T", N_TANKS), ("digester", N_DIFFERENTIAL))
"""(segment, length) of the differential state, in order."""
N_STATES = sum(n for _, n in STATE_LAYOUT)
OFFSETS = dict(zip((name for name, _ in STATE_LAYOUT), accumulate((n for _, n in STATE_LAYOUT), initial=0),
                   strict=False))
"""{segment: its first index in the state}."""
N_ALGEBRAIC = 2
"""Algebraic states: the digester's pH and ln S_h2."""
INFLUENT_ROW = COMPONENTS + ("Q", "T")
"""The DAE's influent input: 13 components [g/m3], Q [m3/d], T [deg C]."""
OUTPUT_NAMES = ("Q_pu", "Q_tu", "Q_do", "Q_ad", "T_sludge_fed", "q_gas", "P_gas", "pH", "Q_bypass", "CH4_kg_d",
                "H2_kg_d", "CO2_kg_d", "TSS_inventory_kg")
"""The named outputs [m3/d, deg C, bar, -, kg/d, kg SS]: the flows of the primary sludge, thickened
sludge, dewatering overflow and digester feed, the fed sludge's temperature, the normalised gas flow,
the headspace pressure, the digester's pH, the bypassed influent, the gas produced, and the
suspended solids held in the plant (primary, reactors, settler, digester as ASM1 TSS)."""

__all__ = ["N_PRIMARY", "STATE_LAYOUT", "N_STATES", "OFFSETS", "N_ALGEBRAIC", "INFLUENT_ROW", "OUTPUT_NAMES"]
