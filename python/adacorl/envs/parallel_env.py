"""A PettingZoo parallel environment of a collaborative task: both teammates are agents.

Agents ``"human"`` and ``"robot"`` each observe the task state ``(s_H, s_R, s_E)``
(``MultiDiscrete``) and choose their own action; the joint step is the task's factored
transition (thesis Eq. 3.1), stepped by the closed loop :class:`adacorl.sim.Loop` with both
actions given from outside, with the world's safety stop (the robot's action is replaced
by its no-op while it is within the human's safety radius, ``infos["robot"]
["safety_stop"]``). The team shares the task's reward. All agents leave together when the
task is done or after ``max_steps``.
"""

from __future__ import annotations

import functools

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from .._validate import positive_int
from ..errors import InvalidConfigError, InvalidModelError
from ..sim import ExternalPolicy, ExternalTeammate, Loop
from ..task import Task

__all__ = ["TeamEnv"]

AGENTS = ("human", "robot")


class TeamEnv(ParallelEnv):
    """Both agents of ``task`` (module docs); ``max_steps`` defaults to its horizon."""

    metadata = {"name": "adacorl_team_v0", "render_modes": ["ansi"]}

    def __init__(self, task: Task, *, max_steps: int | None = None, safety_stop: bool = True,
                 render_mode: str | None = None):
        if not isinstance(task, Task):
            raise InvalidModelError(f"task: expected an adacorl.task.Task, got "
                                    f"{type(task).__name__}")
        steps = max_steps if max_steps is not None else task.horizon
        if steps is None:
            raise InvalidConfigError("max_steps: the task has no horizon; give max_steps")
        self.max_steps = positive_int("max_steps", steps)
        if safety_stop and task.robot_wait is None:
            raise InvalidModelError("task: a safety stop needs the robot's no-op (robot_wait)")
        if render_mode not in (None, "ansi"):
            raise InvalidConfigError(f"render_mode: expected None or 'ansi', got {render_mode!r}")
        self.task, self.safety_stop, self.render_mode = task, bool(safety_stop), render_mode
        self.possible_agents = list(AGENTS)
        self.agents: list[str] = []
        self._sizes = np.array(task.sizes, dtype=np.int64)
        self._rng = np.random.default_rng()
        self._state = None
        self._loop = None
        self._t = 0

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str):
        self._agent(agent)
        return spaces.MultiDiscrete(self._sizes)

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str):
        return spaces.Discrete(self.task.n_actions[AGENTS.index(self._agent(agent))])

    def _agent(self, agent: str) -> str:
        if agent not in AGENTS:
            raise InvalidConfigError(f"agent: expected one of {AGENTS}, got {agent!r}")
        return agent

    def _obs(self) -> dict:
        s = np.array(self._state, dtype=np.int64)
        return {a: s.copy() for a in self.agents}

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        # Both agents' actions come from outside the loop.
        self._loop = Loop(self.task, ExternalPolicy(), ExternalTeammate(),
                          max_steps=self.max_steps, safety_stop=self.safety_stop,
                          random_state=int(self._rng.integers(0, 2**63)))
        self._state = self._loop.state
        self._t = 0
        self.agents = list(AGENTS)
        return self._obs(), {a: {} for a in self.agents}

    def step(self, actions: dict):
        if not self.agents:
            raise InvalidConfigError("actions: the episode is over; call reset()")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise InvalidConfigError(f"actions: no action for {missing}")
        acts = {}
        for a in self.agents:
            v = actions[a]
            if isinstance(v, (bool, np.bool_)) or not self.action_space(a).contains(v):
                raise InvalidConfigError(f"actions[{a!r}]: expected an int in "
                                         f"[0, {self.action_space(a).n}), got {v!r}")
            acts[a] = int(v)
        out = self._loop.step(human_action=acts["human"], robot_action=acts["robot"])
        stopped, ar, reward, terminal = out.stopped, out.executed, out.reward, out.terminal
        self._state = self._loop.state
        self._t += 1
        truncated = not terminal and self._t >= self.max_steps
        obs = self._obs()
        rewards = {a: float(reward) for a in self.agents}
        terms = {a: bool(terminal) for a in self.agents}
        truncs = {a: bool(truncated) for a in self.agents}
        infos = {"human": {}, "robot": {"safety_stop": bool(stopped), "executed": int(ar)}}
        if terminal or truncated:
            self.agents = []
        return obs, rewards, terms, truncs, infos

    def render(self):
        if self.render_mode != "ansi" or self._state is None:
            return None
        h, r, e = self._state
        t = self.task
        return (f"t={self._t} human={t.human.states[h]} robot={t.robot.states[r]} "
                f"progress={t.environment.states[e]}")

    def state(self) -> np.ndarray:
        return np.array(self._state, dtype=np.int64)
