"""Writing a task specification (the plain tree of :mod:`adacorl.task.spec`) to a TOML or
YAML file. Below the model and the compiler (it reads a task only through its ``spec``), so
that ``Task.save`` and the file reader both use it without an import cycle."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np
import yaml

from .._io import atomic_write_text
from ..errors import InvalidTaskError

if TYPE_CHECKING:
    from .model import Task

__all__ = ["file_format", "plain", "save_task"]

_SUFFIXES = (".toml", ".yaml", ".yml")


def file_format(path: Path) -> str:
    """``"toml"`` or ``"yaml"`` by the file's suffix."""
    suf = path.suffix.lower()
    if suf not in _SUFFIXES:
        raise InvalidTaskError(f"path: {str(path)!r} must end in .toml, .yaml or .yml")
    return "toml" if suf == ".toml" else "yaml"


def plain(obj: Any) -> Any:
    """A deep copy made of dicts, lists, str, int, float and bool only (what a file holds)."""
    if isinstance(obj, Mapping):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if obj is None or isinstance(obj, (str, int, float, bool)):
        return obj
    raise InvalidTaskError(f"specification: cannot store a {type(obj).__name__} ({obj!r})")


def save_task(task: Task | Mapping[str, Any], path: str | Path) -> Path:
    """Write a task's specification (or a specification tree) to ``path``, atomically."""
    path = Path(path)
    fmt = file_format(path)
    spec = task if isinstance(task, Mapping) else getattr(task, "spec", task)
    if spec is None:
        raise InvalidTaskError("task: was not built from a specification; nothing to save")
    tree = plain(spec)
    if fmt == "toml":
        import tomli_w

        text = tomli_w.dumps(_toml_safe(tree))
    else:
        text = yaml.safe_dump(tree, sort_keys=False, default_flow_style=None, width=100)
    return atomic_write_text(path, text)


def _toml_safe(tree: Any) -> Any:
    """TOML has no null: drop keys whose value is None."""
    if isinstance(tree, dict):
        return {k: _toml_safe(v) for k, v in tree.items() if v is not None}
    if isinstance(tree, list):
        return [_toml_safe(v) for v in tree]
    return tree
