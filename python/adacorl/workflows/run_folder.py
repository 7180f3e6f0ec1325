"""Run folders of the product commands (``adacorl learn``, ``simulate``, ``plan``).

A run folder holds ``config.json`` (the resolved configuration, with a fingerprint of every
input file so that a changed input is not mistaken for the same run), the results, and
``log.txt``; every file is written atomically, and a rerun of the same command with the
same configuration resumes (finished parts are read back, not recomputed). A folder holding
another configuration is refused.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from .._io import append_log_line
from ..errors import InvalidConfigError

__all__ = ["file_digest", "open_run", "log"]


def file_digest(path: str | Path, name: str) -> str:
    """The SHA-256 of a file (its identity in ``config.json``)."""
    p = Path(path)
    if not p.is_file():
        raise InvalidConfigError(f"{name}: no file at {str(p)!r}")
    h = hashlib.sha256()
    with open(p, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def open_run(out: str | Path, config: dict[str, Any], *, ignore: tuple[str, ...] = ()) -> Path:
    """Check ``out`` before any work; write ``config.json`` (a new run) or check it (a
    resumed one; keys in ``ignore``, such as the number of workers, may differ)."""
    from ..experiments._common import open_run_folder

    identity = {k: v for k, v in config.items() if k not in ignore}
    return open_run_folder(out, identity, config, ignore=ignore)


def log(out: Path, line: str) -> None:
    """Append ``line`` (with a time stamp) to ``out/log.txt``, rewriting it atomically."""
    append_log_line(out / "log.txt", line)
