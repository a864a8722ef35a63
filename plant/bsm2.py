"""The BSM2 activated-sludge line: the BSM1 reactors and settler at BSM2 sizes and temperature.

The BSM2 (Jeppsson et al. 2007; Gernaey et al. 2014, "Benchmarking of control strategies for
wastewater treatment plants", IWA Scientific and Technical Report 23) keeps the BSM1's five ASM1
reactors and its 10-layer Takacs settler (``plant.model``, the same CasADi model) with larger
anoxic and aerobic volumes, its own recycle and wastage flows and aeration, an external carbon
source dosed into the first reactor, and the temperature of the wastewater acting on the kinetics,
the oxygen saturation and KLa (``plant.temperature``). ``activated_sludge_steady_state`` solves the
line alone for a constant inflow at a constant temperature, where the temperature dependence is a
change of parameters.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .components import COMPONENTS, IDX, INFLUENT_FIELDS, N_PLANT_STATES, TSS_COMPONENTS, X_TO_TSS, reactor_index
from .model import build_plant_model
from .parameters import PlantParameters, check_fields
from .simulator import PlantError
from .system import initial_guess_state
from .temperature import S_O_sat_at, asm1_at, kla_factor

BSM2_LINE = PlantParameters(volumes_m3=(1500.0, 1500.0, 3000.0, 3000.0, 3000.0), Q_a_m3_d=61944.0,
                            Q_r_m3_d=20648.0, Q_w_m3_d=300.0, KLa_d=(0.0, 0.0, 120.0, 120.0, 60.0))


@dataclass(frozen=True)
class CarbonDosing:
    """The external carbon source dosed into reactor 1 as readily biodegradable substrate S_S.

    Attributes:
        Q_m3_d: Dosed flow [m3/d] (added to the flow through the reactors).
        COD_g_m3: Its COD [g COD/m3].
    """

    Q_m3_d: float = 2.0
    COD_g_m3: float = 400000.0

    def __post_init__(self):
        check_fields(self, nonnegative=("Q_m3_d", "COD_g_m3"))


def with_carbon(inflow: dict, carbon: CarbonDosing) -> dict:
    """The inflow of reactor 1 with the carbon source mixed in (its other components are zero)."""
    q = float(inflow["Q"]) + carbon.Q_m3_d
    out = {n: float(inflow[n]) * float(inflow["Q"]) / q for n in COMPONENTS}
    out["S_S"] += carbon.COD_g_m3 * carbon.Q_m3_d / q
    out["Q"] = q
    return out


@dataclass(frozen=True)
class LineSteadyState:
    """The activated-sludge line at steady state.

    Attributes:
        x: The plant state (``plant.components`` layout, 145 values).
        effluent: {ASM1 name: g/m3, ``TSS``, ``Q`` m3/d} of the settler's overflow.
        wastage: The same of the wasted sludge (the underflow's composition at Q_w).
        tanks: {tank 1..5: {ASM1 name: g/m3, ``TSS``}}.
    """

    x: np.ndarray
    effluent: dict
    wastage: dict
    tanks: dict


def _stream(values, q=None) -> dict:
    out = {n: float(values[i]) for i, n in enumerate(COMPONENTS)}
    out["TSS"] = X_TO_TSS * sum(out[n] for n in TSS_COMPONENTS)
    if q is not None:
        out["Q"] = float(q)
    return out


def activated_sludge_steady_state(inflow: dict, T_C: float, *, line: PlantParameters = BSM2_LINE,
                                  carbon: CarbonDosing = CarbonDosing(), days: float = 300.0) -> LineSteadyState:
    """The line's steady state fed ``inflow`` ({ASM1 name: g/m3, ``Q`` m3/d}) at ``T_C`` [deg C]."""
    missing = [n for n in INFLUENT_FIELDS if n not in inflow]
    if missing:
        raise ValueError(f"activated-sludge inflow: missing field(s) {', '.join(missing)}; expected "
                         f"{', '.join(INFLUENT_FIELDS)} (g/m3, Q m3/d)")
    params = dataclasses.replace(line, asm1=asm1_at(T_C, line.asm1), S_O_sat=S_O_sat_at(T_C))
    model = build_plant_model(params)
    fed = with_carbon(inflow, carbon)
    d = np.array([fed[n] for n in INFLUENT_FIELDS])
    u = np.array([line.Q_a_m3_d, line.Q_r_m3_d, line.Q_w_m3_d, *(k * kla_factor(T_C) for k in line.KLa_d)])
    x = ca.SX.sym("x", N_PLANT_STATES)
    p = ca.SX.sym("p", u.size + d.size)
    rhs = model.rhs(x, p[:u.size], p[u.size:])
    integ = ca.integrator("line", "cvodes", {"x": x, "p": p, "ode": rhs}, 0.0, float(days),
                          {"abstol": 1e-8, "reltol": 1e-8, "max_num_steps": 200000})
    x0 = initial_guess_state()[:N_PLANT_STATES]
    try:
        x1 = np.asarray(integ(x0=x0, p=np.r_[u, d])["xf"]).ravel()
    except RuntimeError as err:
        raise PlantError(f"activated-sludge line: integration over {days:g} d at {T_C:g} deg C failed: {err}",
                         days, x0) from err
    newton = ca.rootfinder("line_ss", "newton", ca.Function("r", [x], [model.rhs(x, u, d)]),
                           {"abstol": 1e-9, "max_iter": 50})
    try:
        xs = np.asarray(newton(x1)).ravel()
    except RuntimeError as err:
        raise PlantError(f"activated-sludge line: the steady-state Newton solve failed at {T_C:g} deg C: {err}",
                         days, x1) from err
    effluent, underflow, _, _ = (np.asarray(v).ravel() for v in model.streams(xs, u, d))
    tanks = {k: _stream([xs[reactor_index(k, n)] for n in COMPONENTS]) for k in range(1, 6)}
    wastage = _stream(underflow[:len(COMPONENTS)], line.Q_w_m3_d)
    return LineSteadyState(x=xs, effluent=_stream(effluent[:len(COMPONENTS)], effluent[-1]),
                           wastage=wastage, tanks=tanks)


__all__ = ["BSM2_LINE", "CarbonDosing", "LineSteadyState", "activated_sludge_steady_state", "with_carbon", "IDX"]
