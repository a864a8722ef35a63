"""The floor every study stands on: one closed-loop run as data and the function that makes it
(``runs``), the store keyed by all of a run's settings (``store``), the runs on the local cores or a
Dask cluster with one progress bar (``parallel``), the command-line frame (``cli``), PDF pages and the
documentation's tables (``pages``), where files go (``paths``), the environment presets and sensor
sets (``presets``), the ITPI family's settings (``study``) and the set-point sweep (``sweep``).

A study imports from here and from ``plant`` and ``controllers``, never from another study
(``tests/test_layers_and_hygiene.py``)."""
