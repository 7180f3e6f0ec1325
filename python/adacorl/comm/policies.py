"""The robot's communication in closed loop (thesis Sec. 6.11.1): three ways to decide.

* ``"pomdp"`` -- the framework: actions and messages planned jointly on the communication
  POMDP (R-DESPOT, interleaved), the belief over ``x_H`` updated with what the human says.
* ``"silent"`` -- no communication: the robot POMDP without ``A_RC``.
* ``"hand-crafted"`` -- the silent POMDP for the robot's actions plus rules for messages:
  ask when no intent's belief exceeds a threshold; inform when confident of the next subgoal
  (the arm close to an unfilled cup's pose); command when the robot foresees interference
  (the human's likely next station would block its next cup) and the human is at the pantry;
  silent within ``h_RC`` of its last message. The answer to a question enters its belief
  by Bayes' rule with the response model. The rules run in Rust as data
  (:class:`adacorl.sim.RulesPolicy`; :meth:`HandCraftedRules.tables` builds them).

All three run in the one closed loop (:func:`adacorl.sim.run`) of the communication task
against the same simulated human, so the only difference is how the robot decides.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .._validate import positive_int, seed_of
from ..errors import InvalidConfigError
from ..sim import CommRules, DespotPolicy, RulesPolicy, run
from .compile import CommModel

__all__ = ["HandCraftedRules", "CommEpisode", "run_comm_episode", "CONDITIONS"]

CONDITIONS = ("silent", "hand-crafted", "pomdp")


@dataclass(frozen=True)
class HandCraftedRules:
    """The hand-crafted communication policy's rules (module docs), for a kitchen-like task.

    ``inform_at[message]``: the subgoal (cup) it announces; ``commands[message] = (human
    states where it can be followed, the cups its target station blocks, the target)``;
    ``blocks[intent]``: the cups that intent's station blocks; ``next_of[intent]``: the
    intents that can follow it; ``unfilled(e)``: the unfilled cups of base progress ``e``;
    ``near_cup(r)``: the cup the arm at robot state ``r`` is about to pour, or None.
    """

    threshold: float
    inform_at: dict
    commands: dict
    blocks: dict
    next_of: dict
    unfilled: Callable[[int], list]
    near_cup: Callable[[int], Any]

    def tables(self, cm: CommModel) -> CommRules:
        """These rules as the tables the loop's :class:`~adacorl.sim.RulesPolicy` runs on
        ``cm``'s world: messages become robot actions, each checked to be of the kind it is
        listed under (commands, informs, asks: by kind, never by name)."""
        base_h, base_r, base_e = cm.base.sizes
        K = cm.human.n_latent
        commands = [(a, [h in where for h in range(base_h)], list(blocks))
                    for a, (where, blocks, _t) in zip(
                        _messages_of(cm, self.commands, "command", "commands"),
                        self.commands.values())]
        informs = list(zip(_messages_of(cm, self.inform_at, "inform", "inform_at"),
                           self.inform_at.values()))
        asks = [cm.message_action(m.name) for m in cm.spec.messages if m.kind == "ask"]
        near = [-1 if (c := self.near_cup(r)) is None else int(c) for r in range(base_r)]
        return CommRules(float(self.threshold), cm.spec.cost.h, cm.n_comm, tuple(near),
                         tuple(tuple(self.unfilled(e)) for e in range(base_e)),
                         tuple(commands), tuple(informs), tuple(asks),
                         tuple(tuple(self.blocks.get(x, ())) for x in range(K)),
                         tuple(tuple(self.next_of.get(x, ())) for x in range(K)))


@dataclass(frozen=True, eq=False)
class CommEpisode:
    """One episode: ``reward`` (task reward plus communication cost), ``steps``, ``done``,
    ``messages`` (robot messages said), ``answers`` (things the human said), and per step
    ``actions`` (the robot's executed action names) and ``said`` (-1 or an intent);
    ``record``: the loop's :class:`~adacorl.sim.EpisodeRecord`."""

    condition: str
    reward: float
    steps: int
    done: bool
    messages: int
    answers: int
    actions: list = field(default_factory=list)
    said: list = field(default_factory=list)
    safety_stops: int = 0
    record: Any = None


def _messages_of(cm: CommModel, names, kind: str, where: str) -> list[int]:
    """The robot actions of the messages ``names``, each checked to be of ``kind``."""
    kinds = {m.name: m.kind for m in cm.spec.messages}
    out = []
    for name in names:
        if kinds.get(name) != kind:
            raise InvalidConfigError(f"rules.{where}: {name!r} is not a message of kind {kind!r} in the "
                                     f"communication model (its messages: {sorted(kinds)})")
        out.append(cm.message_action(name))
    return out


def run_comm_episode(condition: str, cm: CommModel, *, planner, silent=None, human,
                     random_state=0, max_steps: int | None = None,
                     rules: HandCraftedRules | None = None) -> CommEpisode:
    """One episode of ``condition`` (:data:`CONDITIONS`). ``planner`` plans on the joint
    POMDP (``"pomdp"``) or on ``silent`` (the others)."""
    if condition not in CONDITIONS:
        raise InvalidConfigError(f"condition: expected one of {CONDITIONS}, got {condition!r}")
    steps = positive_int("max_steps", max_steps if max_steps is not None else
                         (cm.task.horizon or 0))
    seed = seed_of(random_state)
    if condition == "pomdp":
        policy = DespotPolicy(planner)
    else:
        if silent is None:
            raise InvalidConfigError(f"silent: the {condition!r} robot plans on the silent "
                                     "POMDP")
        if planner.model is not silent:
            raise InvalidConfigError(f"planner: the {condition!r} robot's planner plans on "
                                     "the silent POMDP given as silent")
        if condition == "silent":
            policy = DespotPolicy(planner)
        elif rules is None:
            raise InvalidConfigError("rules: the hand-crafted robot needs its rules")
        else:
            policy = RulesPolicy(rules.tables(cm), planner)
    rec = run(cm.pomdp, policy, human, max_steps=steps, random_state=seed, g=cm.g,
              messages=cm.message_table(), meta={"condition": condition})
    executed = [int(a) for a in rec.robot_executed]
    return CommEpisode(condition, float(rec.total_reward), rec.steps, bool(rec.done),
                       sum(cm.is_message(a) for a in executed), int(np.sum(rec.said >= 0)),
                       [cm.actions[a] for a in executed], [int(x) for x in rec.said],
                       rec.safety_stops, rec)
