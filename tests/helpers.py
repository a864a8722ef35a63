"""What several test files build the same way."""
import numpy as np

from plant.bsm1.layout import reactor_index
from plant.bsm1.system import N_SYSTEM_STATES
from plant.simulation.contract import Observation
from plant.units.components import N_INFLUENT


def observation(t_d: float = 0.0, *, state=None, influent=None, weather: str | None = "dry", cost_EUR=None,
                tanks: dict | None = None) -> Observation:
    """An oracle's observation at ``t_d`` [d]: ``state`` (default zeros, the 149 system states) with
    ``tanks`` ({tank: {component: g/m3}}) set in it, ``influent`` (default zeros), the weather label and the
    last interval's cost [EUR] where given."""
    x = np.zeros(N_SYSTEM_STATES) if state is None else np.array(state, float)
    for tank, values in (tanks or {}).items():
        for name, v in values.items():
            x[reactor_index(tank, name)] = v
    d = np.zeros(N_INFLUENT) if influent is None else influent
    return Observation.from_state(t_d, x, d, weather, None if cost_EUR is None else {"cost_EUR": cost_EUR})
