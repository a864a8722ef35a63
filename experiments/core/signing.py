"""Files that this machine wrote and only this machine may unpickle: a keyed hash (HMAC-SHA256) of each,
recorded in a manifest beside them, checked before anything is read back.

Some files cannot be plain data: a training's checkpoint holds Stable-Baselines3's model and replay
buffer and the environments mid-episode, which only pickle writes and reads, and unpickling runs code
from the file. Choices made here:
- such files are written with a manifest of their HMACs under a key that lives outside every store and
  report folder (``key_path``: the user's configuration folder, created on first use, readable by its
  owner only); the manifest is itself signed, so an entry removed from it, added to it or changed is
  seen; a file someone else crafted, edited, truncated or copied from another machine does not
  verify, so it is never unpickled; a file in a signed folder that its manifest does not list (one
  planted there) makes the folder fail too, and a reader reads only the files the manifest lists
  (``verified``);
- the key is made once, atomically (written whole to a temporary file, then linked into place), so
  processes that start at the same moment all read the same complete key;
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
import tempfile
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
    """This machine's key, made (readable by its owner only) where there is none yet: written whole to a
    temporary file, then hard-linked into place, which fails where another process linked its key first
    (that one is read): nobody ever reads a key half written."""
    path = key_path()
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".signing-", dir=path.parent)
        try:
            os.fchmod(fd, 0o600)
            with os.fdopen(fd, "w") as fh:
                fh.write(secrets.token_hex(32))
            try:
                os.link(tmp, path)
            except FileExistsError:  # another process made it meanwhile: its key is the key
                pass
        finally:
            os.unlink(tmp)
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


def mac_of(data: bytes) -> str:
    """The HMAC-SHA256 (hex) of ``data`` under this machine's key."""
    return hmac.new(_key(), data, hashlib.sha256).hexdigest()


def matches(data: bytes, mac: str) -> bool:
    """Whether ``mac`` is the HMAC of ``data`` under this machine's key (in constant time)."""
    return isinstance(mac, str) and hmac.compare_digest(mac_of(data), mac)


def _manifest_mac(key: bytes, files: dict) -> str:
    return hmac.new(key, json.dumps(files, sort_keys=True).encode(), hashlib.sha256).hexdigest()


def sign(folder: Path, names) -> Path:
    """Write the manifest of ``folder``: the HMAC of each file of ``names`` (its files must be complete),
    and the HMAC of that list itself."""
    key = _key()
    files = {n: _mac(key, Path(folder) / n) for n in sorted(names)}
    doc = {"files": files, "manifest_hmac": _manifest_mac(key, files)}
    return atomic_write_text(Path(folder) / MANIFEST, json.dumps(doc, indent=1) + "\n")


def problems(folder: Path, required=()) -> list[str]:
    """What keeps ``folder`` from verifying (empty: the manifest is signed by this machine's key, every
    file it lists is there with the HMAC recorded, every file of ``required`` is listed, and the folder
    holds no file it does not list), one phrase each, naming the file."""
    folder = Path(folder)
    try:
        doc = json.loads((folder / MANIFEST).read_text())
        files, mac = doc["files"], doc["manifest_hmac"]
        if not isinstance(files, dict):
            raise TypeError("files is not a mapping")
    except (OSError, ValueError, KeyError, TypeError):
        return [f"{folder / MANIFEST} is missing or unreadable (a partial or foreign folder)"]
    key = _key()
    if not (isinstance(mac, str) and hmac.compare_digest(_manifest_mac(key, files), mac)):
        return [f"{folder / MANIFEST} does not match its signature (its list of files was edited, or it was "
                "written on another machine)"]
    out = [f"{folder / n} is not in the manifest" for n in required if n not in files]
    listed = set(files) | {MANIFEST}
    out += [f"{p} is not in the manifest (a file planted in a signed folder)" for p in sorted(folder.iterdir())
            if p.name not in listed]
    for name, file_mac in files.items():
        path = folder / name
        if not path.is_file():
            out.append(f"{path} is missing")
        elif not hmac.compare_digest(_mac(key, path), str(file_mac)):
            out.append(f"{path} does not match its signature (edited, truncated, or written on another machine)")
    return out


def listed(folder: Path) -> tuple:
    """The files the manifest of a verified ``folder`` lists (``problems`` empty): the only ones to read."""
    return tuple(sorted(json.loads((Path(folder) / MANIFEST).read_text())["files"]))


__all__ = ["sign", "problems", "listed", "mac_of", "matches", "key_path", "MANIFEST", "KEY_ENV"]
