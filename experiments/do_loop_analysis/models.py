"""The DO-loop study's nonlinear model: the plant with the tank-5 DO loop, its PI (with or without
anti-windup) and the sensor and actuator lag chains of ``controllers.tuning``, integrated with CVODES;
an analysis model of the study, not a controller."""
from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from controllers.tuning import DO_SENSOR, KLA_ACTUATOR, LagChain
from plant.bsm1.layout import N_PLANT_STATES, reactor_index
from plant.bsm1.model import INPUT_NAMES, N_INPUTS
from plant.errors import PlantError
from plant.instrumentation.loops import PIParameters, bsm1_do_pi, pi_law
from plant.units.components import N_INFLUENT

KLA5_INPUT = INPUT_NAMES.index("KLa5")  # where KLa5 sits in the plant inputs u


class DOLoopSimulator:
    """The nonlinear plant with the tank-5 DO loop: PI (with or without anti-windup), actuator and
    sensor lag chains, integrated with CVODES in steps of ``dt_d``.

    The other plant inputs (Q_a, Q_r, Q_w, KLa1..4) are held at the values given to ``run``.
    With ``open_loop=True`` the actuator is driven by a manual KLa5 instead of the PI.
    """

    def __init__(self, model, pi: PIParameters | None = None, *, sensor: LagChain | None = DO_SENSOR,
                 actuator: LagChain | None = KLA_ACTUATOR, anti_windup: bool = True, open_loop: bool = False,
                 rtol: float = 1e-8, atol: float = 1e-8):
        self.model, self.pi = model, pi or bsm1_do_pi()
        self.sensor, self.actuator = sensor, actuator
        self.anti_windup, self.open_loop = anti_windup, open_loop
        self.n_act = actuator.n if actuator else 0
        self.n_sen = sensor.n if sensor else 0
        self.n_states = N_PLANT_STATES + self.n_act + self.n_sen + 1
        self._integrator = self._build(rtol, atol)

    def _split(self, z):
        x = z[:N_PLANT_STATES]
        a = z[N_PLANT_STATES:N_PLANT_STATES + self.n_act]
        s = z[N_PLANT_STATES + self.n_act:N_PLANT_STATES + self.n_act + self.n_sen]
        return x, a, s, z[self.n_states - 1]

    def _build(self, rtol, atol):
        p = self.pi
        z = ca.SX.sym("z", self.n_states)
        sp, u_man, dt = ca.SX.sym("sp"), ca.SX.sym("u_man"), ca.SX.sym("dt")
        u_fixed, d = ca.SX.sym("u", N_INPUTS), ca.SX.sym("d", N_INFLUENT)
        x, a, s, integral = self._split(z)
        so = x[reactor_index(5, "S_O")]
        measured = s[-1] if self.n_sen else so
        u_pi, d_int = pi_law(sp, measured, integral, p)
        if not self.anti_windup:
            # Without anti-windup the integrator does not see the actuator's range: its derivative
            # is that of the same PI with an unbounded output (u = u_raw, no back-calculation term).
            _, d_int = pi_law(sp, measured, integral, dataclasses.replace(p, u_min=-np.inf, u_max=np.inf))
        command = u_man if self.open_loop else u_pi
        kla5 = a[-1] if self.n_act else command
        da = []
        if self.n_act:
            Ta = self.actuator.time_constant_d
            da = [(command - a[0]) / Ta] + [(a[k - 1] - a[k]) / Ta for k in range(1, self.n_act)]
        ds = []
        if self.n_sen:
            Ts = self.sensor.time_constant_d
            ds = [(so - s[0]) / Ts] + [(s[k - 1] - s[k]) / Ts for k in range(1, self.n_sen)]
        u = [u_fixed[i] for i in range(N_INPUTS)]
        u[KLA5_INPUT] = kla5  # the other inputs are held at the values given to run()
        dz = ca.vertcat(self.model.rhs(x, ca.vertcat(*u), d), *da, *ds, 0 if self.open_loop else d_int)
        par = ca.vertcat(sp, u_man, u_fixed, d, dt)
        self._outputs = ca.Function("do_loop_outputs", [z, par], [ca.vertcat(so, measured, kla5, command)])
        dae = {"x": z, "p": par, "ode": dt * dz}
        return ca.integrator("do_loop", "cvodes", dae, 0.0, 1.0,
                             {"abstol": atol, "reltol": rtol, "max_num_steps": 100000})

    def initial_state(self, x: np.ndarray, u: np.ndarray, setpoint_g_m3: float) -> np.ndarray:
        """Loop states consistent with plant state x and inputs u: lags settled, PI output = u[KLa5]
        (the integral that makes ``pi_law``'s unsaturated output equal to that KLa5)."""
        so = float(x[reactor_index(5, "S_O")])
        kla = float(u[KLA5_INPUT])
        integral = kla - self.pi.offset - self.pi.K * (setpoint_g_m3 - so)
        return np.concatenate([x, np.full(self.n_act, kla), np.full(self.n_sen, so), [integral]])

    def run(self, z0: np.ndarray, u: np.ndarray, influent: np.ndarray, setpoints_g_m3, dt_d: float,
            manual_kla5=None) -> dict:
        """Integrate len(setpoints) steps of dt_d [d]; influent rows (n, 14) and plant inputs u
        (8 or (n, 8); its KLa5 entry is ignored) held over each step.

        Returns samples at t_k = k dt_d (k = 0..n): S_O [g/m3], measured DO [g/m3], KLa5 applied
        [1/d], controller command [1/d]. Raises PlantError with time and state on failure.
        """
        sps = np.asarray(setpoints_g_m3, float)
        n = sps.size
        influent = np.broadcast_to(np.asarray(influent, float), (n, N_INFLUENT))
        U = np.broadcast_to(np.asarray(u, float), (n, N_INPUTS))
        man = np.broadcast_to(np.asarray(U[0, KLA5_INPUT] if manual_kla5 is None else manual_kla5, float), (n,))
        z = np.asarray(z0, float).copy()
        out = np.empty((n + 1, 4))
        for k in range(n):
            par = np.concatenate([[sps[k], man[k]], U[k], influent[k], [dt_d]])
            out[k] = np.asarray(self._outputs(z, par)).ravel()
            try:
                z = np.asarray(self._integrator(x0=z, p=par)["xf"]).ravel()
            except RuntimeError as exc:
                raise PlantError(f"DO-loop simulation failed at t = {k * dt_d:.6f} d: "
                                 f"{str(exc).splitlines()[-1]}", k * dt_d, z.copy()) from None
            if not np.all(np.isfinite(z)):
                raise PlantError(f"DO-loop simulation gave non-finite states at t = {(k + 1) * dt_d:.6f} d",
                                 (k + 1) * dt_d, z.copy())
        out[n] = np.asarray(self._outputs(z, np.concatenate([[sps[-1], man[-1]], U[-1], influent[-1], [dt_d]]))).ravel()
        return {"t_d": dt_d * np.arange(n + 1), "S_O": out[:, 0], "measured": out[:, 1], "KLa5": out[:, 2],
                "command": out[:, 3], "final_state": z}


__all__ = ["DOLoopSimulator"]
