"""One store for the runs of every study: each run under a key that hashes its whole settings.

A run's settings are a frozen dataclass (nested dataclasses, tuples, numbers, strings). The key is
the SHA-256 of their canonical JSON together with ``FORMAT_VERSION`` (of the stored files), the
digest of the plant's code the run runs (``code_version``: every module of ``plant`` that the modules
of the settings' types import, transitively, found by following the imports,
``plant.infrastructure.sources``) and ``MODEL_VERSION`` (of the studies' and controllers' own code
that makes runs: bump it when such a change changes numbers; a user's controller is keyed by its own
sources), so that:
- changing any setting, at any depth, gives another key and the run is recomputed;
- changing it back finds the stored run again;
- changing the code of the plant that a run runs (not its docstrings or comments) recomputes the run,
  and a change elsewhere in the plant (another plant's modules) keeps its key; the digest is the code
  this process imported, taken at its first use: a run is keyed by the code that made it, even where
  the files change while it runs;
- a stored run is only reused for exactly the settings that made it (the settings are stored in
  plain JSON inside the file, ``meta['settings']``, and compared on loading, not only the hash).

Files are ``SimulationResult.save`` archives (one format, written atomically) named
``<prefix>-<key>.npz``, with the settings also written beside them as ``<prefix>-<key>.json`` for a
reader (the archive's copy is the one that counts). An unreadable, truncated or mismatching file is
named in a warning and recomputed, never trusted; so is a run whose numbers or metadata are not those
its signature was made of (``unverified``: edited or damaged after it was stored, or stored under
another machine's key) or whose step costs are not the sums of their terms.

The signature (``meta['content_hmac']``) is the HMAC, under this machine's signing key
(``experiments.core.signing``), of everything a stored run holds: its arrays and weather labels and
its whole metadata (the settings, the evaluation, a controller's trained state, the timings), so that
an edited number, even with a plain hash recomputed beside it, does not verify. A run is signed where
it is stored: by this machine for the runs of its own process pool, and on arrival for a run a Dask
worker returns (``meta['made_on']`` says which). An artifact (``save_artifact``) is signed the same way.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import tempfile
import warnings
from pathlib import Path

import numpy as np

from plant.infrastructure.files import (
    FileWriteError,
    arrays_sha256,
    atomic_write,
    atomic_write_text,
    remove_stale_temporaries,
)
from plant.infrastructure.keys import in_key
from plant.infrastructure.sources import code_digest, module_closure, package_sources
from plant.simulation.result import SimulationResult

from . import signing

FORMAT_VERSION = 3
ARTIFACT_FORMAT = 1
MODEL_VERSION = "2026.12-2"


NOT_USED = "it is not used (the study's run, without --plot-only, makes it again)"
"""What becomes of a stored file that cannot be trusted."""


class StoreError(RuntimeError):
    """The store folder cannot be used (not a folder, not writable) or a run could not be written
    into it (the message names the file and the reason)."""


def to_jsonable(obj):
    """Canonical plain-JSON form of settings: dataclasses become {"__type__": name, field: ...}, numbers
    floats (90 and 90.0 are one setting); the fields ``plant.infrastructure.keys.in_key`` leaves out are left
    out (never, while None, while at their default)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out = {"__type__": type(obj).__name__}
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if in_key(f, value):  # plant.infrastructure.keys: the one rule of which fields a key holds
                out[f.name] = to_jsonable(value)
        return out
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in sorted(obj.items(), key=lambda kv: str(kv[0]))}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, (np.integer, np.floating, np.bool_)):
        obj = obj.item()
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, (int, float)):  # 90 and 90.0 are the same setting
        return float(obj) if math.isfinite(obj) else repr(float(obj))
    raise TypeError(f"setting {obj!r} of type {type(obj).__name__} cannot be part of a store key "
                    "(use numbers, strings, tuples or frozen dataclasses)")


CODE_PACKAGES = ("plant",)
"""The packages whose code the key holds (``code_version``)."""
WALKED_PACKAGES = ("plant", "controllers", "experiments")
"""The packages whose imports are followed to find it."""
_CODE_VERSION: dict = {}


def _setting_modules(obj, out: set) -> set:
    """The modules that define the dataclasses of a settings tree."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out.add(type(obj).__module__)
        for f in dataclasses.fields(obj):
            _setting_modules(getattr(obj, f.name), out)
    elif isinstance(obj, (list, tuple)):
        for v in obj:
            _setting_modules(v, out)
    elif isinstance(obj, dict):
        for v in obj.values():
            _setting_modules(v, out)
    return out


def plant_sources_of(roots) -> dict:
    """{module: path} of the ``CODE_PACKAGES`` modules that the modules ``roots`` import, transitively."""
    sources = {}
    for root in sorted(roots):
        sources.update(module_closure(root, lambda name, path: name.partition(".")[0] in WALKED_PACKAGES))
    return {name: path for name, path in sources.items() if name.partition(".")[0] in CODE_PACKAGES}


def code_version(settings=None) -> str:
    """The digest (20 hex digits) of the plant's code that runs of ``settings`` run: the ``CODE_PACKAGES``
    modules that the modules defining the settings' types import, transitively, their docstrings left out
    (None: every module of the plant). Taken once per process and set of modules: the code this process
    runs."""
    roots = frozenset(_setting_modules(settings, set())) if settings is not None else None
    if roots not in _CODE_VERSION:
        sources = package_sources("plant") if roots is None else plant_sources_of(roots)
        _CODE_VERSION[roots] = code_digest(sources)[:20]
    return _CODE_VERSION[roots]


def canonical_json(settings) -> str:
    return json.dumps(to_jsonable(settings), sort_keys=True, separators=(",", ":"))


def settings_key(settings) -> str:
    """The store key of ``settings`` (20 hex digits of a SHA-256)."""
    payload = json.dumps({"format": FORMAT_VERSION, "model": MODEL_VERSION, "code": code_version(settings),
                          "settings": to_jsonable(settings)}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(payload.encode()).hexdigest()[:20]


class Store:
    """A folder of stored runs. ``Store(path)`` checks at once that the folder can be written."""

    def __init__(self, root, *, check: bool = True):
        self.root = Path(root)
        if check:
            self.check_writable()
            remove_stale_temporaries(self.root)  # what a killed write left behind

    def check_writable(self) -> None:
        """Raise StoreError, naming the folder and the remedy, unless a file can be written there."""
        if self.root.exists() and not self.root.is_dir():
            raise StoreError(f"store {self.root} exists and is not a folder; choose another store folder")
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            fd, probe = tempfile.mkstemp(prefix=".probe-", dir=self.root)
            os.close(fd)
            os.unlink(probe)
        except OSError as exc:
            raise StoreError(f"store {self.root} is not writable ({exc.strerror or exc}); choose a writable "
                             "store folder") from None

    @staticmethod
    def _prefix(settings) -> str:
        label = getattr(settings, "label", None)
        label = label() if callable(label) else label
        text = str(label or type(settings).__name__)
        return "".join(c if c.isalnum() or c in "._" else "_" for c in text)[:60]

    def path(self, settings) -> Path:
        return self.root / f"{self._prefix(settings)}-{settings_key(settings)}.npz"

    def load(self, settings) -> SimulationResult | None:
        """The stored run of exactly these settings, or None (missing; unreadable or mismatching: warned)."""
        path = self.path(settings)
        if not path.exists():  # the same settings stored under another label
            found = sorted(self.root.glob(f"*-{settings_key(settings)}.npz"))
            if not found:
                return None
            path = found[0]
        try:
            res = SimulationResult.load(path)
        except ValueError as exc:
            warnings.warn(f"store: {exc}; {NOT_USED}", RuntimeWarning, stacklevel=2)
            return None
        want = json.loads(canonical_json(settings))
        if res.meta.get("settings") != want or res.meta.get("key") != settings_key(settings):
            warnings.warn(f"store: {path} was made with other settings than its name says; {NOT_USED}",
                          RuntimeWarning, stacklevel=2)
            return None
        why = unverified(res)
        if why:
            warnings.warn(f"store: {path} {why}; {NOT_USED}", RuntimeWarning, stacklevel=2)
            return None
        return res

    def has(self, settings) -> bool:
        return self.load(settings) is not None

    def save(self, settings, result: SimulationResult) -> Path:
        """Store ``result`` under the key of ``settings`` (the settings go into ``result.meta``)."""
        path = self.path(settings)
        result.meta.update(settings=json.loads(canonical_json(settings)), key=settings_key(settings),
                           format_version=FORMAT_VERSION, model_version=MODEL_VERSION,
                           code_version=code_version(settings))
        result.meta.setdefault("made_on", "this machine")
        result.meta[SIGNATURE] = signing.mac_of(signed_content(result))
        try:
            result.save(path)
            atomic_write_text(path.with_suffix(".json"), json.dumps(result.meta["settings"], indent=1,
                                                                    sort_keys=True) + "\n")
        except FileWriteError as exc:
            raise StoreError(f"store: {exc}") from exc
        return path

    # -- results that are not simulations (an analysis' summary and curves): the same keys, one write
    def artifact_paths(self, settings) -> tuple[Path, Path]:
        """The JSON (settings and data) and NPZ (arrays) files of a result of ``settings``."""
        stem = f"{self._prefix(settings)}-{settings_key(settings)}.result"
        return self.root / f"{stem}.json", self.root / f"{stem}.npz"

    def save_artifact(self, settings, data: dict, arrays: dict | None = None) -> Path:
        """Store a result that is not a simulation: ``data`` (plain JSON: numbers, strings, lists,
        dicts; inf and NaN allowed) and ``arrays`` ({name: numpy array}), under the key of
        ``settings``, atomically (the arrays first: the JSON is written only beside complete arrays)."""
        jpath, npath = self.artifact_paths(settings)
        key = settings_key(settings)
        doc = {"format": ARTIFACT_FORMAT, "key": key, "settings": json.loads(canonical_json(settings)),
               "data": data, "arrays": bool(arrays), "data_sha256": _json_sha256(data),
               "arrays_sha256": arrays_sha256(arrays or {})}
        doc[SIGNATURE] = signing.mac_of(_artifact_content(doc))
        text = json.dumps(doc, indent=1, default=_plain_number)
        try:
            if arrays:
                atomic_write(npath, lambda p: np.savez_compressed(p, __key__=np.array(key), **arrays))
            atomic_write_text(jpath, text + "\n")
        except FileWriteError as exc:
            raise StoreError(f"store: {exc}") from exc
        return jpath

    def load_artifact(self, settings) -> tuple[dict, dict] | None:
        """``(data, arrays)`` stored for exactly ``settings``, or None; a damaged file, a missing half
        or a file of other settings is named in a warning and treated as missing."""
        jpath, npath = self.artifact_paths(settings)
        if not jpath.exists() and not npath.exists():
            return None
        if not jpath.exists():
            return _distrust(jpath, "is missing (its other half is there)")
        key = settings_key(settings)
        try:
            doc = json.loads(jpath.read_text())
            data, stored, stored_key, has_arrays = doc["data"], doc["settings"], doc["key"], doc["arrays"]
        except (OSError, UnicodeDecodeError, ValueError, TypeError, KeyError) as exc:
            return _distrust(jpath, f"is unreadable ({type(exc).__name__}: {exc})")
        if stored_key != key or stored != json.loads(canonical_json(settings)):
            return _distrust(jpath, "was made with other settings than its name says")
        if doc.get("data_sha256") != _json_sha256(data) or not signing.matches(_artifact_content(doc),
                                                                                 doc.get(SIGNATURE)):
            return _distrust(jpath, "was edited after it was stored, or stored under another machine's key (its "
                                    "data do not give its signature)")
        arrays = {}
        if has_arrays:
            if not npath.exists():
                return _distrust(npath, "is missing (its other half is there)")
            try:
                with np.load(npath, allow_pickle=False) as z:
                    arrays = {k: z[k] for k in z.files}  # reads every array: a truncated file fails here
                npz_key = str(arrays.pop("__key__"))
            except Exception as exc:  # zipfile, zlib, OSError, a missing key: all mean "not readable"
                return _distrust(npath, f"is unreadable ({type(exc).__name__}: {exc})")
            if npz_key != key:
                return _distrust(npath, "belongs to other settings than its name says")
        if doc.get("arrays_sha256") != arrays_sha256(arrays):
            return _distrust(npath, "was edited or damaged after it was stored (its arrays do not give its content "
                                    "hash)")
        return data, arrays

    def get_or_run(self, settings, run, **kwargs) -> SimulationResult:
        """The stored run, or ``run(settings, **kwargs)`` stored now."""
        res = self.load(settings)
        if res is None:
            res = run(settings, **kwargs)
            self.save(settings, res)
        return res


COST_TERMS = ("energy_EUR", "sludge_EUR", "fines_EUR")
"""The terms a stored run's per-step cost ``cost_EUR`` is the sum of."""
IDENTITY_RTOL = 1e-12
"""How far [-] a step's cost may be from the sum of its terms (their sum's rounding)."""


SIGNATURE = "content_hmac"
"""The field of a stored run's metadata (and of an artifact's JSON) that holds its signature."""


def signed_content(res: SimulationResult) -> bytes:
    """What a stored run's signature is the HMAC of: the digest of its arrays and weather labels, and its
    whole metadata but the signature itself, as canonical JSON."""
    meta = {k: v for k, v in res.meta.items() if k != SIGNATURE}
    return (res.content_sha256() + "\n" + json.dumps(meta, sort_keys=True, default=_plain_number)).encode()


def _artifact_content(doc: dict) -> bytes:
    return json.dumps({k: v for k, v in doc.items() if k not in (SIGNATURE, "data")}, sort_keys=True,
                      default=_plain_number).encode()


def unverified(res: SimulationResult) -> str | None:
    """Why a loaded run cannot be trusted, or None: its numbers or metadata are not those its signature
    was made of (edited or damaged after it was stored, stored under another machine's key, or stored
    before runs were signed), or a step's cost is not the sum of its terms (energy + sludge + fines)."""
    recorded = res.meta.get(SIGNATURE)
    if recorded is None:
        return "carries no signature (stored before runs were signed)"
    if not signing.matches(signed_content(res), recorded):
        return ("was edited or damaged after it was stored, or stored under another machine's key (its numbers "
                "and metadata do not give its signature)")
    for prefix in ("", *sorted({k.split(".", 1)[0] + "." for k in res.steps if "." in k})):
        names = [prefix + t for t in ("cost_EUR", *COST_TERMS)]
        if not all(n in res.steps for n in names):
            continue
        total, parts = res.steps[names[0]], sum(res.steps[n] for n in names[1:])
        gap = np.abs(total - parts) > IDENTITY_RTOL * np.maximum(1.0, np.abs(total))
        if gap.any():
            k = int(np.flatnonzero(gap)[0])
            return (f"has a step cost that is not the sum of its terms ({names[0]} {total[k]:.9g} EUR against "
                    f"energy + sludge + fines {parts[k]:.9g} EUR at step {k})")
    return None


def _distrust(path: Path, why: str) -> None:
    warnings.warn(f"store: {path} {why}; {NOT_USED}", RuntimeWarning, stacklevel=3)
    return None


def _json_sha256(data) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=_plain_number).encode()).hexdigest()


def _plain_number(v):
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")


__all__ = ["FORMAT_VERSION", "ARTIFACT_FORMAT", "MODEL_VERSION", "CODE_PACKAGES", "code_version", "Store",
           "StoreError", "canonical_json", "settings_key", "to_jsonable", "unverified", "signed_content", "SIGNATURE"]
