"""A stand-in for the one closed loop's Python face (``adacorl.sim.Loop`` of the closed-loop
issue) until it lands: the same names and calls, over today's task stepping
(``FactoredTask.step``), exact belief and planner. Only the study uses it; it is deleted
when ``adacorl.sim`` has ``Loop`` / ``ExternalTeammate`` / ``DespotPolicy`` / ``RulesPolicy``.

One addition the study needs and the face does not name yet: :meth:`Loop.restore`, which
puts a fresh loop at the state after the steps a database committed (a server restarted
after a crash resumes the episode at the same step), and two keywords: ``initial`` (the
task state the episode starts in) and ``comm`` (the communication model naming messages).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Sequence

import numpy as np

from .. import _core
from .._validate import seed_of
from ..errors import InvalidDataError

__all__ = ["Loop", "ExternalTeammate", "DespotPolicy", "RulesPolicy", "StepOutcome"]


class ExternalTeammate:
    """The human's actions come from outside, one step at a time (a person in a browser)."""


@dataclass(frozen=True)
class DespotPolicy:
    """The R-DESPOT robot (silent or with messages: whatever its model holds)."""

    planner: object
    interleaved: bool = True


@dataclass(frozen=True)
class RulesPolicy:
    """Hand-crafted communication rules over a silent planner (thesis Sec. 6.11.1); with
    ``rules=None`` the silent robot in the world with messages (it neither speaks nor
    listens)."""

    rules: object
    planner: object
    comm: object  # the CommModel the rules speak in


@dataclass(frozen=True)
class StepOutcome:
    executed: int
    stopped: bool
    human_action: int
    said: int | None
    reward: float
    terminal: bool
    message: tuple[str, str] | None


def _step_u(seed: int, t: int) -> float:
    """The task's random number of step ``t``: a function of the seed and ``t`` only, so a
    restored loop steps exactly as the first one would have."""
    return float(np.random.default_rng([seed, t, 17]).random())


class Loop:
    """One episode, one step at a time (the closed loop's face, see module docs)."""

    def __init__(self, model, policy, teammate, *, max_steps=None, safety_stop=True,
                 random_state=0, g=None, initial, comm=None):
        if not isinstance(teammate, ExternalTeammate):
            raise InvalidDataError("teammate: this loop serves an ExternalTeammate only")
        self.model = model
        self.policy = policy
        self._task = model.factored_task
        self._seed = seed_of(random_state)
        self.max_steps = int(max_steps or self._task.horizon or 100)
        self._safety = bool(safety_stop)
        self._wait = self._task.robot_wait
        self._n_actions = self._task.num_actions
        self._comm = comm
        self.state = tuple(int(v) for v in initial)
        self.t = 0
        self.done = False
        self.pending_action: int | None = None
        self.last_decision_s = 0.0
        self.last_search_s = 0.0
        self.last_trials = 0
        self._last_msg = -10 ** 6
        self._informed: set = set()
        self._belief = self._fresh_belief(None)

    # ------------------------------------------------------------------ set-up
    def _planner_model(self):
        return self.policy.planner.model

    def _planner_observed(self) -> int:
        joint = self._task.join(*self.state)
        if isinstance(self.policy, RulesPolicy):
            return self.policy.comm.base_observed(joint)
        return joint

    def _fresh_belief(self, probs):
        m = self._planner_model()
        b = list(m.human.b_x) if probs is None else list(probs)
        return _core.ExactBelief(m, self._planner_observed(), b)

    # ------------------------------------------------------------------ the face
    @property
    def human_view(self) -> int:
        h, _, e = self.state
        return int(self.model.observed_human(h, e, self._wait))

    @property
    def stop_engaged(self) -> bool:
        h, r, _ = self.state
        return self._safety and bool(self._task.near(h, r))

    @property
    def belief(self) -> np.ndarray:
        return np.asarray(self._belief.probs)

    def plan(self) -> int:
        """Choose the robot's action for the coming step (the planner releases the GIL)."""
        if self.done:
            return -1
        t0 = time.perf_counter()
        action = int(self.policy.planner.plan(self._belief))
        if isinstance(self.policy, RulesPolicy) and self.policy.rules is not None:
            from ..comm.policies import _choose

            world = SimpleNamespace(state=self.state, stop_engaged=self.stop_engaged)
            msg = _choose(self.policy.rules, self.policy.comm, world, self._belief,
                          self._last_msg, self._informed, self.t)
            if msg is not None:
                action = self.policy.comm.message_action(msg)
        self.last_decision_s = time.perf_counter() - t0
        info = self.policy.planner.action_info()
        self.last_trials = 0 if info is None else int(info.trials)
        self.last_search_s = 0.0 if info is None else float(info.time_s)
        self.pending_action = action
        return action

    def _message(self, executed: int):
        cm = self._comm
        if cm is None or not cm.is_message(executed):
            return None
        name = cm.actions[executed]
        kind = next(m.kind for m in cm.spec.messages if m.name == name)
        return (kind, name)

    def step(self, human_action=None, said=None) -> StepOutcome:
        """Execute the pending robot action (the safety stop applied) beside the person's."""
        if self.done:
            raise InvalidDataError("human_action: the episode is over")
        if isinstance(human_action, bool) or not isinstance(human_action, (int, np.integer)) \
                or not 0 <= human_action < self._n_actions[0]:
            raise InvalidDataError(f"human_action: expected an action in 0..{self._n_actions[0]}"
                                   f", got {human_action!r}")
        K = self._planner_model().num_latent
        if said is not None and (isinstance(said, bool) or not isinstance(said, (int, np.integer))
                                 or not 0 <= said < K):
            raise InvalidDataError(f"said: expected an intent in 0..{K} or None, got {said!r}")
        if self.pending_action is None:
            self.plan()
        action = int(self.pending_action)
        stopped = self.stop_engaged
        executed = self._wait if stopped else action
        h, r, e = self.state
        h2, r2, e2, reward, terminal = self._task.step(h, r, e, int(human_action), executed,
                                                       _step_u(self._seed, self.t))
        out = StepOutcome(executed, stopped, int(human_action), said, float(reward),
                          bool(terminal), self._message(executed))
        self._advance((h2, r2, e2), out)
        return out

    def _advance(self, state, out: StepOutcome) -> None:
        self.state = (int(state[0]), int(state[1]), int(state[2]))
        self._update_belief(out.executed, out.said)
        if out.message is not None:
            self._last_msg = self.t
            if out.message[0] == "inform":
                self._informed.add(out.message[1])
        self.t += 1
        self.pending_action = None
        self.done = out.terminal or self.t >= self.max_steps

    def _update_belief(self, executed: int, said) -> None:
        m = self._planner_model()
        K = m.num_latent
        try:
            if isinstance(self.policy, RulesPolicy):
                cm = self.policy.comm
                base_exec = self._wait if cm.is_message(executed) else executed
                self._belief.update(base_exec, self._planner_observed())
                if said is not None and self.policy.rules is not None:  # Bayes' rule with the response model (Sec. 6.8)
                    resp = cm.spec.responses
                    like = np.full(K, resp.p_r * (1 - resp.p_t) / max(K - 1, 1))
                    like[said] = resp.p_r * resp.p_t
                    post = self.belief * like
                    if post.sum() > 0:
                        self._belief = self._fresh_belief(post / post.sum())
            else:
                joint = self._task.join(*self.state)
                obs = m.observation(joint, said if m.hears else None)
                self._belief.update(executed, int(obs))
        except InvalidDataError:  # impossible under the robot's model: start afresh
            self._belief = self._fresh_belief([1.0 / K] * K)

    def restore(self, steps: Sequence[dict]) -> None:
        """Put this fresh loop at the state after ``steps`` (dicts with ``executed``,
        ``said``, ``reward``, ``terminal``, ``human_action``, ``stopped``, ``next``: the
        state after the step), as committed by the study's database."""
        if self.t != 0:
            raise InvalidDataError("steps: restore needs a fresh loop")
        for s in steps:
            out = StepOutcome(int(s["executed"]), bool(s["stopped"]), int(s["human_action"]),
                              s["said"], float(s["reward"]), bool(s["terminal"]),
                              self._message(int(s["executed"])))
            self._advance(tuple(s["next"]), out)
