"""ADACORL step 1 (thesis Sec. 5.2): the collaborative task as a factored multi-agent MDP.

Build a task with :class:`TaskBuilder` or from a TOML / YAML file (:func:`load_task`); both
go through one specification (:mod:`adacorl.task.spec`) and one validation. A compiled
:class:`Task` lives in Rust as its factor tables plus their coupling.
"""

from .builder import TaskBuilder
from .factor import Factor
from .io import load_task, read_spec, save_task
from .model import Task
from .spec import compile_spec

__all__ = ["Task", "TaskBuilder", "Factor", "load_task", "save_task", "read_spec",
           "compile_spec"]
