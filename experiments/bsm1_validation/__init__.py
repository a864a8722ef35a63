"""Validate the plant against the published BSM1 results.

    python -m experiments.bsm1_validation [--refs DIR] [--data DIR]

1. open-loop steady state (constant influent);
2. open-loop dynamic dry, rain, storm (Q_a = 55338 m3/d, KLa5 = 84 1/d);
3. closed-loop dynamic dry, rain, storm with the default PI loops and ideal sensors;
4. the same with the BSM1 sensors and actuator (DO class A, nitrate class B0, KLa5 actuator) and the
   measurement noise of the official BSM1 noise file (``plant.instrumentation.sensors.BSM1_OFFICIAL_NOISE``), against
   the published ``default_with_sensor_noise``; and with the noise off (the noise-free sensor dynamics).
The benchmark protocol: steady state on the constant influent, 14 days of the dry file, then the
14-day weather file, evaluated over its days 7-14. Each of the two 14-day simulations starts at its
own time 0, so with the official noise each reads the noise file from its start (as Simulink's From
Workspace block does in every simulation). The dry run is made once and shared by the three weathers.
Writes ``reports/data/bsm1_validation.json`` (each leaf {value, reference, rel_err}) and
``reports/figures/bsm1_validation.png``; ``plot()`` only reads the JSON.
"""
from .cli import main
from .figures import leaves, plot
from .run import leaf, performance_section, run, sensor_section, steady_state_section
from .settings import DATA_JSON, DEFAULT_DATA, DEFAULT_REFS, FIGURE, METRICS, NOISY_METRICS

__all__ = ["run", "plot", "main", "leaves", "leaf", "steady_state_section", "performance_section", "sensor_section",
           "DATA_JSON", "FIGURE", "DEFAULT_REFS", "DEFAULT_DATA", "METRICS", "NOISY_METRICS"]
