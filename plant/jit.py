"""Compiling the plant's CasADi functions to C at build time (JIT), for every part that builds them
(the simulator's integrator, the NMPC's NLP, the benchmark's levers).

Choices made here:
- JIT changes the time a run takes, never its numbers (``tests/test_layers_and_hygiene.py`` compares a
  compiled and an interpreted run to the last bit), so it is a setting of how a simulator is built
  (``plant.simulator.SolverSettings.jit``, ``Simulator(jit=...)``), left out of the store key;
- where a setting leaves it open (``None``), this process's default decides: on, unless
  ``set_default(False)`` was called (the test suite does: its many short simulations would each pay a
  compile of about a second);
- the generated C files and libraries go into ``BUILD_DIR``, never into the user's folder; file names
  carry random suffixes, so processes share the folder, and CasADi removes its files when the
  function is freed. A plain ``ca.Function`` honours the shell compiler's ``directory`` option, so
  ``options()`` alone keeps its files there. CasADi's solvers built on an oracle (CVODES, IPOPT) write
  the C source of their oracle's functions into the current folder whatever the options say (CasADi
  3.8 generates it without a folder, ``OracleFunction::generate_dependencies``), so their build runs
  inside ``oracle_build()``, which makes ``BUILD_DIR`` the working directory for the duration of that
  one call, under a lock, so that no two builds of this process move it at once. The alternatives
  measured (an absolute ``jit_name``, refused by CasADi; ``common_options``, refused for the
  Jacobian; the oracle as a JIT-compiled Function, the same numbers without a file in the current
  folder but 60 % slower CVODES steps, its derivatives interpreted) were each worse;
- no C compiler on the PATH (``$CC``, else gcc, else cc) means interpreted functions, with one warning.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import threading
import warnings
from pathlib import Path

BUILD_DIR = Path(tempfile.gettempdir()) / "wwtp_bench_jit"
"""Where the generated C files and libraries go."""
FLAGS = ("-O2",)
"""The C compiler's flags."""

_state = {"default": True, "warned": False}
_BUILD_LOCK = threading.Lock()


def set_default(enabled: bool) -> None:
    """Set this process's default for builds that leave JIT open (``jit=None``)."""
    if not isinstance(enabled, bool):
        raise TypeError(f"plant.jit.set_default: enabled must be True or False, got {enabled!r}")
    _state["default"] = enabled


def default() -> bool:
    """This process's default: True unless ``set_default(False)`` was called."""
    return _state["default"]


def resolve(jit: bool | None) -> bool:
    """``jit``, or this process's default where it is None."""
    if jit is not None and not isinstance(jit, bool):
        raise TypeError(f"jit must be True, False or None (the process default), got {jit!r}")
    return default() if jit is None else jit


def compiler() -> str | None:
    """The C compiler JIT uses (``$CC``, else gcc, else cc, on the PATH), or None."""
    return shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")


def options(jit: bool | None = None) -> dict | None:
    """CasADi options that JIT-compile a Function into ``BUILD_DIR``, or None where ``jit`` (resolved by
    ``resolve``) is off or no C compiler is found (warned once per process)."""
    if not resolve(jit):
        return None
    cc = compiler()
    if cc is None:
        if not _state["warned"]:
            warnings.warn("no C compiler found: the plant's functions are not JIT-compiled "
                          "(simulation is slower, results are the same)", RuntimeWarning, stacklevel=2)
            _state["warned"] = True
        return None
    BUILD_DIR.mkdir(parents=True, exist_ok=True)
    return {"jit": True, "compiler": "shell",
            "jit_options": {"compiler": cc, "flags": list(FLAGS), "verbose": False, "directory": f"{BUILD_DIR}/"},
            "jit_name": "wwtp_bench_jit", "jit_temp_suffix": True}


@contextlib.contextmanager
def oracle_build():
    """Build a CasADi solver with a JIT-compiled oracle (CVODES, IPOPT) inside: ``BUILD_DIR`` is the
    working directory meanwhile (where CasADi writes the oracle's C source), under a process-wide lock,
    and the previous one is restored after, whatever happens."""
    BUILD_DIR.mkdir(parents=True, exist_ok=True)
    with _BUILD_LOCK:
        here = os.getcwd()
        os.chdir(BUILD_DIR)
        try:
            yield BUILD_DIR
        finally:
            os.chdir(here)


__all__ = ["BUILD_DIR", "FLAGS", "set_default", "default", "resolve", "compiler", "options", "oracle_build"]
