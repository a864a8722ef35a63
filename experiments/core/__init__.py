"""The framework every study stands on: one closed-loop run as data and the function that makes it
(``runs``), the store keyed by all of a run's settings (``store``), the runs on the local cores
(``parallel``) or a Dask cluster (``dask_backend``) with one progress bar (``progress``), the errors
they share (``errors``), the command-line frame (``cli``), PDF pages and the documentation's tables
(``pages``) and where files go (``paths``).

It holds no study's content: that is in ``experiments.setups`` (shared by several studies) or in the
study's own package. A study imports from here, from ``experiments.setups``, ``plant`` and
``controllers``, never from another study (``tests/test_layers_and_hygiene.py``)."""
