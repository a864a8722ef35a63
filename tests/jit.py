"""The plant's functions JIT-compiled for the tests' long runs (the suite runs them interpreted,
``tests/conftest.py``)."""
import contextlib
import os


@contextlib.contextmanager
def jit_compiled():
    """The plant's functions JIT-compiled inside: for the long runs (the validation's 28-day runs),
    where the compile pays (124 against 165 s of CPU measured for the validation)."""
    old = os.environ.get("WWTP_BENCH_JIT")
    os.environ["WWTP_BENCH_JIT"] = "1"
    try:
        yield
    finally:
        os.environ["WWTP_BENCH_JIT"] = old if old is not None else "0"
