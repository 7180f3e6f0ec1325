"""The robot side of the closed loop (the Rust ``Policy`` trait,
``crates/core/src/sim/policy.rs``).

* :class:`DespotPolicy` -- R-DESPOT (thesis Sec. 5.5), interleaved with execution or not.
  On the loop's model it plans on the loop's exact belief, silent or with messages when the
  model has them (the communication POMDP of Ch. 6). A planner built for the *silent* POMDP
  of a communication task plans on its own belief of that model (the silent robot of Sec.
  6.11.1); ``listen=True`` lets what the human says enter that belief by Bayes' rule.
* :class:`RulesPolicy` -- the hand-crafted communication rules (:class:`CommRules`) choosing
  messages on top of a silent planner, which listens.
* :class:`ScriptedPolicy` -- a fixed sequence of robot actions.
* :class:`ExternalPolicy` -- the robot's action given to each step (an environment's agent).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from .. import _core
from .._validate import flag, positive_int
from ..errors import InvalidConfigError
from ..planning.despot import Planner

__all__ = ["DespotPolicy", "RulesPolicy", "ScriptedPolicy", "ExternalPolicy", "CommRules"]


def _planner(planner) -> Planner:
    if not isinstance(planner, Planner):
        raise InvalidConfigError(f"planner: expected a Planner, got {type(planner).__name__}")
    return planner


class DespotPolicy:
    """R-DESPOT in the loop (module docs)."""

    kind = "despot"

    def __init__(self, planner: Planner, interleaved: bool = True, *, listen: bool = False):
        self.planner = _planner(planner)
        self.interleaved = flag("interleaved", interleaved)
        self.listen = flag("listen", listen)

    def _core(self) -> _core.Policy:
        return _core.despot_policy(self.planner._inner, self.planner.model, self.interleaved,
                                   self.listen, None)


@dataclass(frozen=True)
class CommRules:
    """The hand-crafted rules' tables (``crates/core/src/sim/rules.rs``; built from a
    domain's description by :meth:`adacorl.comm.policies.HandCraftedRules.tables`).

    ``threshold``: ask when no intent's belief reaches it; ``gap``: silent within ``gap``
    steps of the last message; ``env_stride``: the world's progress state is the base
    task's times ``env_stride`` plus the message state; ``near_cup[r]``: the cup the arm at
    ``r`` is about to pour (-1: none); ``unfilled[e]``: the unfilled cups at base progress
    ``e``; ``commands``: ``(action, where (S_H,) bools, cups its station blocks)``;
    ``informs``: ``(action, cup)``; ``asks``: ask actions; ``blocks[x]``: the cups intent
    ``x``'s station blocks; ``next_of[x]``: the intents that can follow ``x``. Messages are
    listed by kind, so none is recognised by its name.
    """

    threshold: float
    gap: int
    env_stride: int
    near_cup: tuple
    unfilled: tuple
    commands: tuple
    informs: tuple
    asks: tuple
    blocks: tuple
    next_of: tuple

    def _core(self) -> _core.CommRules:
        return _core.CommRules(float(self.threshold), int(self.gap), int(self.env_stride),
                               [int(c) for c in self.near_cup],
                               [[int(c) for c in u] for u in self.unfilled],
                               [(int(a), [bool(w) for w in where], [int(c) for c in cups])
                                for a, where, cups in self.commands],
                               [(int(a), int(c)) for a, c in self.informs],
                               [int(a) for a in self.asks],
                               [[int(c) for c in b] for b in self.blocks],
                               [[int(y) for y in n] for n in self.next_of])

    def choose(self, state, probs, t: int, last_message: int | None = None,
               informed=(), stopped: bool = False):
        """The message action the rules say at ``state = (s_H, s_R, s_E)`` with belief
        ``probs``, step ``t``, the last message's step and the informs already said."""
        return self._core().choose(tuple(int(v) for v in state), [float(p) for p in probs],
                                   int(t), last_message, [int(a) for a in informed],
                                   bool(stopped))


class RulesPolicy:
    """The hand-crafted communication rules ``rules`` (:class:`CommRules`) on ``planner``,
    an R-DESPOT planner of the silent POMDP (it listens to what the human says)."""

    kind = "rules"

    def __init__(self, rules: CommRules, planner: Planner, *, interleaved: bool = True):
        if not isinstance(rules, CommRules):
            raise InvalidConfigError(f"rules: expected CommRules, got {type(rules).__name__}")
        self.rules = rules
        self.planner = _planner(planner)
        self.interleaved = flag("interleaved", interleaved)

    def _core(self) -> _core.Policy:
        return _core.despot_policy(self.planner._inner, self.planner.model, self.interleaved,
                                   True, self.rules._core())


class ScriptedPolicy:
    """The robot does ``actions[t]`` at step ``t``, then ``then`` (an error when None)."""

    kind = "scripted"

    def __init__(self, actions: Sequence[int], then: int | None = None):
        self.actions = [positive_int(f"actions[{i}]", a, minimum=0)
                        for i, a in enumerate(actions)]
        self.then = None if then is None else positive_int("then", then, minimum=0)

    def _core(self) -> _core.Policy:
        return _core.scripted_policy(self.actions, self.then)


class ExternalPolicy:
    """The robot's action comes from outside: give ``robot_action`` to each
    :meth:`Loop.step <adacorl.sim.Loop.step>` (Gymnasium / PettingZoo agents)."""

    kind = "external"

    def _core(self) -> _core.Policy:
        return _core.external_policy()


def as_policy(policy, where: str = "policy"):
    if isinstance(policy, Planner):
        return DespotPolicy(policy)
    if not hasattr(policy, "_core") or not hasattr(policy, "kind"):
        raise InvalidConfigError(f"{where}: expected a policy (DespotPolicy, RulesPolicy, "
                                 f"ScriptedPolicy, ExternalPolicy), got {type(policy).__name__}")
    return policy
