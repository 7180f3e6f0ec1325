"""The one closed loop (thesis Sec. 5.5.2, 5.6), run in Rust
(``crates/core/src/sim/closed_loop.rs``): a world (a task with its teammate, or a POMDP
simulating itself) stepped with a robot policy, the safety stop (Sec. 5.6.1: the robot is
held with its no-op while within the human's safety radius), the robot's exact belief over
``x_H`` updated with the executed action and what it observed. One
:class:`~adacorl.sim.EpisodeRecord` per episode, whichever teammate and policy.

:func:`run` plays a whole episode in Rust; :class:`Loop` one step at a time (a person in a
browser, a game partner, an environment's agent): :meth:`Loop.plan` chooses the coming
robot action within the policy's time budget (it releases the GIL, so call it in a worker
thread while the person decides; an interleaved planner then searches while the step
executes), :meth:`Loop.step` executes it beside the teammate's action.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _core
from .._validate import flag, positive_int, seed_of
from ..errors import InvalidConfigError, InvalidModelError
from .policies import as_policy
from .records import EpisodeRecord
from .teammates import as_teammate

__all__ = ["Loop", "run", "StepOutcome"]


@dataclass(frozen=True)
class StepOutcome:
    """What one step did: ``executed`` (the robot's action as executed: its no-op under the
    safety stop), ``stopped``, ``human_action``, ``said`` (the intent the human named after
    the step, or None), ``reward``, ``terminal``, and ``message``: the robot's message said
    this step as ``(kind, name)``, or None."""

    executed: int
    stopped: bool
    human_action: int | None
    said: int | None
    reward: float
    terminal: bool
    message: tuple[str, str] | None


def g_table(g) -> np.ndarray | None:
    """``g`` as the ``uint32`` table Rust takes. Rust checks its shape and range against the
    task and the teammate; what a cast would hide (rank, float or negative entries,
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


def _world_model(model, teammate):
    """The Rust object of ``model`` and its horizon."""
    from ..task.model import Task

    if isinstance(model, Task):
        if teammate is None:
            raise InvalidModelError("teammate: a task is stepped with a teammate; give one")
        return model.core, model.horizon
    if isinstance(model, _core.RobotPomdp):
        task = getattr(model, "task", None)
        return model, (task.horizon if task is not None else None)
    if isinstance(model, _core.Pomdp):
        if teammate is not None:
            raise InvalidModelError(f"model: a teammate acts in a task: expected a RobotPomdp "
                                    f"or a Task, got {type(model).__name__}")
        return model, None
    raise InvalidModelError(f"model: expected a RobotPomdp, a Task or a Pomdp, got "
                            f"{type(model).__name__}")


def _messages(messages) -> dict[int, tuple[str, str]]:
    if messages is None:
        return {}
    if not isinstance(messages, dict):
        raise InvalidConfigError(f"messages: expected a dict action -> (kind, name), got "
                                 f"{type(messages).__name__}")
    return {int(a): (str(k), str(n)) for a, (k, n) in messages.items()}


class Loop:
    """One episode of ``policy`` with ``teammate`` in the world of ``model``, one step at a
    time (module docs).

    ``model`` is the robot POMDP of the task (or the bare :class:`~adacorl.task.Task` for a
    robot without a model, e.g. an :class:`ExternalPolicy`); with ``teammate=None`` it is a
    POMDP simulating itself (``belief``: ``"particle"`` with ``num_particles``, or
    ``"exact"``). ``max_steps`` defaults to the task's horizon; ``random_state`` seeds the
    world (initial state, the simulated human's choices, the task's outcomes; a planner has
    its own seed); ``g`` maps task states to the teammate's observable states (default
    ``s_H``); ``messages`` names the robot's message actions ``{action: (kind, name)}`` for
    :attr:`StepOutcome.message` (``CommModel.message_table()``).
    """

    def __init__(self, model, policy, teammate, *, max_steps: int | None = None,
                 safety_stop: bool = True, random_state=0, g=None, messages=None,
                 belief: str = "exact", num_particles: int | None = None):
        self.policy = as_policy(policy)
        self.teammate = None if teammate is None else as_teammate(teammate)
        core_model, horizon = _world_model(model, self.teammate)
        steps = max_steps if max_steps is not None else horizon
        if steps is None:
            raise InvalidConfigError("max_steps: the task has no horizon; give max_steps")
        steps = positive_int("max_steps", steps)
        if belief not in ("exact", "particle"):
            raise InvalidConfigError(f"belief: expected 'particle' or 'exact', got {belief!r}")
        n = None if num_particles is None else positive_int("num_particles", num_particles)
        self.model = model
        self.messages = _messages(messages)
        self._inner = _core.Loop(core_model, self.policy._core(),
                                 None if self.teammate is None else self.teammate._core(),
                                 steps, seed_of(random_state), flag("safety_stop", safety_stop),
                                 g_table(g), belief, n)

    @property
    def state(self):
        """``(s_H, s_R, s_E)`` of the task now (the state index of a model world)."""
        return self._inner.state

    @property
    def human_view(self) -> int | None:
        """The observable state the human acts on, ``s_A = g(s, a_R)`` with the pending
        robot action (the no-op before :meth:`plan`)."""
        return self._inner.human_view

    @property
    def latent(self) -> int | None:
        """The teammate's latent state now, when known (simulated humans): for evaluation
        only, a robot never sees it."""
        return self._inner.latent

    @property
    def t(self) -> int:
        return self._inner.t

    @property
    def done(self) -> bool:
        return self._inner.done

    @property
    def max_steps(self) -> int:
        return self._inner.max_steps

    @property
    def stop_engaged(self) -> bool:
        """Whether the safety stop holds the robot now."""
        return self._inner.stop_engaged

    @property
    def belief(self) -> np.ndarray | None:
        """The robot's exact belief over ``x_H`` now (None for particles or a bare task)."""
        return self._inner.belief

    @property
    def pending_action(self) -> int | None:
        """The robot action chosen for the coming step, or None before :meth:`plan`."""
        return self._inner.pending_action

    def plan(self) -> int:
        """Choose the robot's action for the coming step (module docs); returns it."""
        return self._inner.plan()

    def step(self, human_action: int | None = None, said: int | None = None,
             robot_action: int | None = None) -> StepOutcome:
        """Execute the coming step (planning it first if :meth:`plan` was not called).

        ``human_action`` (and optionally ``said``, the intent the person named) are
        required for an :class:`ExternalTeammate` and refused for any other;
        ``robot_action`` likewise for an :class:`ExternalPolicy`. A step after the episode
        ended is refused.
        """
        out = self._inner.step(human_action, said, robot_action)
        executed, stopped, ah, sd, reward, terminal, chosen = out
        return StepOutcome(int(executed), bool(stopped), ah, sd, float(reward),
                           bool(terminal), self.messages.get(int(chosen)))

    def record(self, meta: dict | None = None) -> EpisodeRecord:
        """The episode so far as an :class:`EpisodeRecord` (complete once :attr:`done`)."""
        return EpisodeRecord.from_loop(self._inner.record(), meta)


def run(model, policy, teammate, *, max_steps: int | None = None, safety_stop: bool = True,
        random_state=0, g=None, meta: dict | None = None, **kw: Any) -> EpisodeRecord:
    """A whole episode of :class:`Loop` (same arguments), in Rust without returning to
    Python between steps (a Python-free policy and teammate)."""
    lp = Loop(model, policy, teammate, max_steps=max_steps, safety_stop=safety_stop,
              random_state=random_state, g=g, **kw)
    lp._inner.finish()
    return lp.record(meta)
