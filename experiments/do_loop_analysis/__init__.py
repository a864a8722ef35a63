"""The tank-5 DO loop analysed with python-control: linear models, FOPDT + SIMC tuning, margins,
linear vs nonlinear step responses, anti-windup under saturation.

    python -m experiments.do_loop_analysis [--K 25 --Ti-min 2.88] [--out reports] [--store DIR]

``DOLoopSettings`` (``settings.py``) holds everything that changes a number; ``run(settings)``
(``run.py``) computes the analysis (``analysis.py``) or reuses its results cached under the
settings' key; ``plot(settings)`` (``report.py``) reads only that cache and writes the figures (``figures.py``)
and the PDF report, whose every set-up line comes from the settings that ran; ``cli.py`` is the command line.

The loop includes the DO sensor and KLa actuator lags (BSM1: T90 1 min and 4 min); Q_a and the
other inputs are held at the operating point.
"""
from .analysis import compute, linear_vs_nonlinear_kla_step, step_test_fopdt
from .cli import main
from .report import findings, plot, setup_lines
from .run import cache_paths, load_cached, run
from .settings import AntiWindupCase, DOLoopSettings

__all__ = ["DOLoopSettings", "AntiWindupCase", "compute", "run", "plot", "main", "load_cached", "cache_paths",
           "linear_vs_nonlinear_kla_step", "step_test_fopdt", "setup_lines", "findings"]
