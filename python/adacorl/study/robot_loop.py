"""A condition's robot with a person in the one closed loop (:class:`adacorl.sim.Loop`).

The world -- the task, the safety stop, the person's moves pushed from outside
(:class:`~adacorl.sim.ExternalTeammate`), the robot's messages -- is the loop's. The robot's
decision is given to each step (:class:`~adacorl.sim.ExternalPolicy`) and made here, in the
study's worker thread, by the same parts the loop's own policies use: the R-DESPOT planner
(it releases the GIL) on its exact belief, and for the hand-crafted robot the rules' tables
(:class:`~adacorl.sim.CommRules`, in Rust). Why not the loop's ``DespotPolicy`` /
``RulesPolicy``: a study must resume an episode after a crash at the step its database
committed, and a loop cannot be put at a state; with the robot's actions given from outside
the world replays the committed steps exactly (same seed, same actions), see
:meth:`StudyLoop.restore`.

Beliefs (thesis Sec. 5.4, 6.8): the POMDP-based robot's over its joint model, observing the
task state and what the person said; the silent and hand-crafted robots' over the silent
model, observing the base task state (the hand-crafted one also hears answers, by Bayes'
rule with the response model; the silent one does not).
"""

from __future__ import annotations

import time
from typing import Sequence

import numpy as np

from .. import _core
from ..errors import InternalError, InvalidDataError

__all__ = ["StudyLoop"]


class StudyLoop:
    """One episode of ``robot`` (a :class:`~adacorl.study.robots.Robot`) with a person."""

    def __init__(self, robot, planner, *, seed: int, max_steps: int):
        from ..sim import ExternalPolicy, ExternalTeammate, Loop

        self.robot, self.planner = robot, planner
        cm = robot.comm
        self._cm = cm
        self.world = Loop(robot.world_model, ExternalPolicy(), ExternalTeammate(),
                          max_steps=max_steps, random_state=seed,
                          messages=None if cm is None else cm.message_table())
        self._task = robot.world_task.core
        self._wait = self._task.robot_wait
        self._joint_model = robot.plan_model is robot.world_model
        self._kinds = {} if cm is None else {a: k for a, (k, _n) in
                                             cm.message_table().items()}
        self.pending_action: int | None = None
        self.last_robot_action: int | None = None  # what the last step was given
        self.last_decision_s = self.last_search_s = 0.0
        self.last_trials = 0
        self._last_message: int | None = None
        self._informed: list[int] = []
        self._belief = self._fresh(None)

    # ------------------------------------------------------------------ the world's face
    @property
    def state(self) -> tuple[int, int, int]:
        return tuple(int(v) for v in self.world.state)

    @property
    def t(self) -> int:
        return self.world.t

    @property
    def done(self) -> bool:
        return self.world.done

    @property
    def stop_engaged(self) -> bool:
        return self.world.stop_engaged

    @property
    def belief(self) -> np.ndarray:
        return np.asarray(self._belief.probs)

    # ------------------------------------------------------------------ the robot
    def _observed(self) -> int:
        joint = self._task.join(*self.state)
        return joint if self._joint_model else self._cm.base_observed(joint)

    def _fresh(self, probs):
        m = self.planner.model
        return _core.ExactBelief(m, self._observed(),
                                 list(m.human.b_x) if probs is None else list(probs))

    def plan(self) -> int:
        """Choose the robot's action for the coming step (releases the GIL while searching)."""
        if self.done:
            return -1
        t0 = time.perf_counter()
        action = int(self.planner.plan(self._belief))
        if self.robot.rules is not None:
            msg = self.robot.rules.choose(self.state, self.belief, self.t, self._last_message,
                                          self._informed, self.stop_engaged)
            if msg is not None:
                action = int(msg)
        self.last_decision_s = time.perf_counter() - t0
        info = self.planner.action_info()
        self.last_trials = 0 if info is None else int(info.trials)
        self.last_search_s = 0.0 if info is None else float(info.time_s)
        self.pending_action = action
        return action

    def step(self, human_action: int, said=None):
        """Execute the pending robot action (planned now if :meth:`plan` was not called)
        beside the person's move; returns the loop's :class:`~adacorl.sim.StepOutcome`."""
        if self.done:
            raise InvalidDataError("human_action: the episode is over")
        if self.pending_action is None:
            self.plan()
        self.last_robot_action = int(self.pending_action)
        out = self.world.step(human_action=human_action, said=said,
                              robot_action=self.last_robot_action)
        self._after(out)
        return out

    def _after(self, out) -> None:
        t = self.world.t - 1
        if out.executed in self._kinds:
            self._last_message = t
            if self._kinds[out.executed] == "inform":
                self._informed.append(int(out.executed))
        self._update_belief(int(out.executed), out.said)
        self.pending_action = None

    def _update_belief(self, executed: int, said) -> None:
        m = self.planner.model
        K = m.num_latent
        try:
            if self._joint_model:
                obs = m.observation(self._task.join(*self.state), said if m.hears else None)
                self._belief.update(executed, int(obs))
                return
            base = self._wait if executed in self._kinds else executed
            self._belief.update(base, self._observed())
            if said is not None and self.robot.rules is not None:
                resp = self._cm.spec.responses  # Bayes' rule with the response model
                like = np.full(K, resp.p_r * (1 - resp.p_t) / max(K - 1, 1))
                like[said] = resp.p_r * resp.p_t
                post = self.belief * like
                if post.sum() > 0:
                    self._belief = self._fresh(post / post.sum())
        except InvalidDataError:  # impossible under the robot's model: start afresh
            self._belief = self._fresh([1.0 / K] * K)

    def restore(self, steps: Sequence[dict]) -> None:
        """Replay the committed ``steps`` (dicts with ``human_action``, ``said``,
        ``planned``: the robot action chosen, ``next``: the state after) on this fresh
        loop: the world draws the same numbers, so it must land on each committed state."""
        if self.t != 0:
            raise InvalidDataError("steps: restore needs a fresh loop")
        for s in steps:
            out = self.world.step(human_action=int(s["human_action"]), said=s["said"],
                                  robot_action=int(s["planned"]))
            if self.state != tuple(s["next"]):
                raise InternalError(f"the replayed world left the committed episode at step "
                                    f"{self.t - 1}: {self.state} != {tuple(s['next'])}")
            self._after(out)
