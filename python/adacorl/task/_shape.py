"""The shapes a task specification's parts must have, checked where they are read: a part
that should be a table (mapping) or a list and is something else (a number, a string) is an
``InvalidTaskError`` naming the part, never a ``TypeError`` or ``AttributeError`` from deep
inside the compiler."""

from __future__ import annotations

from typing import Any, Mapping

from ..errors import InvalidTaskError

__all__ = ["table_of", "list_of", "pair_of"]


def table_of(where: str, v: Any) -> dict:
    """``v`` as a dict (``None`` is an empty table)."""
    if v is None:
        return {}
    if not isinstance(v, Mapping):
        raise InvalidTaskError(f"{where}: expected a table of keys, got {v!r:.60}")
    return dict(v)


def list_of(where: str, v: Any) -> list:
    """``v`` as a list (``None`` is an empty list; a string or a table is not a list)."""
    if v is None:
        return []
    if isinstance(v, (str, bytes, Mapping)) or not isinstance(v, (list, tuple)):
        raise InvalidTaskError(f"{where}: expected a list, got {v!r:.60}")
    return list(v)


def pair_of(where: str, v: Any, what: str = "[row, col]") -> tuple:
    """``v`` as a pair (a two-element list)."""
    if isinstance(v, (str, bytes, Mapping)) or not isinstance(v, (list, tuple)) or len(v) != 2:
        raise InvalidTaskError(f"{where}: expected {what}, got {v!r:.60}")
    return v[0], v[1]
