import json
import os
import tempfile
from pathlib import Path

import pytest

from plant.infrastructure import jit
from plant.inputs.influent import OFFICIAL_DATA_DIR

# The suite's many short simulations run interpreted: compiling each simulator's functions with a C
# compiler costs seconds, more than it saves over a few simulated days; the numbers are the same to
# the last bit (test_jit_and_interpreted_functions_give_the_same_numbers_to_the_last_bit). Forked
# worker processes inherit this process's default; a subprocess or a Dask worker compiles.
jit.set_default(False)
# The tests sign and verify checkpoints with a key of their own, not the user's (experiments.core.signing);
# worker processes and subprocesses inherit it.
os.environ.setdefault("WWTP_BENCH_SIGNING_KEY", str(Path(tempfile.mkdtemp(prefix="wwtp_key_")) / "key"))

ROOT = Path(__file__).resolve().parents[1]
BSM1_DATA = OFFICIAL_DATA_DIR             # the official influent files, shipped with the package
REFS = ROOT / "experiments" / "data"      # the BSM1 reference numbers, shipped with the experiments


def _need(path: Path) -> Path:
    if not path.exists():  # shipped data: missing means a broken checkout, an error, never a skip
        raise FileNotFoundError(f"reference data {path} is missing from this checkout")
    return path


@pytest.fixture(scope="session")
def bsm1_data() -> Path:
    return _need(BSM1_DATA)


@pytest.fixture(scope="session")
def reference() -> dict:
    return json.loads(_need(REFS / "bsm1_reference.json").read_text())


@pytest.fixture(scope="session")
def sim():
    from plant.bsm1.simulator import Simulator
    return Simulator()


@pytest.fixture(scope="session")
def closed_loop_ss(sim, bsm1_data):
    from plant.bsm1.steady_state import steady_state
    from plant.inputs.influent import read_influent
    from plant.instrumentation.operation import DEFAULT_CLOSED_LOOP
    const = read_influent(bsm1_data / "constinfluent.ascii")
    return steady_state(sim, DEFAULT_CLOSED_LOOP, const.data[0])


VALIDATION_METHODS = ("cvodes", "rk4")
"""The integration methods the validation is asserted with (``plant.simulation.solver.SolverSettings.fixed_step``)."""


@pytest.fixture(scope="session")
def validation_of(tmp_path_factory, bsm1_data):
    """The full validation experiment of a method ('cvodes' or 'rk4'), run once per test session and
    method: 12 runs of 14 d with ideal sensors, 8 with the BSM1 sensors (4 of them with the official
    noise); about 2 min with CVODES, 30 s with RK4."""
    from experiments import bsm1_validation
    from plant.simulation.solver import FixedStep, SolverSettings
    from tests.compiled_plant import jit_compiled
    made = {}

    def of(method: str) -> dict:
        if method not in made:
            solver = SolverSettings() if method == "cvodes" else SolverSettings(fixed_step=FixedStep(method))
            out = tmp_path_factory.mktemp(f"validation_{method}") / "bsm1_validation.json"
            with jit_compiled():
                made[method] = bsm1_validation.run(REFS, bsm1_data, out, solver=solver)
        return made[method]

    return of


@pytest.fixture(scope="session", params=VALIDATION_METHODS)
def validation(request, validation_of):
    """The validation with each method the studies may use: every assertion on it holds for both."""
    return validation_of(request.param)


@pytest.fixture(scope="session")
def pdf_text():
    """The text of a PDF report (pypdf), whitespace collapsed: what a reader of the pages sees."""
    from pypdf import PdfReader

    def read(path) -> str:
        return " ".join(" ".join(page.extract_text() or "" for page in PdfReader(path).pages).split())
    return read


@pytest.fixture(scope="session")
def cascade_sim():
    """A plant with an ammonium cascade (a plain tuning of about SIMC's size for the BSM1 tank 5, not a
    tuned one) on ideal sensors, interpreted: building it is 0.2 s against 10 s with JIT, and the tests
    that use it run a few dozen steps."""
    from plant.bsm1.simulator import Simulator
    from plant.instrumentation.loops import AmmoniaCascade, LocalLoops, PIParameters
    pi = PIParameters(K=5.0, Ti_d=0.0166, Tt_d=0.0083, offset=1.0, u_min=0.5, u_max=3.0)
    return Simulator(loops=LocalLoops(nh4_tank5=AmmoniaCascade(pi, ff_gain_g_m3=2.0, ff_reference_load_kg_d=580.0)),
                     jit=False)


HEAVY_FIRST = ("test_reference.py", "test_itpi_ablation.py", "test_comparison_and_sweep.py",
               "test_instruction_time.py", "test_nmpc.py", "test_do_loop.py", "test_dask.py", "test_bsm1_scoreboard.py")
"""The test files of the longest runs (their module fixtures make a study or the validation), started
first: the two workers each take one file at a time (--dist loadfile), so the longest files started
last would leave one core idle at the end."""


def pytest_collection_modifyitems(session, config, items):
    rank = {name: k for k, name in enumerate(HEAVY_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: the rest keep their order
