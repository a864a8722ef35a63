"""Everything that changes a number of the DO-loop analysis, in one frozen dataclass.

``DOLoopSettings`` is what the command line builds and what every step downstream reads; its
``settings_key`` (``experiments.core.store``) names the cached results, so that changing any setting
recomputes them and changing it back finds them again.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from controllers.tuning import MINUTE_D, LagChain
from experiments.core.paths import DATA, REPORTS
from plant.bsm1.simulator import PlantSetup
from plant.instrumentation.loops import PIParameters, bsm1_do_pi

from ..core.cli import add_plant_options, solver_from

DEFAULT_STORE = DATA / "do_loop_analysis"
"""Folder of the cached results (one JSON and one NPZ per settings key)."""
DEFAULT_OUT = REPORTS
"""The report goes to ``<out>/do_loop_analysis.pdf``, its figures to ``<out>/figures/``."""
TAU_C_SWEEP_MIN = tuple(float(v) for v in np.round(np.geomspace(0.5, 20.0, 14), 3))
"""SIMC closed-loop time constants of the trade-off curve [min] (0.5 .. 20 min, 14 values)."""


@dataclass(frozen=True)
class AntiWindupCase:
    """The saturation case: the reference DO loop on built-in influent days with a narrower KLa5 range.

    Attributes:
        days: Built-in weather of each simulated day (the plant starts at the steady state on the mean of
            the first day's influent; the last day is shown).
        setpoint_g_m3: DO set-point of tank 5 [g O2/m3].
        u_max_1_d: Upper KLa5 limit [1/d] (the BSM1 description's text gives 240 1/d = 10 1/h; its
            360 1/d is never reached on our storm day).
        dt_min: Step of the loop simulation [min].
    """

    days: tuple = ("dry", "storm")
    setpoint_g_m3: float = 2.0
    u_max_1_d: float = 240.0
    dt_min: float = 1.0

    def __post_init__(self):
        if len(self.days) < 1:
            raise ValueError("AntiWindupCase.days must name at least one built-in day")
        if not 0 < self.setpoint_g_m3 <= 8:
            raise ValueError(f"AntiWindupCase.setpoint_g_m3 must be in (0, 8] g O2/m3, got {self.setpoint_g_m3!r}")
        if not self.u_max_1_d > 0:
            raise ValueError(f"AntiWindupCase.u_max_1_d must be > 0 1/d, got {self.u_max_1_d!r}")
        if not (self.dt_min > 0 and math.isclose(1440 / self.dt_min, round(1440 / self.dt_min))):
            raise ValueError(f"AntiWindupCase.dt_min must divide a day (1440 min), got {self.dt_min!r}")

    @property
    def n_steps(self) -> int:
        return int(round(len(self.days) * 1440 / self.dt_min))


@dataclass(frozen=True)
class DOLoopSettings:
    """The DO loop of tank 5 as analysed: plant, loop elements, experiments and the targets a user sets.

    Attributes:
        plant: The simulated plant; its tank-5 DO loop (its ``loops.do_tank5``) is the reference tuning
            analysed here, the other loops run as set (operating points, anti-windup case).
        operating_setpoint_g_m3: DO set-point of the three operating points [g O2/m3].
        sensor_t90_min: The DO sensor's T90 [min], as a chain of equal first-order lags.
        sensor_lags: The number of its lags.
        actuator_t90_min: The KLa5 actuator's T90 [min].
        actuator_lags: The number of its lags.
        loop_rtol: CVODES relative tolerance of the nonlinear loop simulations [-].
        loop_atol: Their absolute tolerance [state units].
        step_dt_s: Step of the nonlinear step tests and set-point sequence [s].
        kla_step_rel: Size of the KLa5 step tests, relative to the point's KLa5 [-].
        step_test_min: Length of the step tests [min].
        linear_step_min: Length of the linear closed-loop unit steps [min].
        linear_step_samples: Their samples [-].
        settling_band: Settling band [fraction of the step].
        setpoint_sequence: ((from minute, set-point g/m3), ...) of the nonlinear set-point test, which
            starts at 0 min from the constant-influent steady state at its first set-point.
        sequence_end_min: Where it ends [min].
        simc_tau_c_per_theta: SIMC's tau_c as a multiple of the FOPDT dead time (1 = SIMC's 'tight') [-].
        tau_c_sweep_min: tau_c values of the trade-off curve [min].
        target_ms: The target: Ms below this at every operating point [-].
        target_settling_min: The target: settling within this at every operating point [min].
        frequency_decades: The frequency grid 10**a .. 10**b rad/d, (a, b).
        frequency_points: Its points [-].
        anti_windup: The saturation case (``AntiWindupCase``).
    """

    plant: PlantSetup = PlantSetup()
    operating_setpoint_g_m3: float = 1.5
    sensor_t90_min: float = 1.0
    sensor_lags: int = 2
    actuator_t90_min: float = 4.0
    actuator_lags: int = 2
    loop_rtol: float = 1e-8
    loop_atol: float = 1e-8
    step_dt_s: float = 10.0
    kla_step_rel: float = 0.05
    step_test_min: float = 60.0
    linear_step_min: float = 120.0
    linear_step_samples: int = 2401
    settling_band: float = 0.02
    setpoint_sequence: tuple = ((0.0, 1.20), (5.0, 1.85), (65.0, 1.50))
    sequence_end_min: float = 125.0
    simc_tau_c_per_theta: float = 1.0
    tau_c_sweep_min: tuple = TAU_C_SWEEP_MIN
    target_ms: float = 1.6
    target_settling_min: float = 15.0
    frequency_decades: tuple = (-1.0, 7.0)
    frequency_points: int = 6000
    anti_windup: AntiWindupCase = AntiWindupCase()

    label = "do_loop_analysis"  # a class attribute, not a setting: the file-name prefix of the cache

    def __post_init__(self):
        for name in ("operating_setpoint_g_m3", "sensor_t90_min", "actuator_t90_min", "loop_rtol", "loop_atol",
                     "step_dt_s", "kla_step_rel", "step_test_min", "linear_step_min", "settling_band",
                     "simc_tau_c_per_theta", "target_ms", "target_settling_min"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"DOLoopSettings.{name} must be a finite number > 0, got {v!r}")
        for name in ("sensor_lags", "actuator_lags", "linear_step_samples", "frequency_points"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= (1 if name.endswith("lags") else 10)):
                raise ValueError(f"DOLoopSettings.{name} must be an integer >= "
                                 f"{1 if name.endswith('lags') else 10}, got {v!r}")
        seq = self.setpoint_sequence
        if len(seq) < 2 or seq[0][0] != 0 or any(len(s) != 2 for s in seq):
            raise ValueError("DOLoopSettings.setpoint_sequence must be >= 2 (from minute, set-point) pairs "
                             f"starting at minute 0, got {seq!r}")
        starts = [s[0] for s in seq] + [self.sequence_end_min]
        if any(b <= a for a, b in zip(starts, starts[1:], strict=False)):
            raise ValueError(f"DOLoopSettings.setpoint_sequence times must increase and end before "
                             f"sequence_end_min = {self.sequence_end_min}, got {seq!r}")
        if not all(0 < s[1] <= 8 for s in seq):
            raise ValueError(f"DOLoopSettings.setpoint_sequence set-points must be in (0, 8] g O2/m3, got {seq!r}")
        if not (self.tau_c_sweep_min and all(t > 0 for t in self.tau_c_sweep_min)):
            raise ValueError(f"DOLoopSettings.tau_c_sweep_min must be tau_c values > 0 min, "
                             f"got {self.tau_c_sweep_min!r}")
        if not (len(self.frequency_decades) == 2 and self.frequency_decades[0] < self.frequency_decades[1]):
            raise ValueError(f"DOLoopSettings.frequency_decades must be (low, high) exponents, "
                             f"got {self.frequency_decades!r}")
        if not self.target_ms > 1:
            raise ValueError(f"--target-ms / DOLoopSettings.target_ms must be > 1: the maximum sensitivity Ms of any "
                             f"loop is at least 1, so a target of {self.target_ms!r} cannot be met")
        if self.step_test_min * 60 / self.step_dt_s < 5:
            raise ValueError("DOLoopSettings: the step test needs at least 5 steps of step_dt_s")

    # --- derived values (not settings of their own) ---
    @property
    def reference_pi(self) -> PIParameters:
        """The reference tuning: the plant's tank-5 DO loop."""
        return self.plant.loops.do_tank5

    @property
    def reference_is_bsm1(self) -> bool:
        return self.reference_pi == bsm1_do_pi()

    @property
    def sensor(self) -> LagChain:
        return LagChain(t90_d=self.sensor_t90_min * MINUTE_D, n=self.sensor_lags)

    @property
    def actuator(self) -> LagChain:
        return LagChain(t90_d=self.actuator_t90_min * MINUTE_D, n=self.actuator_lags)

    @property
    def step_dt_d(self) -> float:
        return self.step_dt_s / 86400.0

    @property
    def w_rad_d(self) -> np.ndarray:
        return np.logspace(*self.frequency_decades, self.frequency_points)

    def with_reference_pi(self, K: float | None = None, Ti_min: float | None = None,
                          Tt_min: float | None = None) -> DOLoopSettings:
        """A copy whose reference DO loop (the plant's tank-5 loop) has another K, Ti [min] or Tt [min]."""
        changes = {k: v for k, v in (("K", K), ("Ti_d", None if Ti_min is None else Ti_min / 1440),
                                     ("Tt_d", None if Tt_min is None else Tt_min / 1440)) if v is not None}
        if not changes:
            return self
        loops = dataclasses.replace(self.plant.loops, do_tank5=dataclasses.replace(self.reference_pi, **changes))
        return dataclasses.replace(self, plant=dataclasses.replace(self.plant, loops=loops))


DEFAULT_SETTINGS = DOLoopSettings()
"""The analysis as the README reports it (the BSM1 plant and its reference DO tuning)."""


def add_arguments(ap: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The command-line options that set ``DOLoopSettings`` (and where results go)."""
    d = DEFAULT_SETTINGS
    ref = d.reference_pi
    g = ap.add_argument_group("settings (each changes the numbers; cached results are keyed by all of them)")
    g.add_argument("--K", type=float, default=None,
                   help=f"gain of the reference DO PI (the plant's tank-5 loop) [(1/d)/(g O2/m3)] (default {ref.K:g})")
    g.add_argument("--Ti-min", type=float, default=None,
                   help=f"integral time of the reference DO PI [min] (default {ref.Ti_d * 1440:g})")
    g.add_argument("--Tt-min", type=float, default=None,
                   help=f"anti-windup tracking time of the reference DO PI [min] (default {ref.Tt_d * 1440:g})")
    g.add_argument("--sensor-t90-min", type=float, default=d.sensor_t90_min, help="DO sensor T90 [min]")
    g.add_argument("--actuator-t90-min", type=float, default=d.actuator_t90_min, help="KLa5 actuator T90 [min]")
    g.add_argument("--target-ms", type=float, default=d.target_ms, help="target: Ms below this at every point [-]")
    g.add_argument("--target-settling-min", type=float, default=d.target_settling_min,
                   help="target: settling time at every point [min]")
    g.add_argument("--aw-kla-max", type=float, default=d.anti_windup.u_max_1_d,
                   help="KLa5 limit of the anti-windup case [1/d]")
    add_plant_options(g, solver_default=d.plant.solver.describe())
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT,
                    help="folder of the report (do_loop_analysis.pdf) and its figures/ (default reports/)")
    ap.add_argument("--store", type=Path, default=DEFAULT_STORE,
                    help="folder of the cached results (default reports/data/do_loop_analysis/)")
    return ap


def settings_from_args(args: argparse.Namespace) -> DOLoopSettings:
    """The settings the command line asked for (defaults where an option was not given); a bad value
    raises ValueError naming its option and what it expects."""
    for option, value in (("--K", args.K), ("--Ti-min", args.Ti_min), ("--Tt-min", args.Tt_min)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ValueError(f"{option} must be a finite number > 0 (a PI gain or time of the DO loop), got {value!r}")
    d = DEFAULT_SETTINGS
    s = dataclasses.replace(d, sensor_t90_min=args.sensor_t90_min, actuator_t90_min=args.actuator_t90_min,
                            target_ms=args.target_ms, target_settling_min=args.target_settling_min,
                            anti_windup=dataclasses.replace(d.anti_windup, u_max_1_d=args.aw_kla_max),
                            plant=dataclasses.replace(d.plant, solver=solver_from(args, d.plant.solver)))
    return s.with_reference_pi(K=args.K, Ti_min=args.Ti_min, Tt_min=args.Tt_min)


__all__ = ["DOLoopSettings", "AntiWindupCase", "DEFAULT_SETTINGS", "DEFAULT_STORE", "DEFAULT_OUT", "TAU_C_SWEEP_MIN",
           "add_arguments", "settings_from_args"]
