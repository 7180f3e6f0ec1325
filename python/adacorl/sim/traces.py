"""Human-only traces for learning the human's AMM (ADACORL step 2's data)."""

from __future__ import annotations

from .. import _core
from .._validate import positive_int, seed_of
from ..amm.data import Trajectories
from ..errors import InvalidModelError
from ..task.model import Task
from .loop import g_table as _g_table

__all__ = ["human_traces"]


def human_traces(task: Task, human, n_traces: int, *, length: int,
                 finish_after: int | None = None, seed=0, g=None) -> Trajectories:
    """``n_traces`` traces of ``human`` acting in ``task`` with the robot idle, with the
    human's true latent states ``x``.

    The human observes ``s_A = g(s_E0, s_H, wait)`` (``s_H`` without ``g``). A trace ends
    after ``length`` steps or once the human has finished ``finish_after`` counted
    activities. Trace ``i`` depends only on ``seed`` and ``i``.
    """
    if not isinstance(task, Task):
        raise InvalidModelError(f"task: expected an adacorl.task.Task, got {type(task).__name__}")
    if not isinstance(human, _core.SimHuman):
        raise InvalidModelError(f"human: expected a SimHuman, got {type(human).__name__}")
    n = positive_int("n_traces", n_traces)
    L = positive_int("length", length)
    fin = None if finish_after is None else positive_int("finish_after", finish_after)
    g_arr = _g_table(g)
    s, a, x, off = _core.human_traces(task.core, human, n, L, seed_of(seed), fin, g_arr)
    return Trajectories(s, a, off, x=x)
