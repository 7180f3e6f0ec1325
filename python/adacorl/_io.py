"""Atomic writes: a result, log, model or record file is either complete or absent, never
half-written (the content goes to a temporary file beside the target, renamed onto it only
once complete; an exception or a Ctrl-C on the way removes the temporary file).

Output locations are checked before any work: :func:`check_output_file` for a file,
:func:`check_output_dir` for a run or results folder.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any, Callable

from .errors import InvalidConfigError

__all__ = ["atomic_write", "atomic_write_text", "atomic_write_json", "check_output_dir",
           "check_output_file"]


def _as_path(path: Any, name: str) -> Path:
    if isinstance(path, bool) or not isinstance(path, (str, os.PathLike)) or str(path) == "":
        raise InvalidConfigError(f"{name}: expected a file or folder path, got {path!r}")
    return Path(path)


def _creatable(p: Path, name: str) -> None:
    """The nearest existing ancestor of ``p`` must be a writable folder (``p`` is then
    creatable); nothing is created."""
    parent = p.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise InvalidConfigError(f"{name}: {str(p)!r} cannot be created: {str(parent)!r} is a "
                                 "file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InvalidConfigError(f"{name}: {str(p)!r} cannot be created: the folder "
                                 f"{str(parent)!r} is not writable")


def check_output_dir(path: Any, name: str = "out") -> Path:
    """Check that ``path`` is a folder adacorl may write into (an existing writable folder,
    or one that can be created); raise :class:`InvalidConfigError` naming ``name`` and the
    path otherwise. Creates nothing."""
    p = _as_path(path, name)
    if p.exists():
        if not p.is_dir():
            raise InvalidConfigError(f"{name}: {str(p)!r} is a file, not a folder")
        if not os.access(p, os.W_OK | os.X_OK):
            raise InvalidConfigError(f"{name}: the folder {str(p)!r} is not writable")
        return p
    _creatable(p, name)
    return p


def check_output_file(path: Any, name: str = "path") -> Path:
    """Check that a file can be written at ``path`` (not a folder; its folder exists or can
    be created and is writable); raise :class:`InvalidConfigError` naming ``name``."""
    p = _as_path(path, name)
    if p.is_dir():
        raise InvalidConfigError(f"{name}: {str(p)!r} is a folder; give a file name")
    if p.parent.exists():
        check_output_dir(p.parent, name)
    else:
        _creatable(p.parent, name)
    return p


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: str | os.PathLike, write: Callable[[str], None], *,
                 name: str = "path") -> Path:
    """Call ``write(tmp_path)`` then rename the temporary file onto ``path``. A bad ``path``
    (a folder, under a file, not writable) raises :class:`InvalidConfigError` naming
    ``name`` before ``write`` runs; if ``write`` raises (or Ctrl-C arrives) nothing is left
    behind and an existing file at ``path`` is unchanged."""
    target = check_output_file(path, name)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidConfigError(f"{name}: cannot create the folder {str(target.parent)!r} "
                                 f"({exc.strerror or exc})") from None
    tmp: str | None = None
    try:
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
        os.close(fd)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 is for the temporary name only
        write(tmp)
        os.replace(tmp, target)
        tmp = None
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
    return target


def atomic_write_text(path: str | os.PathLike, text: str, *, name: str = "path") -> Path:
    def _w(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)

    return atomic_write(path, _w, name=name)


def atomic_write_json(path: str | os.PathLike, obj: Any, *, name: str = "path") -> Path:
    """``obj`` as indented JSON (serialised first: a value JSON cannot hold raises before
    anything is written)."""
    return atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=True) + "\n", name=name)


def append_log_line(path: str | os.PathLike, line: str) -> Path:
    """Append ``line`` with a time stamp to the text file ``path``, rewriting it atomically
    (a run folder's ``log.txt``)."""
    import time

    p = Path(path)
    old = p.read_text(encoding="utf-8") if p.exists() else ""
    return atomic_write_text(p, f"{old}{time.strftime('%Y-%m-%d %H:%M:%S')} {line}\n")
