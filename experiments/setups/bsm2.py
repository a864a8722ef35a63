"""The BSM2 runs in time that the studies share: 609 days of the dynamic influent from the steady state
of the constant influent, in open loop (``OpenLoopSettings``, the ring test's) or under a closed loop
of ``plant.bsm2.control`` (``ClosedLoopSettings``), each stored in the store every study uses
(``experiments.core.store``) under the key of its settings (the loop, the days, the integration, the
influent files' hashes) and of the plant's code, and reused only for exactly those (``load_or_run``)."""
from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass, field

import numpy as np

from plant.bsm2.control import CL_IDEAL, BSM2Control, bsm2_noise
from plant.bsm2.influent import CONSTANT, DYNAMIC, read_bsm2_influent
from plant.bsm2.layout import OUTPUT_NAMES
from plant.bsm2.simulation import BSM2_REFERENCE_SOLVER, Samples, check_solver, integrate
from plant.bsm2.steady_state import closed_loop_steady_state, plant_steady_state, state_of
from plant.bsm2.system import build_bsm2_model
from plant.simulation.solver import SolverSettings

from ..core.store import Store


def influent_files() -> tuple:
    """((name, SHA-256), ...) of the influent files the open loop reads (its steady state's and its run's)."""
    return tuple((p.name, hashlib.sha256(p.read_bytes()).hexdigest()) for p in (CONSTANT, DYNAMIC))


@dataclass(frozen=True)
class OpenLoopSettings:
    """The open-loop run.

    Attributes:
        days: Simulated days of the dynamic influent [d] (609: the whole file).
        t_start_d: Start of the evaluation [d].
        solver: How the plant is integrated (IDAS at ``rtol``, ``atol``, ``linear_solver``;
            ``plant.bsm2.simulation.BSM2_REFERENCE_SOLVER``).
        influent: The influent files' names and SHA-256 (``influent_files``), so that a changed file
            makes the run again.
    """

    days: float = 609.0
    t_start_d: float = 245.0
    solver: SolverSettings = BSM2_REFERENCE_SOLVER
    influent: tuple = field(default_factory=influent_files)

    def __post_init__(self):
        if not 1.0 / 96 <= self.days <= 609.0:
            raise ValueError(f"OpenLoopSettings.days must be within 1/96..609 d, got {self.days!r}")
        if not 0 <= self.t_start_d < self.days:
            raise ValueError(f"OpenLoopSettings.t_start_d must be within [0, days), got {self.t_start_d!r}")
        check_solver(self.solver)

    def label(self) -> str:
        return "bsm2_open_loop"


@dataclass(frozen=True)
class ClosedLoopSettings:
    """A closed-loop run.

    Attributes:
        control: The loop (``plant.bsm2.control.CL_IDEAL``: the CL-IDEAL sheet's; ``CL``: the CL sheet's, its
            DO sensor's noise the official BSM1 table repeated, ``plant.bsm2.control.bsm2_noise``).
        days: Simulated days of the dynamic influent [d] (609: the whole file).
        t_start_d: Start of the evaluation [d].
        solver: How the plant is integrated (IDAS; ``plant.bsm2.simulation.BSM2_REFERENCE_SOLVER``).
        influent: The influent files' names and SHA-256 (``influent_files``).
    """

    control: BSM2Control = CL_IDEAL
    days: float = 609.0
    t_start_d: float = 245.0
    solver: SolverSettings = BSM2_REFERENCE_SOLVER
    influent: tuple = field(default_factory=influent_files)

    def __post_init__(self):
        OpenLoopSettings(days=self.days, t_start_d=self.t_start_d, solver=self.solver)  # the same checks

    def label(self) -> str:
        return "bsm2_closed_loop"

SAMPLE_FIELDS = tuple(f.name for f in dataclasses.fields(Samples) if f.name != "output_names")


def influent_rows(days: float, control: BSM2Control | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(inputs, times) of the first ``days`` of the dynamic influent, with the loop's timer where closed."""
    dyn = read_bsm2_influent(DYNAMIC)
    n = int(round(days * 96)) + 1
    t = dyn.influent.t_d[:n]
    cols = [dyn.influent.data[:n, :13], dyn.influent.data[:n, 13], dyn.T_C[:n]]
    if control is not None:
        cols.append(control.q_w_at(t))
    return np.column_stack(cols), t


def run_open_loop(settings: OpenLoopSettings, progress=None) -> Samples:
    """The 609-day (``settings.days``) open loop from the steady state of the constant influent."""
    ss = plant_steady_state(read_bsm2_influent(CONSTANT).row(0))
    x0, z0 = state_of(ss)
    rows, t = influent_rows(settings.days)
    return integrate(build_bsm2_model(), rows, t, x0, z0, solver=settings.solver, progress=progress)


def run_closed_loop(settings: ClosedLoopSettings, progress=None) -> Samples:
    """The 609-day (``settings.days``) closed loop from its steady state on the constant influent."""
    x0, z0, _ = closed_loop_steady_state(read_bsm2_influent(CONSTANT).row(0), settings.control)
    rows, t = influent_rows(settings.days, settings.control)
    fine = bsm2_noise(settings.days)[:, None] if settings.control.noise else None
    return integrate(build_bsm2_model(control=settings.control), rows, t, x0, z0, solver=settings.solver,
                     progress=progress, fine=fine)


def load_stored(settings, store: Store) -> Samples | None:
    """The stored run of exactly ``settings`` (``OpenLoopSettings`` or ``ClosedLoopSettings``; and this
    plant code), or None."""
    closed = isinstance(settings, ClosedLoopSettings)
    found = store.load_artifact(settings)
    if found is None or set(found[1]) != set(SAMPLE_FIELDS):
        return None
    names = build_bsm2_model(control=settings.control).output_names if closed else OUTPUT_NAMES
    return Samples(**found[1], output_names=names)


def load_or_run(settings, store: Store, progress=None) -> Samples:
    """The stored run of exactly ``settings`` (and this plant code), or a new one, stored."""
    found = load_stored(settings, store)
    if found is not None:
        return found
    closed = isinstance(settings, ClosedLoopSettings)
    samples = (run_closed_loop if closed else run_open_loop)(settings, progress)
    store.save_artifact(settings, {"days": settings.days}, {k: getattr(samples, k) for k in SAMPLE_FIELDS})
    return samples


__all__ = ["OpenLoopSettings", "ClosedLoopSettings", "influent_files", "influent_rows", "run_open_loop",
           "run_closed_loop", "load_or_run", "load_stored", "SAMPLE_FIELDS"]
