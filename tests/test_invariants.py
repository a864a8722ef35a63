"""Analytic and invariant checks: COD, nitrogen, TSS and soluble balances; positivity; failures."""
import casadi as ca
import numpy as np
import pytest

from plant.bsm1.layout import (
    N_LAYERS,
    N_PLANT_STATES,
    N_TANKS,
    reactor_index,
    settler_soluble_index,
    settler_tss_index,
)
from plant.bsm1.model import INPUT_NAMES
from plant.bsm1.simulator import Simulator
from plant.bsm1.system import N_SYSTEM_STATES
from plant.errors import PlantError
from plant.inputs.influent import Influent, read_influent
from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP, N_OPERATION
from plant.simulation.contract import FixedOperation
from plant.simulation.loop import simulate
from plant.units.asm1 import asm1_stoichiometry
from plant.units.components import (
    COMPONENTS,
    IDX,
    INFLUENT_FIELDS,
    N_COMP,
    N_INFLUENT,
    SOLUBLE_IDX,
    SOLUBLES,
    TSS_COMPONENTS,
    X_TO_TSS,
)

COD_COMPONENTS = ("S_I", "S_S", "X_I", "X_S", "X_BH", "X_BA", "X_P")


def _balance_integrator(sim: Simulator):
    """Integrator of the system with quadratures of every flow and of V * rho per tank."""
    xs = ca.SX.sym("xs", N_SYSTEM_STATES)
    op, d0, d1 = ca.SX.sym("op", N_OPERATION), ca.SX.sym("d0", N_INFLUENT), ca.SX.sym("d1", N_INFLUENT)
    dt, tau = ca.SX.sym("dt"), ca.SX.sym("tau")
    d = d0 + tau * (d1 - d0)
    u = sim.mv(xs, op, d)
    eff, und, feed, rho = sim.model.streams(xs[:N_PLANT_STATES], u, d)
    Q_in, Q_r, Q_w = d[INFLUENT_FIELDS.index("Q")], u[INPUT_NAMES.index("Q_r")], u[INPUT_NAMES.index("Q_w")]
    V = sim.params.volumes_m3
    quad = ca.vertcat(Q_in * d[:N_COMP], Q_r * und[:N_COMP], feed[N_COMP] * feed[:N_COMP],
                      eff[N_COMP] * eff[:N_COMP], (Q_r + Q_w) * und[:N_COMP],
                      ca.vec(ca.mtimes(rho, ca.diag(ca.DM(V)))))
    dae = {"x": xs, "p": ca.vertcat(op, d0, d1, dt), "t": tau, "ode": dt * sim.f(xs, op, d),
           "quad": dt * quad}
    return ca.integrator("balance", "cvodes", dae, 0.0, 1.0,
                         {"abstol": 1e-10, "reltol": 1e-10, "quad_err_con": True})


@pytest.fixture(scope="module")
def balance_run(closed_loop_ss, bsm1_data):
    sim = Simulator(rtol=1e-10, atol=1e-10)
    F = _balance_integrator(sim)
    storm = read_influent(bsm1_data / "storminfluent.ascii")
    op = DEFAULT_CLOSED_LOOP.vector()
    x = closed_loop_ss.copy()
    x0 = x.copy()
    q = 0.0
    xmin = x.copy()
    for k in range(816, 912):  # one storm day (t = 8.5 .. 9.5 d), the hardest transient
        r = F(x0=x, p=np.concatenate([op, storm.data[k], storm.data[k + 1], [storm.dt_d]]))
        x = np.asarray(r["xf"]).ravel()
        q = q + np.asarray(r["qf"]).ravel()
        xmin = np.minimum(xmin, x)
    n = N_COMP
    parts = dict(inflow=q[:n], ret=q[n:2 * n], to_settler=q[2 * n:3 * n], effluent=q[3 * n:4 * n],
                 underflow=q[4 * n:5 * n], rho=q[5 * n:].reshape(5, 8).sum(axis=0))
    return sim, x0, x, parts, xmin


def _reactor_mass(sim, x):
    V = np.asarray(sim.params.volumes_m3)
    c = np.array([[x[reactor_index(t, name)] for name in COMPONENTS] for t in range(1, N_TANKS + 1)])
    return (c * V[:, None]).sum(axis=0)  # g per component


def _weights_cod():
    w = np.zeros(N_COMP)
    for c in COD_COMPONENTS:
        w[IDX[c]] = 1.0
    return w


def _weights_n(asm):
    w = np.zeros(N_COMP)
    for c in ("S_NH", "S_NO", "S_ND", "X_ND"):
        w[IDX[c]] = 1.0
    w[IDX["X_BH"]] = w[IDX["X_BA"]] = asm.i_XB
    w[IDX["X_P"]] = w[IDX["X_I"]] = asm.i_XP
    return w


def test_reactor_cod_balance(balance_run):
    """in - out - accumulation = conversion, conversion from the process rates alone:
    COD lost to oxygen by heterotrophic growth, COD gained by autotrophic growth (from CO2)."""
    sim, x0, x1, q, _ = balance_run
    asm = sim.params.asm1
    w = _weights_cod()
    inflow = w @ (q["inflow"] + q["ret"])
    out = w @ q["to_settler"]
    acc = w @ (_reactor_mass(sim, x1) - _reactor_mass(sim, x0))
    rho = q["rho"]
    removed = (1 - asm.Y_H) / asm.Y_H * (rho[0] + rho[1]) - rho[2]
    assert removed > 0.01 * inflow
    assert abs(inflow - out - acc - removed) / inflow < 1e-6


def test_reactor_nitrogen_balance_with_denitrification(balance_run):
    sim, x0, x1, q, _ = balance_run
    asm = sim.params.asm1
    w = _weights_n(asm)
    inflow = w @ (q["inflow"] + q["ret"])
    out = w @ q["to_settler"]
    acc = w @ (_reactor_mass(sim, x1) - _reactor_mass(sim, x0))
    to_N2 = (1 - asm.Y_H) / (2.86 * asm.Y_H) * q["rho"][1]
    assert to_N2 > 0.01 * inflow  # denitrification is a real term here
    assert abs(inflow - out - acc - to_N2) / inflow < 1e-6


def test_settler_tss_and_soluble_balances(balance_run):
    """The settler conserves TSS and each soluble (no reactions in the settler)."""
    sim, x0, x1, q, _ = balance_run
    st = sim.params.settler
    layer_vol = st.area_m2 * st.layer_height_m
    tss_w = np.zeros(N_COMP)
    for c in TSS_COMPONENTS:
        tss_w[IDX[c]] = X_TO_TSS
    tss = [settler_tss_index(j) for j in range(N_LAYERS)]
    acc_tss = (x1[tss] - x0[tss]).sum() * layer_vol
    tss_in = tss_w @ q["to_settler"]
    tss_out = tss_w @ (q["effluent"] + q["underflow"])
    assert abs(tss_in - tss_out - acc_tss) / tss_in < 1e-6
    for c, k in zip(SOLUBLES, SOLUBLE_IDX, strict=True):
        layers = [settler_soluble_index(j, c) for j in range(N_LAYERS)]
        acc = (x1[layers] - x0[layers]).sum() * layer_vol
        inflow = q["to_settler"][k]
        if inflow > 1.0:
            assert abs(inflow - q["effluent"][k] - q["underflow"][k] - acc) / inflow < 1e-6, COMPONENTS[k]


def test_no_negative_concentrations(balance_run):
    *_, xmin = balance_run
    assert xmin[:N_PLANT_STATES].min() > -1e-8


def test_stoichiometry_conserves_cod_and_n_per_process(sim):
    """Each ASM1 process conserves COD (S_O counted as negative COD, nitrate as -2.86 g COD/g N
    relative to N2, ammonia and organic N as +1.71) and nitrogen apart from denitrification."""
    asm = sim.params.asm1
    nu = np.asarray(asm1_stoichiometry(asm))
    electron = _weights_cod()
    electron[IDX["S_O"]] = -1.0
    electron[IDX["S_NO"]] = -2.86
    n_weights = _weights_n(asm)
    electron += 1.71 * (n_weights - (np.arange(N_COMP) == IDX["S_NO"]))  # reduced N (NH3 level)
    assert np.allclose(electron @ nu, 0.0, atol=1e-12)
    n_change = n_weights @ nu
    assert np.allclose(np.delete(n_change, 1), 0.0, atol=1e-12)
    assert n_change[1] == pytest.approx(-(1 - asm.Y_H) / (2.86 * asm.Y_H))


def test_integrator_failure_raises_plant_error_with_time_and_state(sim, closed_loop_ss):
    d = np.full(N_INFLUENT, np.nan)
    with pytest.raises(PlantError) as info:
        sim.step(closed_loop_ss, DEFAULT_CLOSED_LOOP.vector(), d, d, 1 / 96, t_d=3.25)
    assert info.value.t_d == 3.25
    assert "t = 3.250000 d" in str(info.value)
    assert info.value.state is not None and info.value.state.shape == closed_loop_ss.shape


def test_an_influent_that_breaks_down_is_refused_naming_its_column_and_time(bsm1_data):
    """A NaN in the influent is refused where the influent is made, before any step (the partial
    result of a failure inside a run: tests/test_simulate.py)."""
    dry = read_influent(bsm1_data / "dryinfluent.ascii").slice(0, 20)
    data = dry.data.copy()
    data[10:, INFLUENT_FIELDS.index("S_S")] = np.nan  # S_S breaks down from sample 10 on
    with pytest.raises(ValueError, match=r"Influent broken: S_S = nan at t = 0\.1042 d \(sample 10\)"):
        Influent(dry.t_d, data, source="broken")


def test_an_influent_below_the_waste_flow_stops_the_plant_with_time_and_partial_result(sim, closed_loop_ss, bsm1_data):
    """A two-day gap in the inflow (Q = 0) would give a negative effluent flow: a PlantError at its start."""
    dry = read_influent(bsm1_data / "dryinfluent.ascii")
    data = dry.data.copy()
    data[200:392, -1] = 0.0
    outage = Influent(dry.t_d, data, source="dry file with an outage")
    with pytest.raises(PlantError, match=r"at t = 2\.07291\d d \(interval end\) the influent flow Q = 0 m3/d is "
                                         r"below the waste flow Q_w = 385 m3/d") as info:
        simulate(sim, FixedOperation(DEFAULT_CLOSED_LOOP), outage, closed_loop_ss)
    assert info.value.t_d == pytest.approx(dry.t_d[199]) and info.value.state is not None
    assert info.value.partial.t_d[-1] == pytest.approx(dry.t_d[199])    # what was simulated is kept


def test_a_state_below_zero_stops_the_plant_naming_it(sim, closed_loop_ss, bsm1_data):
    x = closed_loop_ss.copy()
    x[settler_tss_index(9)] = -50.0                                      # bottom layer: negative solids
    d = read_influent(bsm1_data / "constinfluent.ascii").data[0]
    with pytest.raises(PlantError, match=r"left its physical bounds .* below -0\.001 .*settler\.layer10\.TSS"):
        sim.step(x, DEFAULT_CLOSED_LOOP.vector(), d, d, 1e-6, t_d=3.0)  # a step too short to recover
