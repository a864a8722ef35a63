"""The BSM1 state vector's layout: five reactors, tank-major, then the settler's layers."""
from __future__ import annotations

from plant.units.components import COMPONENTS, IDX, N_COMP, SOLUBLES

N_TANKS = 5


N_LAYERS = 10


N_REACTOR_STATES = N_TANKS * N_COMP            # 65


N_SETTLER_STATES = N_LAYERS * (1 + len(SOLUBLES))  # 80: TSS and 7 solubles per layer


N_PLANT_STATES = N_REACTOR_STATES + N_SETTLER_STATES  # 145


def reactor_index(tank: int, component: str) -> int:
    """Index in the plant state of ``component`` in ``tank`` (1..5)."""
    if not 1 <= tank <= N_TANKS:
        raise ValueError(f"tank must be 1..{N_TANKS}, got {tank!r}")
    return (tank - 1) * N_COMP + IDX[component]


def settler_tss_index(layer_from_top: int) -> int:
    """Index of the TSS [g SS/m3] of settler layer ``layer_from_top`` (0 = top .. 9 = bottom)."""
    return N_REACTOR_STATES + layer_from_top


def settler_soluble_index(layer_from_top: int, component: str) -> int:
    """Index of soluble ``component`` in settler layer ``layer_from_top`` (0 = top)."""
    return N_REACTOR_STATES + N_LAYERS + layer_from_top * len(SOLUBLES) + SOLUBLES.index(component)


def state_names() -> list[str]:
    """Names of the 145 plant states, e.g. ``tank5.S_O``, ``settler.layer3.TSS``."""
    names = [f"tank{k + 1}.{c}" for k in range(N_TANKS) for c in COMPONENTS]
    names += [f"settler.layer{j + 1}.TSS" for j in range(N_LAYERS)]
    names += [f"settler.layer{j + 1}.{c}" for j in range(N_LAYERS) for c in SOLUBLES]
    return names
