"""Naming a task on the command line: a task file (TOML or YAML) or a built-in task.

Built-in tasks carry their simulated ground-truth human and its Markovian version (the
hand-crafted AMM): ``shared_workspace`` and ``handover`` (the thesis's sizes) and their
``_small`` versions.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import InvalidConfigError

__all__ = ["BUILTIN_TASKS", "resolve_task"]

BUILTIN_TASKS = ("shared_workspace", "shared_workspace_small", "handover", "handover_small")


def _builtin(name: str):
    if name.startswith("shared_workspace"):
        from ..domains.kitchen import SharedWorkspace as cls
    else:
        from ..domains.handover import Handover as cls
    return cls.small() if name.endswith("_small") else cls()


def resolve_task(spec: Any, name: str = "task"):
    """``(task, domain)``: ``domain`` is the built-in task's object (its ground truth and
    hand-crafted human), or None for a task file. Errors name ``name``."""
    from ..task import load_task

    if not isinstance(spec, (str, Path)) or not str(spec):
        raise InvalidConfigError(f"{name}: expected a task file or one of {BUILTIN_TASKS}, "
                                 f"got {spec!r}")
    text = str(spec)
    if text in BUILTIN_TASKS:
        dom = _builtin(text)
        return dom.task, dom
    p = Path(text)
    if p.suffix.lower() not in (".toml", ".yaml", ".yml"):
        raise InvalidConfigError(f"{name}: {text!r} is neither a task file (.toml, .yaml) nor "
                                 f"a built-in task {BUILTIN_TASKS}")
    if not p.is_file():
        raise InvalidConfigError(f"{name}: no task file at {text!r}")
    return load_task(p), None
