"""Files that this machine wrote and only this machine may unpickle: a keyed hash (HMAC-SHA256) of each,
recorded in a manifest beside them, checked before anything is read back.

Some files cannot be plain data: a training's checkpoint holds Stable-Baselines3's model and replay
buffer and the environments mid-episode, which only pickle writes and reads, and unpickling runs code
from the file. Choices made here:
- such files are written with a manifest of their HMACs under a key that lives outside every store and
  report folder (``key_path``: the user's configuration folder, created on first use, readable by its
  owner only); a file someone else crafted, edited, truncated or copied from another machine does not
  verify, so it is never unpickled;
- a folder that does not verify is named in a warning with what failed, and the caller falls back (a
  training resumes from its previous checkpoint or restarts), losing that work but running nothing;
- everything that can be plain data (policies, stored runs, settings) is written as plain data instead
  and needs no key (``controllers.policy_files.save_policy``, ``experiments.core.store``).
"""
from __future__ import annotations

import hashlib
import hmac
import json
import os
import secrets
from pathlib import Path

from plant.infrastructure.files import atomic_write_text

MANIFEST = "manifest.json"
"""The manifest's file name in a signed folder."""
KEY_ENV = "WWTP_BENCH_SIGNING_KEY"
"""Environment variable naming another key file (a cluster's shared key, a test's temporary one)."""


def key_path() -> Path:
    """Where this machine's signing key is: ``$WWTP_BENCH_SIGNING_KEY``, else ``$XDG_CONFIG_HOME`` (or
    ``~/.config``) ``/wwtp-bench/signing.key``."""
    given = os.environ.get(KEY_ENV)
    if given:
        return Path(given)
    base = Path(os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config")
    return base / "wwtp-bench" / "signing.key"


def _key() -> bytes:
    """This machine's key, made (readable by its owner only) where there is none yet."""
    path = key_path()
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:  # another process made it meanwhile
            pass
        else:
            with os.fdopen(fd, "w") as fh:
                fh.write(secrets.token_hex(32))
    key = path.read_text().strip()
    try:
        raw = bytes.fromhex(key)
    except ValueError:
        raw = b""
    if len(raw) < 16:
        raise ValueError(f"signing key {path} is not a key (expected 64 hex digits); remove it to make a new one")
    return raw


def _mac(key: bytes, path: Path) -> str:
    return hmac.new(key, path.read_bytes(), hashlib.sha256).hexdigest()


def sign(folder: Path, names) -> Path:
    """Write the manifest of ``folder``: the HMAC of each file of ``names`` (its files must be complete)."""
    key = _key()
    doc = {"files": {n: _mac(key, Path(folder) / n) for n in sorted(names)}}
    return atomic_write_text(Path(folder) / MANIFEST, json.dumps(doc, indent=1) + "\n")


def problems(folder: Path, required=()) -> list[str]:
    """What keeps ``folder`` from verifying (empty: every file of its manifest is there and has the HMAC
    recorded, and every file of ``required`` is in the manifest), one phrase each, naming the file."""
    folder = Path(folder)
    try:
        files = json.loads((folder / MANIFEST).read_text())["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return [f"{folder / MANIFEST} is missing or unreadable (a partial or foreign folder)"]
    out = [f"{folder / n} is not in the manifest" for n in required if n not in files]
    key = _key()
    for name, mac in files.items():
        path = folder / name
        if not path.is_file():
            out.append(f"{path} is missing")
        elif not hmac.compare_digest(_mac(key, path), str(mac)):
            out.append(f"{path} does not match its signature (edited, truncated, or written on another machine)")
    return out


__all__ = ["sign", "problems", "key_path", "MANIFEST", "KEY_ENV"]
