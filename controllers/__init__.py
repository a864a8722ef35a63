"""Controllers of wwtp-bench, all behind the ``Controller`` interface of ``controllers.base``."""
