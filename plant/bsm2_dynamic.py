"""The BSM2 plant in time: one CasADi DAE of every unit, integrated with IDAS.

The units are those validated at steady state (``experiments.bsm2_validation``), joined as the
ring test's open loop joins them: the influent above ``Q_bypass_m3_d`` goes straight to the
effluent; the rest, with the reject water of the thickener and the dewatering (the storage tank
bypassed), feeds the primary clarifier; its effluent and the carbon dose feed the five reactors and
the settler; the waste sludge is thickened, mixed with the primary sludge, mapped to ADM1 at the
digester's pH, digested, mapped back and dewatered.

States (``STATE_LAYOUT``): the primary clarifier's tank (13 ASM1 components), its smoothed inflow
[m3/d] and temperature [deg C]; the 145 states of the BSM1 reactors and settler (``plant.model``
layout) and the temperature of each reactor; the digester's 28 differential states. Algebraic: the
digester's pH and ln S_h2. The influent is linear between its 15-min samples.

Choices made here, not in the ring test's description:
- the settler carries no temperature: the return and waste sludge leave at tank 5's temperature
  (the settler has no kinetics; the temperature reaches the reactors through the return sludge);
- the interfaces take the digester's pH at the same instant (the sheet's set-up: "identical to
  current pH in ADM"), not through the 0.01-d filter of the Simulink model.
"""
from __future__ import annotations

import math
import types
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .adm1 import DIFFERENTIAL, LIQUID, N_DIFFERENTIAL, build_digester_model
from .bsm2 import BSM2_LINE, CarbonDosing, PlantSteadyState
from .components import (
    COMPONENTS,
    IDX,
    N_COMP,
    N_LAYERS,
    N_PLANT_STATES,
    N_REACTOR_STATES,
    N_TANKS,
    SOLUBLE_IDX,
    SOLUBLES,
    TSS_COMPONENTS,
    X_TO_TSS,
)
from .interfaces import InterfaceParameters, adm_to_asm_expressions, asm_to_adm_expressions
from .model import _settler_outflow, asm1_process_rates, asm1_stoichiometry, settler_rhs, tss_of
from .parameters import PlantParameters
from .primary import PrimaryClarifierParameters, primary_outflows
from .separators import DEWATERING, THICKENER, split
from .temperature import AT_10_C, KLA_THETA, SO_SAT_FACTOR

Q_BYPASS_M3_D = 60000.0  # influent above this flow goes straight to the effluent [m3/d]
N_PRIMARY = N_COMP + 2
STATE_LAYOUT = (("primary", N_COMP), ("primary_Q_m", 1), ("primary_T", 1), ("line", N_PLANT_STATES),
                ("tank_T", N_TANKS), ("digester", N_DIFFERENTIAL))
N_STATES = sum(n for _, n in STATE_LAYOUT)
OFFSETS = {}
_o = 0
for _name, _n in STATE_LAYOUT:
    OFFSETS[_name] = _o
    _o += _n
INFLUENT_ROW = COMPONENTS + ("Q", "T")  # the DAE's influent input [g/m3, m3/d, deg C]


def _asm1_at_symbolic(T, base):
    """ASM1 parameters with the six temperature-sensitive rates as expressions of ``T`` [deg C]."""
    values = {f: getattr(base, f) for f in base.__dataclass_fields__}
    for name, k10 in AT_10_C.items():
        k15 = values[name]
        values[name] = k15 * ca.exp(math.log(k15 / k10) / 5.0 * (T - 15.0))
    return types.SimpleNamespace(**values)


def _so_sat(T):
    Tk = (T + 273.15) / 100.0
    return SO_SAT_FACTOR * 56.12 * 6791.5 * ca.exp(-66.7354 + 87.4755 / Tk + 24.4526 * ca.log(Tk))


def _mix(*streams):
    q = sum(s["Q"] for s in streams)
    out = {n: sum(s[n] * s["Q"] for s in streams) / q for n in COMPONENTS}
    out["Q"] = q
    return out


@dataclass(frozen=True)
class BSM2Model:
    """The BSM2 plant's CasADi Functions.

    Attributes:
        dae: ``(x[N_STATES], z[2], d[15]) -> (ode, alg)``: per day; ``d`` the influent row ``INFLUENT_ROW``.
        outputs: ``(x, z, d) -> (effluent[15], sludge[15], named[...])``: the effluent (with the
            bypass; 13 components, Q, T) and the sludge for disposal (13, Q, TSS), and ``OUTPUT_NAMES``.
    """

    dae: ca.Function
    outputs: ca.Function


OUTPUT_NAMES = ("Q_pu", "Q_tu", "Q_do", "Q_ad", "T_sludge_fed", "q_gas", "P_gas", "pH", "Q_bypass", "CH4_kg_d",
                "H2_kg_d", "CO2_kg_d", "TSS_inventory_kg")
"""The named outputs [m3/d, deg C, bar, -, kg/d, kg SS]: the flows of the primary sludge, thickened
sludge, dewatering overflow and digester feed, the fed sludge's temperature, the normalised gas flow,
the headspace pressure, the digester's pH, the bypassed influent, the gas produced, and the
suspended solids held in the plant (primary, reactors, settler, digester as ASM1 TSS)."""


def build_bsm2_model(line: PlantParameters = BSM2_LINE, carbon: CarbonDosing | None = None,
                     primary: PrimaryClarifierParameters | None = None,
                     interfaces: InterfaceParameters | None = None) -> BSM2Model:
    """Build the open-loop BSM2 plant (the ring test's set-up: constant flows and KLa; defaults: BSM2's)."""
    carbon = CarbonDosing() if carbon is None else carbon
    primary = PrimaryClarifierParameters() if primary is None else primary
    interfaces = InterfaceParameters() if interfaces is None else interfaces
    digester = build_digester_model()
    x = ca.SX.sym("x", N_STATES)
    z = ca.SX.sym("z", 2)
    d = ca.SX.sym("d", len(INFLUENT_ROW))
    seg = {name: x[OFFSETS[name]:OFFSETS[name] + n] for name, n in STATE_LAYOUT}
    influent = {n: d[i] for i, n in enumerate(INFLUENT_ROW)}
    q_plant = ca.fmin(influent["Q"], Q_BYPASS_M3_D)
    q_bypass = influent["Q"] - q_plant

    # the line's states and the waste sludge
    xl = seg["line"]
    tanks = [xl[k * N_COMP:(k + 1) * N_COMP] for k in range(N_TANKS)]
    X = [xl[N_REACTOR_STATES + j] for j in range(N_LAYERS)]
    n_sol = len(SOLUBLES)
    base = N_REACTOR_STATES + N_LAYERS
    Z = [[xl[base + j * n_sol + s] for s in range(n_sol)] for j in range(N_LAYERS)]
    c5 = tanks[-1]
    TSS_f = tss_of(c5)
    underflow = _settler_outflow(c5, TSS_f, X[-1], Z[-1])
    effluent = _settler_outflow(c5, TSS_f, X[0], Z[0])
    wastage = {n: underflow[i] for i, n in enumerate(COMPONENTS)}
    tu, te = split(wastage, X[-1], line.Q_w_m3_d, THICKENER)

    # the digester and the sludge line
    tank_p = {n: seg["primary"][i] for i, n in enumerate(COMPONENTS)}
    T_p = seg["primary_T"][0]
    xd = seg["digester"]
    liquid, dout = digester.outputs(xd, z)
    pH = z[0]
    # The primary clarifier's inflow holds the dewatering's reject water, whose flow depends on the
    # digester's feed, which holds the primary sludge (f_PS of that inflow): the flows close in one
    # linear balance, Q_p = q_plant + Q_te + s (f_PS Q_p + Q_tu), s the share of the digested
    # sludge that the dewatering returns (its solids follow from the digester's state alone).
    T_tanks = seg["tank_T"]
    y = {n: liquid[i] for i, n in enumerate(LIQUID)}
    y["Q"] = 1.0  # the interface's concentrations do not depend on the flow
    digested_c = adm_to_asm_expressions(y, pH, 0.0, interfaces)
    tss_d = X_TO_TSS * sum(digested_c[n] for n in TSS_COMPONENTS)
    share_over = 1.0 - DEWATERING.TSS_removal * tss_d / DEWATERING.underflow_TSS_g_m3
    Q_p = (q_plant + te["Q"] + share_over * tu["Q"]) / (1.0 - share_over * primary.f_PS)
    Q_ad = primary.f_PS * Q_p + tu["Q"]
    du, de = split({n: digested_c[n] for n in COMPONENTS}, tss_d, Q_ad, DEWATERING)
    feed = _mix({**{n: influent[n] for n in COMPONENTS}, "Q": q_plant}, te, de)
    pu, pe = primary_outflows({**tank_p, "T": T_p}, Q_p, seg["primary_Q_m"][0], primary)
    # temperatures: the thickener's reject water leaves at tank 5's, the dewatering's at the fed
    # sludge's (ADM2ASM returns the temperature of the digester's feed)
    T_tu = T_tanks[-1]
    T_fed = (pu["Q"] * T_p + tu["Q"] * T_tu) / Q_ad
    T_feed = (q_plant * influent["T"] + te["Q"] * T_tu + de["Q"] * T_fed) / Q_p
    d_primary = Q_p / primary.V_m3 * (ca.vertcat(*[feed[n] for n in COMPONENTS]) - seg["primary"])
    d_Qm = (Q_p - seg["primary_Q_m"][0]) / primary.t_m_d
    d_Tp = Q_p / primary.V_m3 * (T_feed - T_p)

    fed = _mix(pu, tu)
    fed["T"] = T_fed
    adm_in = asm_to_adm_expressions(fed, pH, interfaces)
    u_d = ca.vertcat(*[adm_in[n] for n in LIQUID], Q_ad)
    ode_d, alg_d = digester.dae(xd, z, u_d)

    # the reactors and the settler at their temperatures
    q_as = pe["Q"] + carbon.Q_m3_d
    c_in = (ca.vertcat(*[pe[n] for n in COMPONENTS]) * pe["Q"]) / q_as
    c_in[IDX["S_S"]] += carbon.COD_g_m3 * carbon.Q_m3_d / q_as
    Q_a, Q_r, Q_w = line.Q_a_m3_d, line.Q_r_m3_d, line.Q_w_m3_d
    Q_tank = q_as + Q_a + Q_r
    Q_u = Q_r + Q_w
    Q_f = q_as + Q_r
    Q_e = Q_f - Q_u
    inflow = (q_as * c_in + Q_a * c5 + Q_r * underflow) / Q_tank
    T_in = (q_as * T_p + (Q_a + Q_r) * T_tanks[-1]) / Q_tank
    dx_tanks, dT = [], []
    for k in range(N_TANKS):
        V = line.volumes_m3[k]
        p = _asm1_at_symbolic(T_tanks[k], line.asm1)
        rho = asm1_process_rates(tanks[k], p)
        dc = Q_tank / V * (inflow - tanks[k]) + ca.mtimes(asm1_stoichiometry(line.asm1), rho)
        kla = line.KLa_d[k] * KLA_THETA ** (T_tanks[k] - 15.0)
        dc[IDX["S_O"]] += kla * (_so_sat(T_tanks[k]) - tanks[k][IDX["S_O"]])
        dx_tanks.append(dc)
        dT.append(Q_tank / V * (T_in - T_tanks[k]))
        inflow, T_in = tanks[k], T_tanks[k]
    Z_f = [c5[k] for k in SOLUBLE_IDX]
    dX, dZ = settler_rhs(X, Z, Q_f, Q_e, Q_u, TSS_f, Z_f, line.settler)
    d_line = ca.vertcat(*dx_tanks, *dX, *[dZ[j][s] for j in range(N_LAYERS) for s in range(n_sol)])

    ode = ca.vertcat(d_primary, d_Qm, d_Tp, d_line, *dT, ode_d)
    dae = ca.Function("bsm2_dae", [x, z, d], [ode, alg_d], ["x", "z", "d"], ["ode", "alg"])
    q_eff = Q_e + q_bypass
    eff = [(Q_e * effluent[i] + q_bypass * influent[n]) / q_eff for i, n in enumerate(COMPONENTS)]
    T_eff = (Q_e * T_tanks[-1] + q_bypass * influent["T"]) / q_eff
    sludge = [du[n] for n in COMPONENTS] + [du["Q"], DEWATERING.underflow_TSS_g_m3]
    gas = {n: xd[DIFFERENTIAL.index(n)] for n in ("S_gas_h2", "S_gas_ch4", "S_gas_co2")}
    q_head = dout[15] * digester.params.P_atm_bar / dout[14]  # m3/d at the headspace's pressure
    st = line.settler
    inventory = (X_TO_TSS * sum(tank_p[n] for n in TSS_COMPONENTS) * primary.V_m3
                 + sum(tss_of(tanks[k]) * line.volumes_m3[k] for k in range(N_TANKS))
                 + sum(X) * st.area_m2 * st.layer_height_m + tss_d * digester.params.V_liq_m3) / 1000.0
    named = {"Q_pu": pu["Q"], "Q_tu": tu["Q"], "Q_do": de["Q"], "Q_ad": Q_ad, "T_sludge_fed": T_fed,
             "q_gas": dout[15], "P_gas": dout[14], "pH": pH, "Q_bypass": q_bypass,
             "CH4_kg_d": q_head * gas["S_gas_ch4"] / 4.0, "H2_kg_d": q_head * gas["S_gas_h2"] / 8.0,
             "CO2_kg_d": q_head * gas["S_gas_co2"] * 44.0, "TSS_inventory_kg": inventory}
    outputs = ca.Function("bsm2_outputs", [x, z, d],
                          [ca.vertcat(*eff, q_eff, T_eff), ca.vertcat(*sludge),
                           ca.vertcat(*[named[n] for n in OUTPUT_NAMES])],
                          ["x", "z", "d"], ["effluent", "sludge", "named"])
    return BSM2Model(dae=dae, outputs=outputs)


def state_of(ss: PlantSteadyState) -> tuple[np.ndarray, np.ndarray]:
    """The DAE's (x, z) at a steady state of ``plant.bsm2.plant_steady_state``."""
    x = np.zeros(N_STATES)
    feed = ss.streams["primary_feed"]
    x[OFFSETS["primary"]:OFFSETS["primary"] + N_COMP] = [feed[n] for n in COMPONENTS]
    x[OFFSETS["primary_Q_m"]] = feed["Q"]
    x[OFFSETS["primary_T"]] = feed["T"]
    x[OFFSETS["line"]:OFFSETS["line"] + N_PLANT_STATES] = ss.line.x
    x[OFFSETS["tank_T"]:OFFSETS["tank_T"] + N_TANKS] = ss.streams["primary_effluent"]["T"]
    x[OFFSETS["digester"]:] = ss.digester.x
    return x, np.asarray(ss.digester.z, float).copy()




@dataclass(frozen=True)
class Samples:
    """A BSM2 run sampled every 15 min (one row per sample time ``t_d``).

    Attributes:
        t_d: Sample times [d].
        influent: The influent rows (``INFLUENT_ROW``: g/m3, m3/d, deg C).
        effluent: The effluent (13 components g/m3, Q m3/d, T deg C), the bypass included.
        sludge: The sludge for disposal (13 components, Q m3/d, TSS g/m3).
        named: ``OUTPUT_NAMES`` columns.
        x_end: The final differential state (``STATE_LAYOUT``).
        z_end: The final algebraic state (the digester's pH and ln S_h2).
    """

    t_d: np.ndarray
    influent: np.ndarray
    effluent: np.ndarray
    sludge: np.ndarray
    named: np.ndarray
    x_end: np.ndarray
    z_end: np.ndarray

    def column(self, name: str) -> np.ndarray:
        return self.named[:, OUTPUT_NAMES.index(name)]


def simulate(model: BSM2Model, rows: np.ndarray, t_d: np.ndarray, x0, z0, *, steps_per_call: int = 96,
             reltol: float = 1e-6, abstol: float = 1e-8, progress=None) -> Samples:
    """Integrate the plant over the influent ``rows`` (``INFLUENT_ROW`` columns at times ``t_d``, a
    uniform grid), linear between samples, from ``x0, z0``; one IDAS call per ``steps_per_call``
    samples, the outputs at every sample. ``progress(done, total)`` is called after each call.
    Raises ``PlantError`` with the time and state where IDAS fails."""
    from .simulator import PlantError

    rows, t_d = np.asarray(rows, float), np.asarray(t_d, float)
    dt = float(t_d[1] - t_d[0])
    if not np.allclose(np.diff(t_d), dt, atol=2e-5):
        raise ValueError("BSM2 influent: the samples must be on a uniform grid")
    K = steps_per_call
    xs, zs, tau = ca.SX.sym("x", N_STATES), ca.SX.sym("z", 2), ca.SX.sym("t")
    p = ca.SX.sym("p", (K + 1) * len(INFLUENT_ROW))
    P = ca.reshape(p, len(INFLUENT_ROW), K + 1)
    knots = ca.DM(np.arange(K + 1) / K)
    d = ca.vertcat(*[ca.pw_lin(tau, knots, P[i, :].T) for i in range(len(INFLUENT_ROW))])
    ode, alg = model.dae(xs, zs, d)
    grid = list(np.arange(1, K + 1) / K)
    F = ca.integrator("bsm2", "idas", {"x": xs, "z": zs, "p": p, "t": tau, "ode": K * dt * ode, "alg": alg},
                      0.0, grid, {"abstol": abstol, "reltol": reltol, "max_num_steps": 100000})
    n = len(t_d)
    eff, sl, nm = (np.zeros((n, k)) for k in (len(COMPONENTS) + 2, len(COMPONENTS) + 2, len(OUTPUT_NAMES)))
    x, z = np.asarray(x0, float), np.asarray(z0, float)

    def record(k, xk, zk):
        e, s_, m = model.outputs(xk, zk, rows[k])
        eff[k], sl[k], nm[k] = (np.asarray(v).ravel() for v in (e, s_, m))

    record(0, x, z)
    k = 0
    calls = (n - 1 + K - 1) // K
    for c in range(calls):
        m = min(K, n - 1 - k)
        block = rows[k:k + m + 1]
        if m < K:  # the last call: pad with the last sample (only the first m outputs are used)
            block = np.vstack([block, np.repeat(block[-1:], K - m, axis=0)])
        try:
            sol = F(x0=x, z0=z, p=block.ravel())
        except RuntimeError as err:
            raise PlantError(f"BSM2: IDAS failed between t = {t_d[k]:g} and {t_d[k + m]:g} d: {err}",
                             float(t_d[k]), x) from err
        xf, zf = np.asarray(sol["xf"]), np.asarray(sol["zf"])
        for j in range(m):
            record(k + j + 1, xf[:, j], zf[:, j])
        x, z = xf[:, m - 1], zf[:, m - 1]
        k += m
        if progress is not None:
            progress(c + 1, calls)
    return Samples(t_d=t_d, influent=rows, effluent=eff, sludge=sl, named=nm, x_end=x, z_end=z)


__all__ = ["BSM2Model", "build_bsm2_model", "state_of", "simulate", "Samples", "STATE_LAYOUT", "N_STATES",
           "INFLUENT_ROW", "OUTPUT_NAMES", "Q_BYPASS_M3_D"]
