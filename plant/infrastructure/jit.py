"""Compiling the plant's CasADi functions to C at build time (JIT), for every part that builds them
(the simulator's integrator, the NMPC's NLP, the benchmark's levers).

Choices made here:
- JIT changes the time a run takes, never its numbers (``tests/test_layers_and_hygiene.py`` compares a
  compiled and an interpreted run to the last bit), so it is a setting of how a simulator is built
  (``plant.simulation.solver.SolverSettings.jit``, ``Simulator(jit=...)``), left out of the store key;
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
- a plain Function can instead be compiled once per machine (``compiled``): its C source is generated
  into ``CACHE_DIR``, hashed, and the library built under that hash (a temporary file renamed into
  place, so concurrent processes never load a half-written one) and loaded by every process that
  generates the same source. The fixed-step integrator is compiled so (``plant.bsm1.simulator``): every
  worker and test then pays its compile once per machine, not once per process;
- no C compiler on the PATH (``$CC``, else gcc, else cc) means interpreted functions, with one warning.
"""
from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
import warnings
from pathlib import Path

import casadi as ca

BUILD_DIR = Path(tempfile.gettempdir()) / "wwtp_bench_jit"
"""Where the generated C files and libraries go."""
CACHE_DIR = BUILD_DIR / "cache"
"""The libraries ``compiled`` builds, named by the hash of their C source."""
FLAGS = ("-O2",)
"""The C compiler's flags."""

_state = {"default": True, "warned": False}
_BUILD_LOCK = threading.Lock()


def set_default(enabled: bool) -> None:
    """Set this process's default for builds that leave JIT open (``jit=None``)."""
    if not isinstance(enabled, bool):
        raise TypeError(f"plant.infrastructure.jit.set_default: enabled must be True or False, got {enabled!r}")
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


def compiled(fn: ca.Function) -> ca.Function | None:
    """``fn`` compiled to C and loaded as an external Function with the same name, inputs and outputs,
    from the library cached under the hash of its C source (and the compiler, its flags and CasADi's
    version) in ``CACHE_DIR``, built now where missing; None where no C compiler is found (warned once)
    or the compile fails (warned)."""
    cc = compiler()
    if cc is None:
        options(True)  # the one warning
        return None
    name = fn.name()
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    gen.add(fn)
    source = gen.dump()
    digest = hashlib.sha256("\0".join((source, cc, *FLAGS, ca.__version__)).encode()).hexdigest()[:20]
    lib = CACHE_DIR / f"{name}-{digest}.so"
    if not lib.is_file():
        CACHE_DIR.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{name}-{digest}-", suffix=".c", dir=CACHE_DIR)
        with os.fdopen(fd, "w") as fh:
            fh.write(source)
        tmp_lib = tmp[:-2] + ".so"
        try:
            done = subprocess.run([cc, *FLAGS, "-shared", "-fPIC", tmp, "-o", tmp_lib], capture_output=True,
                                  text=True)
            if done.returncode != 0:
                warnings.warn(f"compiling {name} failed ({done.stderr.strip().splitlines()[:1]}); using the "
                              "interpreted function (slower, the same numbers)", RuntimeWarning, stacklevel=2)
                return None
            os.replace(tmp_lib, lib)  # atomic: another process sees the whole library or none
        finally:
            for leftover in (tmp, tmp_lib):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(leftover)
    return ca.external(name, str(lib))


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


__all__ = ["BUILD_DIR", "CACHE_DIR", "FLAGS", "set_default", "default", "resolve", "compiler", "options",
           "oracle_build", "compiled"]
