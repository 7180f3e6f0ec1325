"""Closed-loop episodes of the R-DESPOT robot with a simulated human (thesis Sec. 5.5.2,
5.6): :func:`run_episode` is :func:`adacorl.sim.run` with a :class:`DespotPolicy` and a
:class:`SimulatedHuman`, kept for its short form."""

from __future__ import annotations

from .. import _core
from .._validate import flag
from ..errors import InvalidConfigError, InvalidDataError, InvalidModelError
from ..planning.despot import Planner
from .loop import run
from .policies import DespotPolicy
from .records import EpisodeRecord

__all__ = ["run_episode"]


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
    if planner.model is not model:
        raise InvalidDataError("planner: plans on another model than the robot POMDP given")
    return run(model, DespotPolicy(planner, flag("interleaved", interleaved)), human,
               max_steps=max_steps, safety_stop=safety_stop, random_state=random_state, g=g,
               meta=meta)


