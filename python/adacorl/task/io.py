"""Task files: the specification of :mod:`adacorl.task.spec` as TOML or YAML.

``load_task(path)`` reads ``.toml`` (tomllib) or ``.yaml`` / ``.yml`` (PyYAML) and compiles
it; ``save_task(task, path)`` writes a task's specification atomically. Both formats hold
the same tree, so a file converts from one to the other unchanged.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Mapping

import yaml

from ..errors import InvalidTaskError
from .model import Task
from .spec import compile_spec
from .writer import file_format as _format
from .writer import save_task

__all__ = ["load_task", "save_task", "read_spec"]

class _Loader(yaml.SafeLoader):
    """YAML 1.1's safe loader with only ``true`` / ``false`` as booleans (as in YAML 1.2):
    task files write ``on: event`` and name states ``yes``, ``no``, ``off``."""


_BOOL = "tag:yaml.org,2002:bool"
_Loader.yaml_implicit_resolvers = {
    k: [(tag, rx) for tag, rx in v if tag != _BOOL]
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_Loader.add_implicit_resolver(_BOOL, re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
                              list("tTfF"))


def read_spec(path: str | Path) -> dict:
    """The specification tree of a task file (not compiled)."""
    path = Path(path)
    fmt = _format(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InvalidTaskError(f"path: cannot read {str(path)!r} ({exc.strerror})") from None
    try:
        tree = tomllib.loads(text) if fmt == "toml" else yaml.load(text, Loader=_Loader)
    except (tomllib.TOMLDecodeError, yaml.YAMLError) as exc:
        raise InvalidTaskError(f"{path.name}: not valid {fmt.upper()} ({exc})") from None
    except RecursionError:
        raise InvalidTaskError(f"{path.name}: nested too deeply to be a task file") from None
    if not isinstance(tree, Mapping):
        raise InvalidTaskError(f"{path.name}: expected a table of sections at the top, got "
                               f"{type(tree).__name__}")
    return dict(tree)


def load_task(path: str | Path) -> Task:
    """Read and compile a task file; errors name the file and the part at fault."""
    path = Path(path)
    spec = read_spec(path)
    try:
        return compile_spec(spec)
    except InvalidTaskError as exc:
        raise InvalidTaskError(f"{path.name}: {exc}") from None
