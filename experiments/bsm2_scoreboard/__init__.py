"""The BSM2 scoreboard: the BSM2 plant-wide under each control strategy on the ring test's closed-loop
protocol (609 days of the dynamic influent, evaluated over days 245-609), with the default closed loop
against the CL-IDEAL sheet and the ammonium cascade tuned on BSM2 (``experiments.bsm2_scoreboard.tuning``)."""
