"""How a settings field enters a store key: the one rule every store key and every controller spec
applies (they live in the layers above the plant; the plant's settings carry the rule's metadata).

A field's ``metadata={"store_key": ...}`` says:
- absent or True: always part of the key;
- False: never (a file's location, where its content hash counts; a switch that changes no number);
- "unless_none": left out while None: a setting added later whose None changes no number, so that the
  keys of the runs made before it stay theirs;
- "unless_default": left out while it equals the field's default, for the same reason where the setting
  has a value rather than None. Such a default is part of the keys' meaning and never changes
  (``tests/test_store.py`` pins each one).
"""
from __future__ import annotations

import dataclasses


def left_out(f: dataclasses.Field, value) -> bool:
    """Whether field ``f`` with ``value`` is left out of a key by its "unless_none" or "unless_default" rule."""
    mode = f.metadata.get("store_key", True)
    if mode == "unless_none":
        return value is None
    if mode == "unless_default":
        return f.default is not dataclasses.MISSING and value == f.default
    return False


def in_key(f: dataclasses.Field, value) -> bool:
    """Whether field ``f`` with ``value`` is part of a store key."""
    return f.metadata.get("store_key", True) is not False and not left_out(f, value)


__all__ = ["left_out", "in_key"]
