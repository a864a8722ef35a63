"""The ITPI study: the agent after 0, 30, 90, 180, 270 or 365 days of instruction, the operator and
two constant set-points, over two simulated years and several seeds.

    python -m experiments.instruction_time [--preset paper|daily] [--days 730] [--warmup 84,28]
        [--seeds 5] [--settings a,b] [--workers N] [--dask ADDRESS|local]
        [--cost consistent|authors_fines_div10|authors_fines_undivided] [--itpi key=value ...]
        [--operator key=value ...] [--cost-set key=value ...] [--solver key=value ...]
        [--controller PATH --set key=value] [--store DIR] [--out DIR] [--plot-only]

Files by role: ``settings`` (``ITPIStudySettings``: everything that changes a number), ``presets`` (the
named environments: ``paper``, the authors' set-up, and ``daily``), ``run`` (makes the
runs into the store, reads them back), ``analysis`` (pure functions: totals, findings), ``figures``,
``report`` (figures, table and PDF from the store only), ``cli`` (the command line).
"""
from ..setups.itpi import DEFAULT_ARMS, ITPIStudySettings, arm_specs
from .analysis import findings, summary_table
from .report import plot
from .run import load_study, run

__all__ = ["ITPIStudySettings", "arm_specs", "DEFAULT_ARMS", "run", "load_study", "plot", "findings", "summary_table"]
