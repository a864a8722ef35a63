"""The content several studies share, above the framework of ``experiments.core``: the ITPI family's
settings and the reading of its runs (``itpi``), the named environment presets and sensor sets
(``presets``), the tariffs by name (``tariffs``), the BSM1 protocol as the validation runs it
(``protocol``) and the set-point sweep (``sweep``).

Studies import from here and from the framework; this package imports only the framework, never a
study (``tests/test_layers_and_hygiene.py``)."""
