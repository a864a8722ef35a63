"""Four kinds of controller on the same plant: fixed DO 2 g/m3, the operator, the trained ITPI agent
and the economic NMPC with each forecast (perfect, diurnal, persistence), planning from the true
state (the oracle) and, with the perfect forecast, from an extended Kalman filter of the sensors.

    python -m experiments.controller_comparison [--data DIR] [--scenarios dry,rain,storm,random]
        [--controllers fixed_2.0,operator,itpi,nmpc_perfect,nmpc_diurnal,nmpc_persistence,nmpc_perfect_ekf]
        [--controller [KEY=]NAME_OR_IMPORT_PATH [--set key=value ...]] [--nmpc key=value ...]
        [--cost key=value ...] [--sensors bsm1|bsm1_noise_free|ideal] [--days D] [--workers N]
        [--store DIR] [--out DIR] [--plot-only]

The plant has the BSM1 sensors, KLa5 actuator and noise (``--sensors ideal``: the BSM1 ideal case);
the report pairs each estimating NMPC with its oracle twin (cost, EQI, violations, estimation error).

Scenarios: the BSM1 dry, rain and storm weeks (7 dry days, then 7 days of the weather; days 7-14
evaluated; built in, or the official files with ``--data``) and days 400-428 of the ITPI study's
random weather (seed 0, built-in influent). Every controller starts a window from the same plant
state, the end of one pre-run per scenario: the BSM1 default control (DO 2 g/m3) until day 7 of a
week, the operator until day 400 of the random weather. The ITPI agent is trained as in the study
(90 days of instruction, then its own learning over days 0-365 of the random weather) and frozen.
The report also shows the set-point sweep (``experiments.setpoint_sweep``) on the same weeks and a
check of the NMPC's prediction model against the full plant.

Files by role: ``settings`` (``ComparisonSettings``: everything that changes a number; each run a
``RunSettings``), ``run`` (makes the runs into the store, reads them back; the prediction check),
``analysis`` (the table rows and findings), ``figures``, ``report`` (figures, table and PDF from the
store only), ``cli`` (the command line).
"""
from .analysis import findings, summary_rows
from .report import plot, setup_sections
from .run import MissingRunError, load_results, missing_runs, prediction_check, run
from .settings import (
                       CONTROLLER_KEYS,
                       DEFAULT_CONTROLLER_KEYS,
                       NMPC_EKF_KEYS,
                       NMPC_KEYS,
                       SCENARIO_KEYS,
                       SENSOR_SETS,
                       STORE,
                       ComparisonSettings,
                       PredictionCheck,
                       ScenarioWindow,
                       Training,
                       comparison_settings,
                       controller_specs,
                       default_out,
                       scenario_windows,
)

__all__ = ["ComparisonSettings", "ScenarioWindow", "Training", "PredictionCheck", "comparison_settings",
           "controller_specs", "scenario_windows", "default_out", "run", "load_results", "missing_runs",
           "prediction_check", "MissingRunError", "plot", "setup_sections", "summary_rows", "findings",
           "CONTROLLER_KEYS", "DEFAULT_CONTROLLER_KEYS", "NMPC_KEYS", "NMPC_EKF_KEYS", "SENSOR_SETS", "SCENARIO_KEYS",
           "STORE"]
