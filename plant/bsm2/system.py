"""The BSM2 plant in time: one CasADi DAE of every unit, integrated with IDAS.

The units are those validated at steady state (``experiments.bsm2_validation``), joined as the
ring test's open loop joins them: the influent above ``Q_bypass_m3_d`` goes straight to the
effluent; the rest, with the reject water of the thickener and the dewatering (the storage tank
bypassed), feeds the primary clarifier; its effluent and the carbon dose feed the five reactors and
the settler; the waste sludge is thickened, mixed with the primary sludge, mapped to ADM1 at the
digester's pH, digested, mapped back and dewatered.

The state is ``plant.bsm2.layout``'s; the activated-sludge line is the one both plants run
(``plant.units.activated_sludge``), here at the BSM2's sizes and each reactor's temperature.

Choices made here, not in the ring test's description:
- the settler carries no temperature: the return and waste sludge leave at tank 5's temperature
  (the settler has no kinetics; the temperature reaches the reactors through the return sludge);
- the interfaces take the digester's pH at the same instant (the sheet's set-up: "identical to
  current pH in ADM"), not through the 0.01-d filter of the Simulink model.
"""
from __future__ import annotations

import types
from dataclasses import dataclass

import casadi as ca

from plant.bsm1.layout import N_LAYERS, N_TANKS, reactor_index
from plant.bsm1.parameters import PlantParameters
from plant.bsm2.control import CONTROL_OUTPUT_NAMES, BSM2Control, loop_expressions
from plant.bsm2.layout import INFLUENT_ROW, N_ALGEBRAIC, N_STATES, OFFSETS, OUTPUT_NAMES, STATE_LAYOUT
from plant.bsm2.parameters import BSM2_CARBON, BSM2_LINE, Q_BYPASS_M3_D, CarbonDosing
from plant.units.activated_sludge import LineState, line_flows, line_rhs, unpack_line
from plant.units.adm1 import DIFFERENTIAL, LIQUID, DigesterModel, build_digester_model
from plant.units.components import COMPONENTS, IDX
from plant.units.interfaces import InterfaceParameters, adm_to_asm_expressions, asm_to_adm_expressions
from plant.units.primary import PrimaryClarifierParameters, primary_outflows
from plant.units.separators import DEWATERING, THICKENER, split
from plant.units.streams import mix, stream_tss, tss
from plant.units.temperature import S_O_sat_at, asm1_at, kla_factor


@dataclass(frozen=True)
class BSM2Model:
    """The BSM2 plant's CasADi Functions.

    Attributes:
        dae: ``(x[n_states], z[2], d[len(input_names)]) -> (ode, alg)``: per day.
        outputs: ``(x, z, d) -> (effluent[15], sludge[15], named[...])``: the effluent (with the
            bypass; 13 components, Q, T) and the sludge for disposal (13, Q, TSS), and ``output_names``.
        n_states: Differential states: the plant's (``STATE_LAYOUT``), then the closed loop's
            (``plant.bsm2.control.BSM2Control.state_names``).
        input_names: ``d``'s entries: the influent row ``INFLUENT_ROW``, then the loop's inputs.
        output_names: ``named``'s entries: ``OUTPUT_NAMES``, then the loop's ``CONTROL_OUTPUT_NAMES``.
        held_inputs: The inputs held over an integration call (the Q_w timer), not linear between samples.
        fine_inputs: The inputs sampled once a minute, not with the influent (the DO sensor's noise), the
            last of ``input_names``.
        control: The closed loop (None: the open loop).
    """

    dae: ca.Function
    outputs: ca.Function
    n_states: int = N_STATES
    input_names: tuple = INFLUENT_ROW
    output_names: tuple = OUTPUT_NAMES
    held_inputs: tuple = ()
    fine_inputs: tuple = ()
    control: BSM2Control | None = None


def build_bsm2_model(line: PlantParameters = BSM2_LINE, carbon: CarbonDosing | None = None,
                     primary: PrimaryClarifierParameters | None = None,
                     interfaces: InterfaceParameters | None = None, control: BSM2Control | None = None) -> BSM2Model:
    """Build the BSM2 plant: the open loop of the ring test (constant flows and KLa of ``line``; defaults:
    BSM2's), or with ``control`` its closed loop (``plant.bsm2.control``: the DO loop sets KLa3-5, the
    timer Q_w)."""
    carbon = BSM2_CARBON if carbon is None else carbon
    primary = PrimaryClarifierParameters() if primary is None else primary
    interfaces = InterfaceParameters() if interfaces is None else interfaces
    digester = build_digester_model()
    n_loop = len(control.state_names) if control is not None else 0
    input_names = INFLUENT_ROW + (control.input_names if control is not None else ())
    x, z = ca.SX.sym("x", N_STATES + n_loop), ca.SX.sym("z", N_ALGEBRAIC)
    d = ca.SX.sym("d", len(input_names))
    seg = {name: x[OFFSETS[name]:OFFSETS[name] + n] for name, n in STATE_LAYOUT}
    influent = {n: d[i] for i, n in enumerate(INFLUENT_ROW)}
    q_plant = ca.fmin(influent["Q"], Q_BYPASS_M3_D)
    ls = unpack_line(seg["line"], N_TANKS, N_LAYERS)
    kla, q_w, loop = list(line.KLa_d), line.Q_w_m3_d, None
    if control is not None:
        signals = {"S_O4": seg["line"][reactor_index(4, "S_O")], "S_NH5": seg["line"][reactor_index(5, "S_NH")],
                   "Q_in": influent["Q"], "S_NH_in": influent["S_NH"]}
        loop = loop_expressions(control, x[N_STATES:], {n: d[len(INFLUENT_ROW) + i] for i, n in
                                                        enumerate(control.input_names)}, signals)
        for tank, value in loop.KLa_d.items():
            kla[tank - 1] = value
        q_w = loop.Q_w_m3_d
    sl = _sludge_line(seg, z, influent, q_plant, ls, q_w, line, primary, interfaces, digester)
    d_line, dT, Q_e = _reactors(seg, ls, sl.pe, carbon, line, kla, q_w)
    ode = ca.vertcat(sl.d_primary, sl.d_Qm, sl.d_Tp, d_line, *dT, sl.ode_d, *(loop.ode if loop else []))
    dae = ca.Function("bsm2_dae", [x, z, d], [ode, sl.alg_d], ["x", "z", "d"], ["ode", "alg"])
    effluent, sludge, named = _outputs(seg, z, influent, q_plant, ls, Q_e, sl, line, primary, digester)
    if loop is not None:
        named = ca.vertcat(named, *loop.outputs)
    outputs = ca.Function("bsm2_outputs", [x, z, d], [effluent, sludge, named], ["x", "z", "d"],
                          ["effluent", "sludge", "named"])
    return BSM2Model(dae=dae, outputs=outputs, n_states=N_STATES + n_loop, input_names=input_names,
                     output_names=OUTPUT_NAMES + (CONTROL_OUTPUT_NAMES if control is not None else ()),
                     held_inputs=("Q_w_timer",) if control is not None else (),
                     fine_inputs=control.fine_inputs if control is not None else (), control=control)


def _sludge_line(seg: dict, z, influent: dict, q_plant, ls: LineState, q_w, line: PlantParameters,
                 primary: PrimaryClarifierParameters, interfaces: InterfaceParameters,
                 digester: DigesterModel) -> types.SimpleNamespace:
    """The primary clarifier, the thickener, the digester and the dewatering: their streams, the
    primary clarifier's derivatives and the digester's DAE."""
    wastage = {n: ls.underflow[i] for i, n in enumerate(COMPONENTS)}
    tu, te = split(wastage, ls.X[-1], q_w, THICKENER)
    tank_p = {n: seg["primary"][i] for i, n in enumerate(COMPONENTS)}
    T_p = seg["primary_T"][0]
    xd = seg["digester"]
    liquid, dout = digester.outputs(xd, z)
    pH = z[0]
    # The primary clarifier's inflow holds the dewatering's reject water, whose flow depends on the
    # digester's feed, which holds the primary sludge (f_PS of that inflow): the flows close in one
    # linear balance, Q_p = q_plant + Q_te + s (f_PS Q_p + Q_tu), s the share of the digested
    # sludge that the dewatering returns (its solids follow from the digester's state alone).
    y = {n: liquid[i] for i, n in enumerate(LIQUID)}
    y["Q"] = 1.0  # the interface's concentrations do not depend on the flow
    digested_c = adm_to_asm_expressions(y, pH, 0.0, interfaces)
    tss_d = stream_tss({n: digested_c[n] for n in COMPONENTS})
    share_over = 1.0 - DEWATERING.TSS_removal * tss_d / DEWATERING.underflow_TSS_g_m3
    Q_p = (q_plant + te["Q"] + share_over * tu["Q"]) / (1.0 - share_over * primary.f_PS)
    Q_ad = primary.f_PS * Q_p + tu["Q"]
    du, de = split({n: digested_c[n] for n in COMPONENTS}, tss_d, Q_ad, DEWATERING)
    feed = mix([{**{n: influent[n] for n in COMPONENTS}, "Q": q_plant}, te, de], COMPONENTS)
    pu, pe = primary_outflows({**tank_p, "T": T_p}, Q_p, seg["primary_Q_m"][0], primary)
    # temperatures: the thickener's reject water leaves at tank 5's, the dewatering's at the fed
    # sludge's (ADM2ASM returns the temperature of the digester's feed)
    T_tu = seg["tank_T"][-1]
    T_fed = (pu["Q"] * T_p + tu["Q"] * T_tu) / Q_ad
    T_feed = (q_plant * influent["T"] + te["Q"] * T_tu + de["Q"] * T_fed) / Q_p
    fed = mix([pu, tu], COMPONENTS)
    fed["T"] = T_fed
    adm_in = asm_to_adm_expressions(fed, pH, interfaces)
    ode_d, alg_d = digester.dae(xd, z, ca.vertcat(*[adm_in[n] for n in LIQUID], Q_ad))
    return types.SimpleNamespace(
        tank_p=tank_p, pu=pu, pe=pe, tu=tu, du=du, de=de, Q_ad=Q_ad, T_fed=T_fed, tss_d=tss_d, dout=dout, pH=pH,
        d_primary=Q_p / primary.V_m3 * (ca.vertcat(*[feed[n] for n in COMPONENTS]) - seg["primary"]),
        d_Qm=(Q_p - seg["primary_Q_m"][0]) / primary.t_m_d, d_Tp=Q_p / primary.V_m3 * (T_feed - T_p),
        ode_d=ode_d, alg_d=alg_d)


def _reactors(seg: dict, ls: LineState, pe: dict, carbon: CarbonDosing, line: PlantParameters, kla: list,
              Q_w) -> tuple:
    """(the line's derivatives, the reactors' temperature derivatives, the settler's effluent flow
    [m3/d]): the primary effluent and the carbon dose through the reactors at their temperatures, each
    reactor at its KLa ``kla`` [1/d, at 15 deg C], the waste flow ``Q_w`` [m3/d]."""
    T_p, T_tanks = seg["primary_T"][0], seg["tank_T"]
    q_as = pe["Q"] + carbon.Q_m3_d
    c_in = (ca.vertcat(*[pe[n] for n in COMPONENTS]) * pe["Q"]) / q_as
    c_in[IDX["S_S"]] += carbon.COD_g_m3 * carbon.Q_m3_d / q_as
    Q_a, Q_r = line.Q_a_m3_d, line.Q_r_m3_d
    temps = [T_tanks[k] for k in range(N_TANKS)]
    d_line, _ = line_rhs(ls, c_in, q_as, Q_a, Q_r, Q_w, line.volumes_m3, [asm1_at(T, line.asm1) for T in temps],
                         [kla[k] * kla_factor(T) for k, T in enumerate(temps)],
                         [S_O_sat_at(T) for T in temps], line.settler)
    Q_tank = q_as + Q_a + Q_r
    T_in = (q_as * T_p + (Q_a + Q_r) * T_tanks[-1]) / Q_tank
    dT = []
    for k, T in enumerate(temps):
        dT.append(Q_tank / line.volumes_m3[k] * (T_in - T))
        T_in = T
    return d_line, dT, line_flows(q_as, Q_r, Q_w)[1]


def _outputs(seg: dict, z, influent: dict, q_plant, ls: LineState, Q_e, sl, line: PlantParameters,
             primary: PrimaryClarifierParameters, digester: DigesterModel) -> tuple:
    """(effluent, sludge, named): the expressions of ``BSM2Model.outputs``."""
    q_bypass = influent["Q"] - q_plant
    T_tanks, xd = seg["tank_T"], seg["digester"]
    q_eff = Q_e + q_bypass
    eff = [(Q_e * ls.effluent[i] + q_bypass * influent[n]) / q_eff for i, n in enumerate(COMPONENTS)]
    T_eff = (Q_e * T_tanks[-1] + q_bypass * influent["T"]) / q_eff
    sludge = [sl.du[n] for n in COMPONENTS] + [sl.du["Q"], DEWATERING.underflow_TSS_g_m3]
    gas = {n: xd[DIFFERENTIAL.index(n)] for n in ("S_gas_h2", "S_gas_ch4", "S_gas_co2")}
    dout = sl.dout
    q_head = dout[15] * digester.params.P_atm_bar / dout[14]  # m3/d at the headspace's pressure
    st = line.settler
    inventory = (stream_tss(sl.tank_p) * primary.V_m3
                 + sum(tss(ls.tanks[k]) * line.volumes_m3[k] for k in range(N_TANKS))
                 + sum(ls.X) * st.area_m2 * st.layer_height_m + sl.tss_d * digester.params.V_liq_m3) / 1000.0
    named = {"Q_pu": sl.pu["Q"], "Q_tu": sl.tu["Q"], "Q_do": sl.de["Q"], "Q_ad": sl.Q_ad, "T_sludge_fed": sl.T_fed,
             "q_gas": dout[15], "P_gas": dout[14], "pH": sl.pH, "Q_bypass": q_bypass,
             "CH4_kg_d": q_head * gas["S_gas_ch4"] / 4.0, "H2_kg_d": q_head * gas["S_gas_h2"] / 8.0,
             "CO2_kg_d": q_head * gas["S_gas_co2"] * 44.0, "TSS_inventory_kg": inventory}
    return (ca.vertcat(*eff, q_eff, T_eff), ca.vertcat(*sludge), ca.vertcat(*[named[n] for n in OUTPUT_NAMES]))


__all__ = ["BSM2Model", "build_bsm2_model"]
