"""The data files shipped inside the package, checked against their recorded SHA-256 when read.

``plant/data/SHA256SUMS`` records the hash of every shipped data file (the format of ``sha256sum``:
``<hex digest>  <path relative to plant/data>``); the provenance of each file is in the README.md of
its folder. ``check(path)`` is called by the readers of shipped files (the influent reader among
them): a shipped file whose content differs from its record (edited, truncated, replaced) gives a
``ShippedDataWarning`` naming the file and both hashes, once per file and content. A file outside
the package, a user's own, is not checked.
"""
from __future__ import annotations

import functools
import hashlib
import warnings
from pathlib import Path

DATA_DIR = Path(__file__).resolve().parents[1] / "data"
MANIFEST = DATA_DIR / "SHA256SUMS"


class ShippedDataWarning(UserWarning):
    """A shipped data file differs from the one its provenance records."""


@functools.lru_cache(maxsize=1)
def recorded() -> dict:
    """{path relative to ``plant/data``: SHA-256 hex digest} from ``SHA256SUMS``."""
    out = {}
    for lineno, line in enumerate(MANIFEST.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        digest, sep, name = line.partition("  ")
        if not sep or len(digest) != 64:
            raise ValueError(f"{MANIFEST}:{lineno}: expected '<64 hex digits>  <file>', got {line!r}")
        out[name.strip()] = digest
    return out


def sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@functools.lru_cache(maxsize=64)
def _checked(path: str, mtime_ns: int, size: int) -> str | None:
    """The warning text for a shipped file that differs from its record (None where it agrees)."""
    rel = Path(path).relative_to(DATA_DIR).as_posix()
    want = recorded().get(rel)
    if want is None:
        return None
    got = sha256(path)
    if got == want:
        return None
    return (f"shipped data file {path} differs from the one whose provenance plant/data records (SHA-256 {got[:16]}... "
            f"instead of {want[:16]}...): results made with it are not those of the official file; restore it "
            "(reinstall the package) or use a copy outside the package")


def check(path) -> None:
    """Warn (``ShippedDataWarning``, once per file and content) if ``path`` is a shipped data file whose
    content is not the recorded one; any other file passes unchecked."""
    p = Path(path).resolve()
    if DATA_DIR not in p.parents:
        return
    st = p.stat()
    message = _checked(str(p), st.st_mtime_ns, st.st_size)
    if message is not None:
        warnings.warn(message, ShippedDataWarning, stacklevel=3)


__all__ = ["check", "recorded", "sha256", "ShippedDataWarning", "DATA_DIR", "MANIFEST"]
