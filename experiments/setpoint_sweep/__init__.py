"""The set-point check as a study: is 1.20 / 1.85 / 1.50 g/m3 (dry / rain / storm) the cheapest DO set-point?

    python -m experiments.setpoint_sweep [--data DIR] [--weathers dry,rain,storm] [--store DIR] [--out DIR]
        [--workers N] [--dask ADDRESS|local] [--plot-only] [--no-progress]

The sweep itself (its settings, runs, optimum and figure) is shared with the controller comparison, which
shows it too (``experiments.setups.sweep``). Files by role: ``settings`` (where this study stores and
writes), ``run`` (makes the runs into the store), ``report`` (the figure from the store only), ``cli``.
"""
from .report import plot
from .run import run
from .settings import STORE

__all__ = ["run", "plot", "STORE"]
