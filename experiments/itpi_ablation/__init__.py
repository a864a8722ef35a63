"""Beyond the ITPI paper: which choices of the study's environment decide whether the agent beats
the operator.

    python -m experiments.itpi_ablation [--days 730] [--seeds 3] [--cells W/C[/S],...] [--settings a,b]
        [--warmup C,D] [--workers N] [--dask ADDRESS|local] [--store DIR] [--out DIR] [--plot-only]

The grid: weather {daily, blocks} x cost form {consistent, authors_fines_div10,
authors_fines_undivided} with the agent's state at tank 5, and in the paper cell (blocks,
authors_fines_div10) the agent's state at {tank 5, effluent, the authors' tank-2 nitrate wiring};
arms: the operator, constant set-points 1.20 and 1.85 g/m3, the agent after 0 and 180 days of
instruction. By default it shares the instruction-time study's store, so the paper cell reuses the
main job's runs. Files by role: ``settings``, ``run``, ``analysis``, ``figures``, ``report``, ``cli``.
"""
from .analysis import saving_rows, share_rows, verdict
from .report import plot
from .run import load_cells, run
from .settings import AblationSettings, Cell, default_cells

__all__ = ["AblationSettings", "Cell", "default_cells", "run", "load_cells", "plot", "saving_rows", "share_rows",
           "verdict"]
