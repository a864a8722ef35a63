"""The plant's functions JIT-compiled for the tests' long runs (the suite runs them interpreted,
``tests/conftest.py``)."""
import contextlib

from plant.infrastructure import jit


@contextlib.contextmanager
def jit_compiled():
    """The plant's functions JIT-compiled inside: for the long runs (the validation's 28-day runs),
    where the compile pays (124 against 165 s of CPU measured for the validation)."""
    old = jit.default()
    jit.set_default(True)
    try:
        yield
    finally:
        jit.set_default(old)
