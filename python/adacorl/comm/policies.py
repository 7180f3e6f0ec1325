"""The robot's communication in closed loop (thesis Sec. 6.11.1): three ways to decide.

* ``"pomdp"`` -- the framework: actions and messages planned jointly on the communication
  POMDP (R-DESPOT, interleaved), the belief over ``x_H`` updated with what the human says.
* ``"silent"`` -- no communication: the robot POMDP without ``A_RC``.
* ``"hand-crafted"`` -- the silent POMDP for the robot's actions plus rules for messages:
  ask when no intent's belief exceeds a threshold; inform when confident of the next subgoal
  (the arm close to an unfilled cup's pose); command when the robot foresees interference
  (the human's likely next station would block its next cup) and the human is at the pantry;
  silent within ``h_RC`` of its last message. The answer to a question enters its belief
  by Bayes' rule with the response model.

All three run in the same world (:class:`adacorl.sim.World` of the communication task)
against the same simulated human, so the only difference is how the robot decides.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .. import _core
from .._validate import positive_int, seed_of
from ..errors import InvalidConfigError, InvalidDataError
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


@dataclass(frozen=True, eq=False)
class CommEpisode:
    """One episode: ``reward`` (task reward plus communication cost), ``steps``, ``done``,
    ``messages`` (robot messages said), ``answers`` (things the human said), and per step
    ``actions`` (the robot's executed action names) and ``said`` (-1 or an intent)."""

    condition: str
    reward: float
    steps: int
    done: bool
    messages: int
    answers: int
    actions: list = field(default_factory=list)
    said: list = field(default_factory=list)
    safety_stops: int = 0


def _silent_action_loop(cm: CommModel, silent, planner, human, seed, max_steps, rules,
                        interleaved=True) -> CommEpisode:
    """The silent and hand-crafted robots: the silent POMDP decides the arm, ``rules`` (or
    none) the messages."""
    world = _core.World(cm.task.core, human, seed, True, _asks(cm), cm.g)
    K = cm.human.n_latent
    belief = _core.ExactBelief(silent, cm.base_observed(world.observed), list(silent.human.b_x))
    wait = cm.task.robot_wait
    h_rc = cm.spec.cost.h
    last_msg, informed = -10 ** 6, set()
    total, steps, msgs, answers, stops = 0.0, 0, 0, 0, 0
    acts, said_log = [], []
    action = planner.plan(belief)
    done = False
    resp = cm.spec.responses
    for t in range(max_steps):
        msg = _choose(rules, cm, world, belief, last_msg, informed, t) if rules else None
        chosen = action if msg is None else cm.message_action(msg)
        executed_base = wait if (msg is not None or world.stop_engaged) else action
        if interleaved and t + 1 < max_steps:
            planner.plan_during(belief, executed_base)
        executed, stopped, _ah, said, reward, terminal = world.step(chosen)
        stops += int(stopped)
        if cm.is_message(executed):
            msgs += 1
            last_msg = t
            if msg and msg.startswith("inform"):
                informed.add(msg)
        total += reward
        steps += 1
        acts.append(cm.actions[executed])
        said_log.append(-1 if said is None else int(said))
        obs = cm.base_observed(world.observed)
        base_exec = executed if not cm.is_message(executed) else wait
        try:
            belief.update(base_exec, obs)
        except InvalidDataError:  # impossible under the robot's model: start afresh
            belief = _core.ExactBelief(silent, obs, [1.0 / K] * K)
        if said is not None:
            answers += 1
            if rules:  # the hand-crafted robot listens; the silent one has no ears
                asked = cm.is_message(executed) and cm.actions[executed] in _ask_names(cm)
                speak = resp.p_r if asked else resp.p_a
                like = np.full(K, speak * (1 - resp.p_t) / max(K - 1, 1))
                like[said] = speak * resp.p_t
                post = np.asarray(belief.probs) * like
                if post.sum() > 0:
                    belief = _core.ExactBelief(silent, obs, list(post / post.sum()))
        if terminal:
            done = True
            break
        if t + 1 == max_steps:
            break
        action = planner.action_after(obs, belief) if interleaved else planner.plan(belief)
    return CommEpisode("hand-crafted" if rules else "silent", total, steps, done, msgs,
                       answers, acts, said_log, stops)


def _asks(cm: CommModel) -> list[bool]:
    names = _ask_names(cm)
    return [a in names for a in cm.actions]


def _ask_names(cm: CommModel) -> set[str]:
    return {m.name for m in cm.spec.messages if m.kind == "ask"}


def _choose(rules: HandCraftedRules, cm: CommModel, world, belief, last_msg, informed, t):
    """The hand-crafted rules' message now, or None."""
    if t - last_msg < cm.spec.cost.h or world.stop_engaged:
        return None
    h, r, e = world.state
    base_e = e // cm.n_comm
    probs = np.asarray(belief.probs)
    likely = int(np.argmax(probs))
    cup = rules.near_cup(r)
    unfilled = rules.unfilled(base_e)
    # Command: the human at the pantry is about to pick a station that blocks our next cup.
    nearest = cup if cup is not None else (unfilled[0] if unfilled else None)
    for name, (where, target_blocks, target) in rules.commands.items():
        if h in where and nearest is not None:
            likely_next = [y for y in rules.next_of.get(likely, ())]
            if any(nearest in rules.blocks.get(y, ()) for y in likely_next) and \
                    nearest not in target_blocks:
                return name
    # Inform: confident of the next subgoal (the arm is at the cup).
    if cup is not None and cup in unfilled:
        for name, c in rules.inform_at.items():
            if c == cup and name not in informed:
                return name
    # Ask: no intent's belief above the threshold.
    if probs.max() < rules.threshold:
        for m in cm.spec.messages:
            if m.kind == "ask":
                return m.name
    return None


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
        d = _core.run_world(cm.pomdp, planner._inner, human, steps, True, True, seed, cm.g)
        executed = d["robot_executed"]
        return CommEpisode("pomdp", float(d["total_reward"]), int(executed.shape[0]),
                           bool(d["done"]), int(sum(cm.is_message(int(a)) for a in executed)),
                           int(np.sum(d["said"] >= 0)), [cm.actions[int(a)] for a in executed],
                           [int(x) for x in d["said"]], int(np.sum(d["safety_stop"])))
    if silent is None:
        raise InvalidConfigError(f"silent: the {condition!r} robot plans on the silent POMDP")
    if condition == "hand-crafted" and rules is None:
        raise InvalidConfigError("rules: the hand-crafted robot needs its rules")
    return _silent_action_loop(cm, silent, planner, human, seed, steps,
                               rules if condition == "hand-crafted" else None)
