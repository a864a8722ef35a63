"""The ammonium cascade tuned on BSM2, as ``controllers.abac.tune_abac`` tunes it on BSM1: the FOPDT of
tank 5's NH4 after a step of the DO set-point, SIMC on it (``controllers.abac.cascade_pi_from_step``),
and the feedforward gain where the cascade alone settles after a step in the influent's NH4.

Choices made here:
- the step test: the CL-IDEAL loop on the constant BSM2 influent, from its steady state at the
  operating DO ``ABACTuningSettings.operating_do_g_m3`` held by tank 4's loop (the aeration grid follows
  it through the KLa couplings), then the set-point stepped by ``do_step_g_m3``, sampled once a minute;
- the reference load of the feedforward is the constant influent's NH4 load [kg N/d];
- the Q_w timer's first flow throughout (the tests are a day long).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from controllers.abac import ABACTuningSettings, cascade_pi_from_step
from plant.bsm2.control import CL_IDEAL, BSM2Control
from plant.bsm2.influent import CONSTANT, read_bsm2_influent
from plant.bsm2.layout import INFLUENT_ROW
from plant.bsm2.simulation import integrate
from plant.bsm2.steady_state import closed_loop_steady_state
from plant.bsm2.system import build_bsm2_model
from plant.instrumentation.loops import AmmoniaCascade

TUNING = ABACTuningSettings(tanks=(3, 4, 5))
"""How the BSM2 cascade is tuned: BSM1's settings, the whole aeration grid stepped together."""


def _constant_rows(row: dict, days: float, control: BSM2Control, sample_min: float) -> tuple:
    n = int(round(days * 1440 / sample_min)) + 1
    t = np.arange(n) * sample_min / 1440
    d = np.r_[[row[k] for k in INFLUENT_ROW], control.q_w_schedule[0][1]]
    return np.tile(d, (n, 1)), t


def tune_bsm2_cascade(settings: ABACTuningSettings = TUNING) -> tuple[AmmoniaCascade, dict]:
    """(the cascade, what the tuning found: the FOPDT, the operating point's tank-5 NH4 [g N/m3], the
    reference load [kg N/d], the feedforward gain [g O2/m3])."""
    s = settings
    row = read_bsm2_influent(CONSTANT).row(0)
    op = dataclasses.replace(CL_IDEAL, do_setpoint_g_m3=s.operating_do_g_m3)
    x0, z0, ss = closed_loop_steady_state(row, op)
    nh_op = float(ss.streams["tank5"]["S_NH"])
    stepped = dataclasses.replace(op, do_setpoint_g_m3=s.operating_do_g_m3 + s.do_step_g_m3)
    rows, t = _constant_rows(row, s.step_test_d, stepped, s.sample_min)
    nh = integrate(build_bsm2_model(control=stepped), rows, t, x0, z0, steps_per_call=60).column("S_NH5_g_m3")
    dy = -(nh - nh[0])  # reverse acting: more DO, less NH4
    model, pi = cascade_pi_from_step(t - t[0], dy, s)
    ref = float(row["Q"] * row["S_NH"] / 1000.0)
    # the feedforward gain: where the cascade alone settles after a step in the influent NH4 load
    alone = dataclasses.replace(op, cascade=AmmoniaCascade(pi, 0.0, ref, s.tanks), nh4_setpoint_g_m3=nh_op)
    xc, zc, _ = closed_loop_steady_state(row, alone)
    up = dict(row)
    up["S_NH"] *= 1.0 + s.ff_load_step
    rows_up, t_up = _constant_rows(up, s.ff_test_d, alone, 15.0)
    res = integrate(build_bsm2_model(control=alone), rows_up, t_up, xc, zc)
    sp = res.column("DO_setpoint_g_m3")
    gain = float((sp[-1] - sp[0]) / s.ff_load_step)
    cascade = AmmoniaCascade(pi, gain, ref, s.tanks)
    return cascade, {"fopdt": dataclasses.asdict(model), "operating_nh4_g_m3": nh_op, "reference_load_kg_d": ref,
                     "ff_gain_g_m3": gain}


__all__ = ["tune_bsm2_cascade", "TUNING"]
