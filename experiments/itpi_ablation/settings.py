"""The ablation's settings: which choices of the study's environment decide whether the ITPI agent
beats the operator.

A *cell* is one environment: the weather (``daily``: one label per day on the built-in influent, as
the ``daily`` preset; ``blocks``: 14-day blocks of whole official files after the 112-day warm-up,
as the ``paper`` preset), the cost form (``plant.economics.cost.COST_FORMS``) and where the agent reads its
state (``controllers.itpi.STATE_LOCATIONS``). The grid is weather x cost with the agent at tank 5,
and, in the ``paper`` cell only (blocks, authors_fines_div10), the two other state locations. Each
cell is an ``instruction_time.ITPIStudySettings``, so a cell's runs are exactly the study's runs of the
same settings: in the study's store the ``paper`` cell reuses the main job's runs, and the baselines
(operator, constant set-points) of the three state cells are the same runs.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from controllers.itpi import STATE_LOCATIONS
from plant.economics.cost import COST_FORMS, CostParameters
from plant.simulation.solver import SolverSettings

from ..setups.itpi import ITPIStudySettings, arm_specs
from ..setups.presets import preset

WEATHERS = {"daily": "daily", "blocks": "paper"}
"""Weather name -> the preset whose weather (influent, blocks, warm-up) it takes."""
ARMS = ("operator", "fixed_1.20", "fixed_1.85", "itpi_0d", "itpi_180d")
PAPER_CELL = ("blocks", "authors_fines_div10", "tank5")
STATE_VARIANTS = ("tank5", "effluent", "authors_wiring")


@dataclass(frozen=True)
class Cell:
    """One environment of the grid.

    Attributes:
        weather: A name of ``WEATHERS``.
        cost: A name of ``plant.economics.cost.COST_FORMS``.
        state: A name of ``controllers.itpi.STATE_LOCATIONS``.
    """

    weather: str
    cost: str
    state: str = "tank5"

    def __post_init__(self):
        for name, valid in (("weather", WEATHERS), ("cost", COST_FORMS), ("state", STATE_LOCATIONS)):
            if getattr(self, name) not in valid:
                raise ValueError(f"itpi_ablation: unknown {name} {getattr(self, name)!r}; expected one of "
                                 f"{list(valid)}")

    @property
    def name(self) -> str:
        return f"{self.weather}/{self.cost}/{self.state}"

    @property
    def is_paper(self) -> bool:
        return (self.weather, self.cost, self.state) == PAPER_CELL


def default_cells() -> tuple:
    grid = tuple(Cell(w, c) for w in WEATHERS for c in COST_FORMS)
    return grid + tuple(Cell(*PAPER_CELL[:2], s) for s in STATE_VARIANTS if s != PAPER_CELL[2])


@dataclass(frozen=True)
class AblationSettings:
    """The ablation grid.

    Attributes:
        days: Simulated days per run [d] (counting the warm-up of the blocks weather).
        seeds: Seeds 0..seeds-1.
        arms: The study's arm names.
        cells: The ``Cell`` s.
        warmup_constant_d: The warm-up of the blocks weather on the constant influent [d] (None: the paper
            preset's 84).
        warmup_dry_d: Then on the dry file [d] (None: the paper preset's 28).
        solver: How every cell's plant is integrated (None: each preset's own,
            ``experiments.setups.presets.STUDY_SOLVER``).
    """

    days: int = 730
    seeds: int = 3
    arms: tuple = ARMS
    cells: tuple = default_cells()
    warmup_constant_d: int | None = None
    warmup_dry_d: int | None = None
    solver: SolverSettings | None = field(default=None, metadata={"store_key": "unless_none"})

    def __post_init__(self):
        if not self.cells:
            raise ValueError("AblationSettings.cells: no cells")
        if "operator" not in self.arms:
            raise ValueError("AblationSettings.arms must include 'operator' (every saving is measured against it)")
        if not any(a.startswith("itpi_") for a in self.arms):
            raise ValueError(f"AblationSettings.arms: no ITPI agent among {list(self.arms)}; the ablation asks whether "
                             "an agent beats the operator (add e.g. itpi_0d)")
        if any(c.weather == "blocks" for c in self.cells):
            paper = preset("paper")
            warm = ((paper.warmup_constant_d if self.warmup_constant_d is None else self.warmup_constant_d)
                    + (paper.warmup_dry_d if self.warmup_dry_d is None else self.warmup_dry_d))
            if self.days <= warm:
                raise ValueError(f"--days {self.days} must be longer than the blocks weather's warm-up ({warm} d); "
                                 "give more days or a shorter warm-up with --warmup CONSTANT_DAYS,DRY_DAYS")
        names = [c.name for c in self.cells]
        if len(set(names)) != len(names):
            raise ValueError(f"AblationSettings.cells: duplicate cells in {names}")
        for c in self.cells:
            self.study(c)  # every cell's settings are checked here, before any work

    def study(self, cell: Cell) -> ITPIStudySettings:
        """The study settings of one cell."""
        base = preset(WEATHERS[cell.weather])
        agent = dataclasses.replace(preset("paper").agent_settings(), state=cell.state)
        warm = {}
        if cell.weather == "blocks":
            warm = {k: v for k, v in (("warmup_constant_d", self.warmup_constant_d),
                                      ("warmup_dry_d", self.warmup_dry_d)) if v is not None}
        plant = base.plant if self.solver is None else dataclasses.replace(base.plant, solver=self.solver)
        return dataclasses.replace(base, days=self.days, seeds=self.seeds, arms=arm_specs(self.arms, agent),
                                   cost=CostParameters.of_form(cell.cost), **warm, plant=plant,
                                   preset=f"ablation cell {cell.name}")

    def all_runs(self) -> list:
        """Every run of every cell, each once (cells share baseline runs)."""
        return list(dict.fromkeys(rs for c in self.cells for rs in self.study(c).all_runs()))

    @property
    def agent_arms(self) -> tuple:
        return tuple(a for a in self.arms if a.startswith("itpi_"))


__all__ = ["AblationSettings", "Cell", "default_cells", "ARMS", "WEATHERS", "PAPER_CELL", "STATE_VARIANTS"]
