"""Speed benchmark: simulated days per wall-clock second of the 14-day closed-loop dry run.

    python -m experiments.benchmark [--repeat 3] [--influent FILE] [--noise | --nmpc | --main-job | --replay]

Runs the BSM1 default PI control (DO 2 g/m3 in tank 5, nitrate 1 g N/m3 in tank 2) over 14 dry
days of the built-in influent, one 15-min interval per integrator call (the way supervisory
controllers drive it), pinned to one core where the OS allows, with the right-hand side
JIT-compiled and interpreted. Prints the speed and where the time goes (CVODES statistics), then
the same run as a closed loop around the plant: a fixed operation with the step cost, the operator
and the ITPI agent (each with the step cost), against the bare plant (``loop_overhead``); and the
bare plant with the BSM1 sensors and KLa5 actuator, without and with the measurement noise
(``sensor_speeds``).
With ``--noise``: why the noisy plant is slower, and what integrating it differently would buy: the
CVODES steps and time per 15-min interval of the plant with the BSM1 sensors, without noise, with it as
the plant integrates it (one call per interval, the noise a piecewise-linear input with a kink each
minute), and with the levers measured against it (``noise_levers``).
With ``--replay``: what replaying the operator's stored run saves an instructed ITPI arm of the main
job (``run_replay``).
With ``--nmpc``: the economic NMPC's solve times over one closed-loop built-in dry day (96
decisions, perfect forecast), median and 95th percentile, with the NLP JIT-compiled and not; and the
NMPC planning from the EKF on the plant with the BSM1 sensors and noise: its solve and its whole
decision (the filter's update included).

One module per mode (``plant``, ``noise``, ``nmpc``, ``main_job``, ``replay``), what they share in
``common``, the command line in ``cli``; each mode writes its table for the documentation's speed page
(``common.write_docs``).
"""
