"""The BSM1 scoreboard: every controller on the benchmark's own protocol, with the official noise.

    python -m experiments.bsm1_scoreboard [--rows a,b,c] [--weathers dry,rain,storm]
        [--sensors bsm1_official|ideal|bsm1] [--noise-seeds N] [--controller mod:Cls --set k=v ...]

Each row (a registry controller spec and its plant variant) runs the BSM1 protocol: the steady state
of the BSM1 default closed loop on the constant influent, the 14-day dry file, then each 14-day
weather file from the dry run's end, evaluated over days 7-14 (``settings``). The report
``reports/bsm1_scoreboard.pdf`` with ``reports/data/bsm1_scoreboard/scoreboard.csv``, ``.json`` and
``table.md``: per weather the indices against the default row in %, the default's published
numbers beside ours, EQI against OCI with the Pareto front, the violation bars (``report``).

Roles: ``settings`` (what runs), ``run`` (stores the runs, records failed rows), ``analysis`` (the
numbers from the store), ``figures``, ``report`` (outputs from the store only), ``cli`` (the command line).
"""
