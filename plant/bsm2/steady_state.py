"""The BSM2 activated-sludge line: the BSM1 reactors and settler at BSM2 sizes and temperature.

The BSM2 (Jeppsson et al. 2007; Gernaey et al. 2014, "Benchmarking of control strategies for
wastewater treatment plants", IWA Scientific and Technical Report 23) keeps the BSM1's five ASM1
reactors and its 10-layer Takacs settler (``plant.bsm1.model``, the same CasADi model) with larger
anoxic and aerobic volumes, its own recycle and wastage flows and aeration, an external carbon
source dosed into the first reactor, and the temperature of the wastewater acting on the kinetics,
the oxygen saturation and KLa (``plant.units.temperature``). ``activated_sludge_steady_state`` solves the
line alone for a constant inflow at a constant temperature, where the temperature dependence is a
change of parameters.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import casadi as ca
import numpy as np

from plant.bsm1.layout import N_PLANT_STATES, N_TANKS, reactor_index
from plant.bsm1.model import build_plant_model
from plant.bsm1.parameters import PlantParameters
from plant.bsm1.system import initial_guess_state
from plant.bsm2.control import BSM2Control, loop_steady_state, open_loop_line
from plant.bsm2.layout import N_STATES, OFFSETS
from plant.bsm2.parameters import BSM2_CARBON, BSM2_LINE, CarbonDosing, with_carbon
from plant.errors import PlantError
from plant.units.adm1 import build_digester_model
from plant.units.components import COMPONENTS, INFLUENT_FIELDS, N_COMP
from plant.units.digester import digester_steady_state
from plant.units.interfaces import adm_to_asm, asm_to_adm
from plant.units.primary import primary_steady_state
from plant.units.separators import DEWATERING, THICKENER, separate
from plant.units.streams import mix, stream_tss
from plant.units.temperature import S_O_sat_at, asm1_at, kla_factor


@dataclass(frozen=True)
class LineSteadyState:
    """The activated-sludge line at steady state.

    Attributes:
        x: The plant state (``plant.units.components`` layout, 145 values).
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
    out["TSS"] = stream_tss(out)
    if q is not None:
        out["Q"] = float(q)
    return out


def activated_sludge_steady_state(inflow: dict, T_C: float, *, line: PlantParameters = BSM2_LINE,
                                  carbon: CarbonDosing = BSM2_CARBON, days: float = 300.0,
                                  x0=None) -> LineSteadyState:
    """The line's steady state fed ``inflow`` ({ASM1 name: g/m3, ``Q`` m3/d}) at ``T_C`` [deg C];
    from ``x0`` (a nearby steady state) Newton alone, without the integration."""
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
    if x0 is not None:
        x1 = np.asarray(x0, float)
    else:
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


@dataclass(frozen=True)
class PlantSteadyState:
    """The whole BSM2 plant at steady state, stream by stream (the ring test's modular sheet).

    Attributes:
        streams: {name: {component: value}}: ``influent``, ``primary_feed``, ``primary_effluent``,
            ``primary_underflow``, ``effluent``, ``wastage``, ``thickener_underflow``,
            ``thickener_effluent``, ``sludge_fed``, ``digester_feed`` (ADM1), ``digester`` (ADM1 with
            pH, pressures, q_gas), ``digested`` (ASM1), ``sludge_disposal``, ``dewatering_effluent``;
            ASM1 streams in g/m3 with ``Q`` m3/d and ``T`` deg C.
        line: The activated-sludge line (``LineSteadyState``).
        digester: The digester (``plant.units.digester.DigesterState``).
        iterations: Passes of the recycle loop until it closed.
    """

    streams: dict
    line: LineSteadyState
    digester: object
    iterations: int




def plant_steady_state(influent: dict, *, line: PlantParameters = BSM2_LINE, carbon: CarbonDosing = BSM2_CARBON,
                       tol: float = 1e-11, max_iter: int = 200) -> PlantSteadyState:
    """The BSM2 plant's steady state on a constant ``influent`` ({ASM1 name: g/m3, Q m3/d, T deg C}),
    with the open-loop set-up of the ring test (storage tank bypassed, no influent bypass): every
    unit at its own steady state, the reject water of the thickener and dewatering returned to the
    primary clarifier until the loop closes (successive substitution to ``tol`` relative)."""
    missing = [n for n in (*COMPONENTS, "Q", "T") if n not in influent]
    if missing:
        raise ValueError(f"BSM2 influent: missing field(s) {', '.join(missing)}")
    model = build_digester_model()
    zero = {**{n: 0.0 for n in COMPONENTS}, "Q": 0.0, "T": float(influent["T"])}
    reject = [zero, zero]
    x_line = dg = None
    pH = 7.0
    for it in range(1, max_iter + 1):
        feed = mix([influent, *(r for r in reject if r["Q"] > 0)], (*COMPONENTS, "T"))
        pu, pe = primary_steady_state(feed)
        ls = activated_sludge_steady_state(pe, pe["T"], line=line, carbon=carbon, x0=x_line)
        x_line = ls.x
        wastage = {**ls.wastage, "T": pe["T"]}
        tu, te = separate(wastage, THICKENER)
        fed = mix([pu, tu], (*COMPONENTS, "T"))
        adm_in = asm_to_adm(fed, pH)
        dg = digester_steady_state(model, adm_in, **({} if dg is None else {"x0": dg.x, "z0": dg.z, "days": 0.0}))
        pH = dg.outputs["pH"]
        digested = adm_to_asm({**dg.liquid, "Q": adm_in["Q"]}, pH, fed["T"])
        du, de = separate(digested, DEWATERING)
        new = [te, de]
        change = max(abs(a[k] - b[k]) / max(abs(b[k]), 1e-9) for a, b in zip(new, reject, strict=True)
                     for k in (*COMPONENTS, "Q"))
        reject = new
        if change < tol and it > 2:
            break
    else:
        raise PlantError(f"BSM2 steady state: the recycle loop did not close in {max_iter} passes "
                         f"(last relative change {change:.3g})", 0.0, x_line)
    streams = {"influent": dict(influent), "primary_feed": feed, "primary_effluent": pe, "primary_underflow": pu,
               "effluent": {**ls.effluent, "T": pe["T"]}, "wastage": wastage, "thickener_underflow": tu,
               "thickener_effluent": te, "sludge_fed": fed, "digester_feed": adm_in,
               "digester": {**dg.liquid, **dg.outputs, "Q": adm_in["Q"], "T": adm_in["T"]},
               "digested": digested, "sludge_disposal": du, "dewatering_effluent": de,
               **{f"tank{k}": {**ls.tanks[k], "T": pe["T"],
                               "Q": pe["Q"] + carbon.Q_m3_d + line.Q_a_m3_d + line.Q_r_m3_d} for k in range(1, 6)}}
    return PlantSteadyState(streams=streams, line=ls, digester=dg, iterations=it)


def closed_loop_steady_state(influent: dict, control: BSM2Control, *, line: PlantParameters = BSM2_LINE,
                             carbon: CarbonDosing = BSM2_CARBON, tol_g_m3: float = 1e-9,
                             max_iter: int = 30) -> tuple[np.ndarray, np.ndarray, PlantSteadyState]:
    """(x, z, the plant's steady state) of the closed loop ``control`` on a constant ``influent``: the
    open-loop steady state at the KLa whose command puts tank 4's DO at its set-point (a secant search on
    the command [1/d], to ``tol_g_m3``), the timer's first Q_w, the loop's states at rest. With an
    ammonium cascade: the steady state at ``do_setpoint_g_m3`` and the cascade's integral that gives that
    set-point there (a bumpless start; the cascade then moves the plant to its own NH4 set-point)."""
    if control.cascade is not None:
        x, z, ss = closed_loop_steady_state(influent, dataclasses.replace(control, cascade=None), line=line,
                                            carbon=carbon, tol_g_m3=tol_g_m3, max_iter=max_iter)
        c = control.cascade
        nh5 = ss.streams["tank5"]["S_NH"]
        integral = (control.do_setpoint_g_m3 - c.pi.offset - c.pi.K * (nh5 - control.nh4_setpoint_g_m3)
                    - c.feedforward(influent["Q"], influent["S_NH"]))
        kla4 = x[N_STATES] + control.do_pi.offset
        return np.r_[x[:N_STATES], loop_steady_state(control, kla4, integral)], z, ss

    def error(kla4: float):
        ss = plant_steady_state(influent, line=open_loop_line(line, control, kla4), carbon=carbon)
        return ss, ss.streams["tank4"]["S_O"] - control.do_setpoint_g_m3

    k0, k1 = 0.8 * control.do_pi.offset, 1.2 * control.do_pi.offset
    _, e0 = error(k0)
    ss, e1 = error(k1)
    for _ in range(max_iter):
        if abs(e1) < tol_g_m3:
            break
        if e1 == e0:
            raise PlantError(f"BSM2 closed-loop steady state: the DO of tank 4 does not move with KLa4 near {k1:g} 1/d",
                             0.0, ss.line.x)
        k0, k1, e0 = k1, k1 - e1 * (k1 - k0) / (e1 - e0), e1
        if not control.do_pi.u_min <= k1 <= control.do_pi.u_max:
            raise PlantError(f"BSM2 closed-loop steady state: KLa4 {k1:g} 1/d leaves the loop's range "
                             f"[{control.do_pi.u_min:g}, {control.do_pi.u_max:g}]: the set-point "
                             f"{control.do_setpoint_g_m3:g} g O2/m3 is out of reach", 0.0, ss.line.x)
        ss, e1 = error(k1)
    else:
        raise PlantError(f"BSM2 closed-loop steady state: no KLa4 within {max_iter} secant steps (DO error "
                         f"{e1:.3g} g O2/m3)", 0.0, ss.line.x)
    x, z = state_of(ss)
    return np.r_[x, loop_steady_state(control, k1)], z, ss


__all__ = ["LineSteadyState", "PlantSteadyState", "activated_sludge_steady_state", "plant_steady_state", "state_of",
           "closed_loop_steady_state"]


def state_of(ss: PlantSteadyState) -> tuple[np.ndarray, np.ndarray]:
    """The DAE's (x, z) at a steady state of ``plant.bsm2.steady_state.plant_steady_state``."""
    x = np.zeros(N_STATES)
    feed = ss.streams["primary_feed"]
    x[OFFSETS["primary"]:OFFSETS["primary"] + N_COMP] = [feed[n] for n in COMPONENTS]
    x[OFFSETS["primary_Q_m"]] = feed["Q"]
    x[OFFSETS["primary_T"]] = feed["T"]
    x[OFFSETS["line"]:OFFSETS["line"] + N_PLANT_STATES] = ss.line.x
    x[OFFSETS["tank_T"]:OFFSETS["tank_T"] + N_TANKS] = ss.streams["primary_effluent"]["T"]
    x[OFFSETS["digester"]:] = ss.digester.x
    return x, np.asarray(ss.digester.z, float).copy()
