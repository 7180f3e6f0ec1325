"""Closed-loop episodes (thesis Sec. 5.5.2, 5.6): the task stepped in Rust with a simulated
human, the robot planning online on its POMDP, the world's safety stop (Sec. 5.6.1: the
robot halts with its no-op while within the safety radius of the human, until the human
leaves), the exact belief over ``x_H`` updated with the executed action. With
``interleaved`` (the default) the next action is searched while the current one executes
and taken from that tree once the new state is observed.
"""

from __future__ import annotations

import numpy as np

from .. import _core
from .._validate import flag, positive_int, seed_of
from ..errors import InvalidConfigError, InvalidModelError
from ..planning.despot import Planner
from .records import EpisodeRecord

__all__ = ["run_episode"]


def _g_table(g) -> np.ndarray | None:
    """``g`` as the ``uint32`` table Rust takes. Rust checks its shape and range against the
    task and the simulated human; what a cast would hide (rank, float or negative entries,
    silently truncated or wrapped) is checked here."""
    if g is None:
        return None
    arr = np.asarray(g)
    if arr.ndim != 3:
        raise InvalidModelError(f"g: expected shape (S_E | 1, S_H, A_R | 1), got {arr.shape}")
    if not np.issubdtype(arr.dtype, np.integer):
        raise InvalidModelError(f"g: expected integer observable states, got dtype {arr.dtype}")
    bad = (arr < 0) | (arr > np.iinfo(np.uint32).max)
    if bad.any():
        i = tuple(int(v) for v in np.argwhere(bad)[0])
        raise InvalidModelError(f"g: entry {i} is {int(arr[i])}, not an observable state")
    return np.ascontiguousarray(arr, dtype=np.uint32)


def run_episode(model, planner: Planner, human, *, max_steps: int | None = None,
                interleaved: bool = True, safety_stop: bool = True, random_state=0,
                g=None, meta: dict | None = None) -> EpisodeRecord:
    """One episode of ``planner`` (built for ``model``, a robot POMDP) with ``human`` (a
    :class:`SimHuman`).

    ``max_steps`` defaults to the task's horizon. ``random_state`` seeds the world (initial
    state, the human's choices, the task's outcomes); the planner has its own seed. ``g``
    maps task states to the simulated human's observable states (default ``s_H``).
    """
    if not isinstance(model, _core.RobotPomdp):
        raise InvalidModelError(f"model: expected a RobotPomdp, got {type(model).__name__}")
    if not isinstance(planner, Planner):
        raise InvalidConfigError(f"planner: expected a Planner, got {type(planner).__name__}")
    if not isinstance(human, _core.SimHuman):
        raise InvalidModelError(f"human: expected a SimHuman, got {type(human).__name__}")
    if max_steps is None:
        max_steps = model.task.horizon if getattr(model, "task", None) is not None and \
            model.task.horizon else None
        if max_steps is None:
            raise InvalidConfigError("max_steps: the task has no horizon; give max_steps")
    steps = positive_int("max_steps", max_steps)
    g_arr = _g_table(g)
    d = _core.run_world(model, planner._inner, human, steps, flag("interleaved", interleaved),
                        flag("safety_stop", safety_stop), seed_of(random_state), g_arr)
    K = model.num_latent
    d["belief"] = d["belief"].reshape(-1, K)
    return EpisodeRecord(**d, meta=dict(meta or {}))
