"""Gymnasium and PettingZoo faces of the Rust Overcooked kitchen.

* :class:`OvercookedEnv` (Gymnasium): one chef is the agent, the other a fixed teammate (an
  :mod:`adacorl.overcooked.agents` chef: the greedy chef by default, or a cloned human
  proxy); observation the agent's behaviour-cloning features (``Box``), action one of the six
  (north, south, east, west, stay, interact), reward the soups' points, truncated after
  ``horizon`` steps (400 in the study).
* :class:`OvercookedParallelEnv` (PettingZoo): both chefs are agents (``"chef_0"``,
  ``"chef_1"``), each with its own features, sharing the reward.

``infos`` carry the flat kitchen state (``"state"``) for replays.
"""

from __future__ import annotations

import functools

import numpy as np
import gymnasium as gym
from gymnasium import spaces
from pettingzoo import ParallelEnv

from .._validate import positive_int
from ..errors import InvalidConfigError
from ..overcooked.agents import GreedyAgent
from ..overcooked.kitchen import Kitchen

__all__ = ["OvercookedEnv", "OvercookedParallelEnv"]


def _obs_space(k: Kitchen) -> spaces.Box:
    return spaces.Box(-10.0, 10.0, shape=(k.num_features,), dtype=np.float32)


class OvercookedEnv(gym.Env):
    """Chef ``position`` of ``layout`` as the agent beside ``teammate`` (module doc)."""

    metadata = {"render_modes": ["ansi"]}

    def __init__(self, layout: str = "cramped_room", *, position: int = 0, teammate=None,
                 horizon: int = 400, auto_cook: bool = False, render_mode: str | None = None):
        if position not in (0, 1):
            raise InvalidConfigError(f"position: expected 0 or 1, got {position!r}")
        if render_mode not in (None, "ansi"):
            raise InvalidConfigError(f"render_mode: expected None or 'ansi', got {render_mode!r}")
        self.kitchen = Kitchen(layout, auto_cook)
        self.position, self.horizon = position, positive_int("horizon", horizon)
        self.teammate = teammate if teammate is not None else GreedyAgent()
        self.render_mode = render_mode
        self.observation_space = _obs_space(self.kitchen)
        self.action_space = spaces.Discrete(6)
        self._state = self.kitchen.start()
        self._t = 0

    def _obs(self) -> np.ndarray:
        return self.kitchen.features(self._state, self.position)[0]

    def reset(self, *, seed: int | None = None, options=None):
        super().reset(seed=seed)
        self._state, self._t = self.kitchen.start(), 0
        self.teammate.reset(self.kitchen, 1 - self.position,
                            int(self.np_random.integers(2**31)))
        return self._obs(), {"state": self._state.copy()}

    def step(self, action):
        if not self.action_space.contains(action):
            raise InvalidConfigError(f"action: expected one of 0..5, got {action!r}")
        other = self.teammate.act(self._state)
        acts = (int(action), other) if self.position == 0 else (other, int(action))
        nxt, r, _ = self.kitchen.step(self._state, *acts)
        self.teammate.observe(self._state, acts, nxt)
        self._state, self._t = nxt, self._t + 1
        return (self._obs(), float(r), False, self._t >= self.horizon,
                {"state": nxt.copy(), "actions": acts})

    def render(self):
        if self.render_mode == "ansi":
            return f"t={self._t} state={self._state.tolist()}"
        return None


class OvercookedParallelEnv(ParallelEnv):
    """Both chefs of ``layout`` as agents (module doc)."""

    metadata = {"name": "adacorl_overcooked_v0", "render_modes": ["ansi"]}

    def __init__(self, layout: str = "cramped_room", *, horizon: int = 400,
                 auto_cook: bool = False, render_mode: str | None = None):
        if render_mode not in (None, "ansi"):
            raise InvalidConfigError(f"render_mode: expected None or 'ansi', got {render_mode!r}")
        self.kitchen = Kitchen(layout, auto_cook)
        self.horizon = positive_int("horizon", horizon)
        self.render_mode = render_mode
        self.possible_agents = ["chef_0", "chef_1"]
        self.agents: list[str] = []
        self._state = self.kitchen.start()
        self._t = 0

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return _obs_space(self.kitchen)

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return spaces.Discrete(6)

    def _obs(self):
        return {a: self.kitchen.features(self._state, i)[0]
                for i, a in enumerate(self.possible_agents)}

    def reset(self, seed: int | None = None, options=None):
        self.agents = list(self.possible_agents)
        self._state, self._t = self.kitchen.start(), 0
        info = {"state": self._state.copy()}
        return self._obs(), {a: dict(info) for a in self.agents}

    def step(self, actions):
        if set(actions) != set(self.agents):
            raise InvalidConfigError(f"actions: expected one for each of {self.agents}, got "
                                     f"{sorted(actions)}")
        acts = tuple(int(actions[a]) for a in self.possible_agents)
        for a, v in zip(self.possible_agents, acts):
            if not 0 <= v < 6:
                raise InvalidConfigError(f"actions: {a}'s action must lie in 0..5, got {v}")
        self._state, r, _ = self.kitchen.step(self._state, *acts)
        self._t += 1
        done = self._t >= self.horizon
        obs = self._obs()
        rew = {a: float(r) for a in self.agents}
        term = {a: False for a in self.agents}
        trunc = {a: done for a in self.agents}
        info = {a: {"state": self._state.copy()} for a in self.agents}
        if done:
            self.agents = []
        return obs, rew, term, trunc, info

    def render(self):
        if self.render_mode == "ansi":
            return f"t={self._t} state={self._state.tolist()}"
        return None
