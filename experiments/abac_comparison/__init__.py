"""The BSM1 default control against ammonia-based aeration control (ABAC) without and with the
influent-load feedforward, over the BSM1 protocol in the three weathers.

    python -m experiments.abac_comparison [--nh4 G_M3] [--out FILE]

prints the table and writes the numbers and the tuning as JSON (default ``reports/data/abac_comparison.json``).

The protocol is the validation's (``experiments.setups.protocol.run_dynamic``): steady state on the
constant influent under the controller compared, 14 days of the dry file, then the 14-day weather
file evaluated over its days 7-14. Two plants: ideal sensors, and the BSM1 sensors and KLa5
actuator without noise plus the influent NH4 sensor (``controllers.abac.ABAC_SENSORS``).

Choices made here:
- one cascade tuning for both plants: ``tune_abac`` on the plant with sensors (the tuning a plant
  would get; on ideal sensors the fitted dead time is a fifth and SIMC's tight tuning seven times
  as aggressive);
- the default runs on the plant without the cascade (the validated BSM1 default, to the last bit);
  the ABAC's steady state starts from the default's, the cascade's integral at zero.
"""
from .cli import main
from .report import table
from .run import CONTROLLERS, METRICS, compare, summary

__all__ = ["compare", "summary", "table", "main", "CONTROLLERS", "METRICS"]
