"""What every study's command line shares: the store and output options, settings given as
KEY=VALUE items, where the outputs go by default, the output folder's check, and the run-then-report
tail (run what the store lacks, Ctrl-C keeping the finished runs; then write the outputs from the
store and print where they are).

``--dask ADDRESS|local`` sends a study's runs to a Dask cluster (``executor_from_args``); the
connection is made, and an unreachable address refused, before any work, so nothing stored is
touched by a failed connection."""
from __future__ import annotations

import argparse
import dataclasses
import os
import re
import shlex
import sys
import tempfile
from fractions import Fraction
from pathlib import Path

from controllers.registry import parse_settings

from .paths import REPORTS, shown
from .store import StoreError, settings_key

_FRACTION = re.compile(r"^\s*-?\d+(\.\d*)?\s*/\s*\d+(\.\d*)?\s*$")


def add_store_options(ap, default_store: Path) -> None:
    """--workers, --store, --out, --plot-only and --no-progress, as every study takes them."""
    ap.add_argument("--workers", type=int, default=None, help="parallel processes, 1..cores (default: all cores)")
    ap.add_argument("--store", "--cache-dir", dest="store", type=Path, default=default_store,
                    help=f"where the runs are stored (default {shown(default_store)})")
    ap.add_argument("--out", type=Path, default=None,
                    help="folder of the PDF, figures and table (default: reports/ for the main job in the default "
                         "store; otherwise a folder beside the store named by the settings)")
    ap.add_argument("--plot-only", action="store_true", help="only write the outputs from the stored runs")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--dask", default=None, metavar="ADDRESS|local",
                    help="run on a Dask cluster: the address of a running scheduler (e.g. tcp://host:8786, from "
                         "`dask scheduler`) or 'local' for a LocalCluster on this machine (--workers processes); "
                         "the results come back here and are stored in --store")


SOLVER_HELP = ("how the plant is integrated (plant.simulation.solver.SolverSettings; default: {default}), e.g. "
               "fixed_step=rk4, fixed_step.steps_per_interval=180, fixed_step=null rtol=1e-6 (CVODES)")


def add_plant_options(ap, *, solver_default: str, sensors: dict | None = None, sensors_default: str | None = None,
                      sensors_help: str = "") -> None:
    """``--solver KEY=VALUE ...`` (every study that runs the plant) and, where a study offers a choice of
    sensor sets, ``--sensors NAME`` (one of ``sensors``): the one definition of both options.
    ``solver_default`` says how the study integrates without ``--solver``."""
    ap.add_argument("--solver", nargs="+", metavar="KEY=VALUE", default=[],
                    help=SOLVER_HELP.format(default=solver_default))
    if sensors is not None:
        ap.add_argument("--sensors", default=sensors_default, metavar="NAME",
                        help=f"the plant's sensors and actuators, one of {', '.join(sensors)}"
                             + (f" ({sensors_help})" if sensors_help else ""))


def solver_from(args, base):
    """The study's ``SolverSettings`` ``base`` with ``--solver``'s items set (ValueError naming the option)."""
    return replaced(base, getattr(args, "solver", None) or [], "--solver")


def sensors_from(args, choices: dict, base=None):
    """The ``Instrumentation`` ``--sensors`` names (``base`` without the option), or ValueError naming it."""
    name = getattr(args, "sensors", None)
    return base if name is None else choice("--sensors", name, choices, "sensor set")


def executor_from_args(args, *, connect_timeout_s: float | None = None):
    """The executor of ``--dask`` (an ``experiments.core.dask_backend.DaskExecutor``), or None without it (the
    local process pool). Refuses at once, as ValueError naming the option: an unreachable address
    (within ``connect_timeout_s`` [s], default ``DASK_CONNECT_TIMEOUT_S``), Dask not installed,
    ``--workers`` with an address (a cluster's size is set by its workers). Notes on stderr: no worker
    connected yet, workers with more than one thread (they run one run at a time per process)."""
    target = getattr(args, "dask", None)
    if target is None:
        return None
    from .dask_backend import DASK_CONNECT_TIMEOUT_S, DaskExecutor
    workers = getattr(args, "workers", None)
    try:
        if target != "local" and workers is not None:
            raise ValueError(f"--workers {workers} sets the processes of this machine; a cluster's size is set by "
                             "its workers (dask worker ADDRESS --nworkers N --nthreads 1)")
        executor = DaskExecutor(target, workers=workers, connect_timeout_s=connect_timeout_s or DASK_CONNECT_TIMEOUT_S)
    except (ImportError, ConnectionError, ValueError, TypeError, OSError) as exc:
        raise ValueError(f"--dask {target}: {exc}") from None
    threads = executor.threads_per_worker()
    if not threads:
        sys.stderr.write(f"--dask {executor.address}: no worker connected yet; the runs wait for workers "
                         f"(dask worker {executor.address} --nthreads 1)\n")
    elif max(threads.values()) > 1:
        sys.stderr.write(f"--dask {executor.address}: some workers have several threads; each runs one run at a time "
                         "(start them with --nthreads 1 and --nworkers N instead)\n")
    return executor


class ControllerOption(argparse.Action):
    """``--controller [NAME=]IMPORT_PATH``: one more controller of a study, as [path, [its --set items]]."""

    def __call__(self, parser, namespace, value, option_string=None):
        items = list(getattr(namespace, self.dest) or [])
        items.append([value, []])
        setattr(namespace, self.dest, items)


class SetOption(argparse.Action):
    """``--set KEY=VALUE ...``: the settings of the preceding ``--controller``."""

    def __call__(self, parser, namespace, values, option_string=None):
        items = namespace.controller or []
        if not items:
            parser.error("--set: give the controller first, e.g. --controller mypkg.mod:MyController --set gain=2")
        items[-1][1].extend(values)


def split_names(text: str) -> tuple:
    """A comma-separated option's names, blanks dropped."""
    return tuple(x.strip() for x in text.split(",") if x.strip())


def named_controllers(args, taken: set) -> tuple:
    """((name, ControllerSpec), ...) of the ``--controller [NAME=]PATH --set ...`` options, each spec
    checked now (a ValueError naming the option); a NAME given that ``taken`` holds (another row's or
    controller's) is refused, naming it; without NAME the object's name, made unique against ``taken``
    (which gets the names) by a suffix _2, _3, ..."""
    from controllers.registry import spec
    out = []
    for item, sets in getattr(args, "controller", None) or []:
        name, sep, path = item.partition("=")
        if not sep or ":" in name:  # no NAME= (an '=' inside the path is the path's)
            name, path = "", item
        try:
            s = spec(path.strip(), **{k: cli_value(v) for k, v in parse_settings(sets).items()})
        except (ValueError, TypeError) as exc:
            raise ValueError(f"--controller {item}: {exc}") from None
        if name.strip() in taken:
            raise ValueError(f"--controller {item}: the name {name.strip()!r} is taken (by a row or controller of the "
                             "same command); give another NAME=")
        name = name.strip() or path.strip().rsplit(":", 1)[-1].rsplit(".", 1)[-1]
        base, n = name, 2
        while name in taken:
            name, n = f"{base}_{n}", n + 1
        taken.add(name)
        out.append((name, s))
    return tuple(out)


def cli_value(v):
    """A CLI value: fractions such as 1/96 become numbers."""
    if isinstance(v, str) and _FRACTION.match(v):
        return float(Fraction(v.replace(" ", "")))
    return v


def replaced(obj, items: list[str], option: str):
    """``obj`` (a frozen dataclass) with the KEY=VALUE items set; nested fields as 'a.b=...' or a JSON
    object. Unknown fields and invalid values raise ValueError naming the option, the field and the
    valid fields."""
    if not items:
        return obj
    try:
        parsed = parse_settings(items)
    except ValueError as exc:
        raise ValueError(f"{option}: {exc}") from None
    changes = {}
    for k, v in parsed.items():
        head, _, rest = k.partition(".")
        changes.setdefault(head, {})
        if rest:
            changes[head][rest] = v
        else:
            changes[head] = v
    return _apply(obj, changes, option)


def _apply(obj, changes: dict, option: str):
    fields = {f.name: f for f in dataclasses.fields(obj)}
    unknown = sorted(set(changes) - set(fields))
    if unknown:
        raise ValueError(f"{option}: unknown setting(s) {unknown}; valid: {', '.join(sorted(fields))}")
    values = {}
    for k, v in changes.items():
        old = getattr(obj, k)
        if dataclasses.is_dataclass(old) and v is None:  # an optional group switched off, e.g. fixed_step=null
            values[k] = None
        elif isinstance(v, str) and fields[k].metadata.get("from_text"):  # a group named by text, fixed_step=rk4
            values[k] = v
        elif dataclasses.is_dataclass(old) and isinstance(v, dict):
            values[k] = _apply(old, {a.partition(".")[0]: b for a, b in v.items()}, f"{option} {k}")
        elif dataclasses.is_dataclass(old):
            subs = ", ".join(f"{k}.{f.name}" for f in dataclasses.fields(old))
            raise ValueError(f"{option} {k}: {k} is a group of settings ({type(old).__name__}), not one value; "
                             f"set its fields ({subs}), got {v!r}")
        else:
            v = cli_value(v)
            if isinstance(old, (int, float)) and not isinstance(old, bool) and not (
                    isinstance(v, (int, float)) and not isinstance(v, bool)):
                raise ValueError(f"{option} {k}: expected a number, got {v!r}")
            values[k] = v
    try:
        return dataclasses.replace(obj, **values)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{option}: {exc}") from None


def parse_arms(text: str | None, default: tuple) -> tuple:
    """The arm names of ``--settings`` (comma-separated; None: ``default``); one naming none is an error."""
    if text is None:
        return default
    arms = tuple(a.strip() for a in text.split(",") if a.strip())
    if not arms:
        raise ValueError(f"--settings {text!r} names no arm; give e.g. operator,itpi_0d (default {','.join(default)})")
    return arms


def parse_warmup(text: str | None) -> dict:
    """``--warmup CONSTANT_DAYS,DRY_DAYS`` as ITPIStudySettings fields ({} without it)."""
    if text is None:
        return {}
    try:
        c, d = (int(x) for x in text.split(","))
    except ValueError:
        raise ValueError(f"--warmup must be CONSTANT_DAYS,DRY_DAYS (integers, e.g. 84,28), got {text!r}") from None
    return dict(warmup_constant_d=c, warmup_dry_d=d)


def default_out(settings, main_settings, store_dir: Path, main_store: Path) -> Path:
    """Where the outputs go by default: ``reports/`` for the main job (its settings in its store); for
    anything else a folder beside the store named by the settings' key, so that a scaled-down or
    varied study never overwrites the main report."""
    if settings == main_settings and Path(store_dir).resolve() == Path(main_store).resolve():
        return REPORTS
    return Path(store_dir).parent / f"report-{settings_key(settings)[:8]}"


def check_writable(folder: Path) -> None:
    """StoreError unless a file can be written in ``folder`` or, where it does not exist yet, in the
    nearest folder above it (nothing is created)."""
    folder = Path(folder).resolve()
    existing = next(p for p in (folder, *folder.parents) if p.exists())
    try:
        if not existing.is_dir():
            raise NotADirectoryError(f"{existing} is not a folder")
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=existing)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise StoreError(f"--out: {folder} cannot be written ({exc}); choose another output folder") from None


def prepare(ap, args, build_settings, default_out, *, check=None):
    """Everything a study's command checks before any work, each bad input one ``ap.error`` line:
    the worker count, the settings (``build_settings(args)``, then ``check(settings)`` where given: a
    user's controller built once, say), the store, the output folder(s) (``args.out`` or
    ``default_out(settings, store_dir)``: a folder, or a dict of folders) and, unless ``--plot-only``,
    the executor (``--dask`` connects here). Returns (settings, store, out, executor)."""
    from .parallel import check_workers
    from .store import Store
    try:
        try:
            check_workers(args.workers)
        except ValueError as exc:
            raise ValueError(f"--workers: {exc}") from None
        settings = build_settings(args)
        if check is not None:
            check(settings)
        store = Store(args.store)
        out = args.out or default_out(settings, args.store)
        for folder in (out.values() if isinstance(out, dict) else (out,)):
            check_writable(folder)  # the output folder too (made when the outputs are written)
        executor = None if args.plot_only else executor_from_args(args)
    except (ValueError, TypeError, ImportError, StoreError) as exc:
        ap.error(str(exc).splitlines()[0])
    return settings, store, out, executor


def choice(option: str, value: str, choices: dict, what: str):
    """``choices[value]``, or a ValueError naming ``option`` and the valid names."""
    if value not in choices:
        raise ValueError(f"{option}: unknown {what} {value!r}; expected one of {', '.join(choices)}")
    return choices[value]


def command_line(ap, argv) -> str:
    """The command as typed, for the report (``argv`` None: this process's arguments)."""
    return " ".join([ap.prog, *(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))])


def run_then_report(ap, *, run, plot, store, plot_only: bool, missing: tuple) -> dict:
    """``run()`` unless ``plot_only``, then ``plot()``; errors of type ``missing`` (a run the report
    needs is not stored) end the command with that one line; failed runs (``RunsFailed``) end it with
    exit status 1 and the list of what failed, the others stored. Returns the outputs {name: path(s)}."""
    if not plot_only:
        from .errors import RunsFailed
        try:
            run()
        except KeyboardInterrupt:
            sys.exit(f"\ninterrupted: the finished runs are stored in {shown(store.root)}; run the same command "
                     "again to go on")
        except RunsFailed as exc:  # the other runs are stored; no report from an incomplete study
            sys.exit(f"{ap.prog}: {exc}\n(the stored runs are in {shown(store.root)}; no report was written)")
        except StoreError as exc:  # a full disk: the message says where the finished runs went
            sys.exit(f"{ap.prog}: error: {exc}")
    try:
        outputs = plot()
    except missing as exc:
        ap.exit(2, f"{ap.prog}: error: {exc}\n")
    for name, path in outputs.items():
        for p in (path if isinstance(path, list) else [path]):
            print(f"{name}: {shown(p)}")
    return outputs


__all__ = ["add_store_options", "add_plant_options", "solver_from", "sensors_from", "SOLVER_HELP", "check_writable",
           "cli_value", "default_out", "executor_from_args", "replaced", "prepare", "command_line", "choice",
           "run_then_report", "parse_arms", "parse_warmup", "ControllerOption", "SetOption",
           "split_names", "named_controllers"]
