"""Files written whole or not at all, and the temporaries an interrupted write leaves behind.

``atomic_write(path, write)`` calls ``write(tmp)`` on a temporary file beside ``path`` and renames it
onto ``path``: a reader sees the old file or the new one, never half of one. The temporary's name
carries the writing process's id (``.<name>.<pid>.tmp<suffix>``), so that ``remove_stale_temporaries``
can tell the leftovers of a killed process (its id no longer runs) from a write in progress.
A write that fails (a full disk, a file-size limit, no permission) raises ``FileWriteError`` naming
the file and the reason; the temporary is removed and the old file, if any, is left as it was.
"""
from __future__ import annotations

import hashlib
import os
import re
from pathlib import Path

import numpy as np

_TEMPORARY = re.compile(r"^\..+\.(\d+)\.tmp(\.[A-Za-z0-9]+)?$")


class FileWriteError(OSError):
    """A file could not be written; the message names it and the reason."""


def temporary_for(path: Path) -> Path:
    """The temporary file beside ``path`` that this process writes before the rename."""
    return path.with_name(f".{path.name}.{os.getpid()}.tmp{path.suffix}")


def atomic_write(path, write) -> Path:
    """Write ``path`` atomically: ``write(tmp)`` on a temporary beside it, then a rename. Returns
    ``path``; a failure raises ``FileWriteError`` naming ``path`` (nothing is left behind)."""
    path = Path(path)
    tmp = temporary_for(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write(tmp)
        tmp.replace(path)
    except OSError as exc:
        raise FileWriteError(f"{path} could not be written ({type(exc).__name__}: {exc.strerror or exc}); "
                             "free some space or choose another folder") from exc
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def atomic_write_text(path, text: str) -> Path:
    """``atomic_write`` of a text file (UTF-8)."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def _running(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: running
        return True
    return True


def remove_stale_temporaries(folder) -> list[Path]:
    """Remove the temporaries in ``folder`` (not below it) whose writing process no longer runs: the
    leftovers of a write killed between its start and its rename. Returns what was removed."""
    folder = Path(folder)
    removed = []
    if not folder.is_dir():
        return removed
    for p in folder.iterdir():
        m = _TEMPORARY.match(p.name)
        if m and p.is_file() and not _running(int(m.group(1))):
            try:
                p.unlink()
                removed.append(p)
            except OSError:  # removed by another process meanwhile, or not ours to remove
                pass
    return removed


def arrays_sha256(arrays: dict, extra: bytes = b"") -> str:
    """The SHA-256 of named arrays (their names, dtypes, shapes and bytes, in name order) and ``extra``:
    the content hash a stored file carries and is checked against on loading."""
    h = hashlib.sha256()
    for name, a in sorted(arrays.items()):
        a = np.ascontiguousarray(a)
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    h.update(extra)
    return h.hexdigest()


__all__ = ["arrays_sha256", "FileWriteError", "atomic_write", "atomic_write_text", "remove_stale_temporaries",
           "temporary_for"]
