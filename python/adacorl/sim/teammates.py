"""The human side of the closed loop (a Python protocol mirrored by the Rust ``Teammate``
trait, ``crates/core/src/sim/teammate.rs``).

* :class:`SimulatedHuman` -- a simulated human (:class:`~adacorl.sim.SimHuman`: an AMM or
  the non-Markovian ground truth of thesis Sec. 5.6.3) choosing its own actions.
* :class:`Participant` -- a simulated study participant: the intent-driven human with
  communication responses (compliance with commands and informs, answers, truthfulness;
  thesis Sec. 6.7-6.8).
* :class:`ReplayedTrace` -- a recorded trace replayed step by step.
* :class:`ExternalTeammate` -- a person: each step's action (and what they answered) is
  pushed from outside with ``Loop.step(human_action=..., said=...)``.

Every teammate has ``kind`` and ``_core()`` (the Rust teammate the loop runs); a new kind
of teammate is a Rust ``Teammate`` plus one class here (docs/architecture.md, "A new
teammate").
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from .. import _core
from ..errors import InvalidDataError, InvalidModelError
from .humans import IntentHuman, SimHuman

__all__ = ["Teammate", "SimulatedHuman", "Participant", "ReplayedTrace", "ExternalTeammate",
           "as_teammate"]


@runtime_checkable
class Teammate(Protocol):
    """What the loop needs of a teammate."""

    kind: str

    def _core(self) -> _core.Teammate: ...


class SimulatedHuman:
    """``human`` (a :class:`SimHuman`) in the loop; each episode starts a fresh copy."""

    kind = "simulated"

    def __init__(self, human: SimHuman):
        if not isinstance(human, _core.SimHuman):
            raise InvalidModelError(f"human: expected a SimHuman, got {type(human).__name__}")
        self.human = human

    def _core(self) -> _core.Teammate:
        return _core.simulated_teammate(self.human)

    def __repr__(self) -> str:
        return f"SimulatedHuman({self.human.kind})"


class Participant(SimulatedHuman):
    """A simulated study participant: :func:`~adacorl.sim.IntentHuman` with its response to
    each message context (``effects``) and how it talks (``talk = (p_r, p_t, p_a)``: answers
    a question, tells unasked, truthfully). The other arguments are IntentHuman's."""

    kind = "participant"

    def __init__(self, *, pi, b_x, landmark, duration, next, effects, talk, counts=None):
        if talk is None:
            raise InvalidModelError("talk: a participant answers; give (p_r, p_t, p_a)")
        super().__init__(IntentHuman(pi=pi, b_x=b_x, landmark=landmark, duration=duration,
                                     next=next, counts=counts, effects=effects, talk=talk))

    def __repr__(self) -> str:
        return "Participant()"


def _index_array(name: str, values, *, missing_ok: bool) -> list[int]:
    arr = np.asarray(values)
    if arr.ndim != 1 or (arr.size and not np.issubdtype(arr.dtype, np.integer)):
        raise InvalidDataError(f"{name}: expected a 1-d array of integers, got {values!r}")
    low = -1 if missing_ok else 0
    if arr.size and arr.min() < low:
        i = int(np.argmax(arr < low))
        raise InvalidDataError(f"{name}: entry {i} is {int(arr[i])}, expected >= {low}")
    return [int(v) for v in arr]


class ReplayedTrace:
    """A recorded trace: step ``t`` replays ``actions[t]`` and then says ``said[t]`` (-1 for
    nothing); ``latent`` (-1 unknown) is recorded as the teammate's latent state.

    With the robot and seed of the recording, the replay reproduces the recorded states
    exactly when the task's outcomes do not depend on the human's own random draws (the
    task's factors draw from the world's generator after the human acted); see
    :meth:`from_record`.
    """

    kind = "replayed"

    def __init__(self, actions, said=None, latent=None):
        self.actions = _index_array("actions", actions, missing_ok=False)
        if not self.actions:
            raise InvalidDataError("actions: the trace holds no steps")
        self.said = None if said is None else _index_array("said", said, missing_ok=True)
        self.latent = None if latent is None else _index_array("latent", latent,
                                                               missing_ok=True)
        n = len(self.actions)
        if self.said is not None and len(self.said) != n:
            raise InvalidDataError(f"said: has {len(self.said)} entries, the trace {n} actions")
        if self.latent is not None and len(self.latent) not in (n, n + 1):
            raise InvalidDataError(f"latent: has {len(self.latent)} entries, the trace {n} "
                                   "actions")

    @classmethod
    def from_record(cls, record) -> "ReplayedTrace":
        """The human side of an :class:`~adacorl.sim.EpisodeRecord`."""
        return cls(record.human_action, record.said, record.latent)

    def __len__(self) -> int:
        return len(self.actions)

    def _core(self) -> _core.Teammate:
        return _core.replayed_trace(self.actions, self.said, self.latent)

    def __repr__(self) -> str:
        return f"ReplayedTrace({len(self.actions)} steps)"


class ExternalTeammate:
    """A teammate whose actions arrive from outside one step at a time: give each step's
    ``human_action`` (and ``said``, the intent the person named, if any) to
    :meth:`Loop.step <adacorl.sim.Loop.step>`."""

    kind = "external"

    def _core(self) -> _core.Teammate:
        return _core.external_teammate()

    def __repr__(self) -> str:
        return "ExternalTeammate()"


def as_teammate(teammate, where: str = "teammate"):
    """A teammate object; a bare :class:`SimHuman` is a :class:`SimulatedHuman`."""
    if isinstance(teammate, _core.SimHuman):
        return SimulatedHuman(teammate)
    if not isinstance(teammate, Teammate):
        raise InvalidModelError(f"{where}: expected a teammate (SimulatedHuman, Participant, "
                                "ReplayedTrace, ExternalTeammate) or a SimHuman, got "
                                f"{type(teammate).__name__}")
    return teammate
