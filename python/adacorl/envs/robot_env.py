"""A Gymnasium environment of a collaborative task: the robot is the agent, a simulated
human acts inside (thesis Sec. 5.6.1's world: the closed loop :class:`adacorl.sim.Loop` with
the robot's actions given from outside, one step at a time).

Observation: the task state ``(s_H, s_R, s_E)`` as ``MultiDiscrete`` (the robot observes the
task; the human's intent stays hidden, as in the robot POMDP), plus, for a human who talks,
what the human said after the last step (``-1`` for nothing, shifted by one into
``Discrete(K + 1)``). Action: the robot's action. Reward: the task's. Episodes end when the
task is done (``terminated``) or after ``max_steps`` (``truncated``; the task's horizon by
default). The safety stop of the world holds the robot while it is within the human's
safety radius (``info["safety_stop"]``). ``info["latent"]`` is the human's true intent,
for evaluation only: a policy that reads it is not a robot that could be built.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .. import _core
from .._validate import positive_int
from ..errors import InvalidConfigError, InvalidModelError
from ..sim import ExternalPolicy, Loop
from ..task import Task

__all__ = ["RobotEnv"]


def _check_human(human, where: str = "human"):
    if not isinstance(human, _core.SimHuman):
        raise InvalidModelError(f"{where}: expected an adacorl.sim simulated human "
                                f"(AmmHuman / IntentHuman), got {type(human).__name__}")
    return human


class RobotEnv(gym.Env):
    """The robot's side of ``task`` with ``human`` inside (module docs).

    Parameters
    ----------
    task : adacorl.task.Task
    human : SimHuman, or a callable ``seed -> SimHuman`` (a new participant per episode)
    max_steps : int, optional
        Steps before truncation (default: the task's horizon; required without one).
    n_said : int, optional
        The number of things the human can say (its intents) for a talking human: adds the
        ``"said"`` entry to the observation. Default: no such entry.
    safety_stop : bool
        Whether the world's safety stop is on (True).
    render_mode : None or "ansi"
    """

    metadata = {"render_modes": ["ansi"]}

    def __init__(self, task: Task, human: Any, *, max_steps: int | None = None,
                 n_said: int | None = None, safety_stop: bool = True,
                 render_mode: str | None = None):
        if not isinstance(task, Task):
            raise InvalidModelError(f"task: expected an adacorl.task.Task, got "
                                    f"{type(task).__name__}")
        if not callable(human):
            _check_human(human)
        steps = max_steps if max_steps is not None else task.horizon
        if steps is None:
            raise InvalidConfigError("max_steps: the task has no horizon; give max_steps")
        self.max_steps = positive_int("max_steps", steps)
        if render_mode not in (None, "ansi"):
            raise InvalidConfigError(f"render_mode: expected None or 'ansi', got {render_mode!r}")
        if not isinstance(safety_stop, bool):
            raise InvalidConfigError(f"safety_stop: expected a bool, got {safety_stop!r}")
        self.task, self._human, self.safety_stop = task, human, safety_stop
        self.render_mode = render_mode
        SH, SR, SE = task.sizes
        state = spaces.MultiDiscrete(np.array([SH, SR, SE], dtype=np.int64))
        self.n_said = None if n_said is None else positive_int("n_said", n_said)
        self.observation_space = state if self.n_said is None else spaces.Dict(
            {"state": state, "said": spaces.Discrete(self.n_said + 1)})
        self.action_space = spaces.Discrete(task.n_actions[1])
        self._world = None
        self._t = 0
        self._said = None
        self._over = False

    def _make_human(self, seed: int):
        h = self._human
        return _check_human(h(seed) if callable(h) and not isinstance(h, _core.SimHuman)
                            else h, "human(seed)")

    def _obs(self):
        state = np.array(self._world.state, dtype=np.int64)
        if self.n_said is None:
            return state
        said = 0 if self._said is None else int(self._said) + 1
        return {"state": state, "said": said}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        s = int(self.np_random.integers(0, 2**63))
        # The robot is this environment's agent: its actions come from outside the loop.
        self._world = Loop(self.task, ExternalPolicy(), self._make_human(s),
                           max_steps=self.max_steps, safety_stop=self.safety_stop,
                           random_state=s)
        self._t, self._said, self._over = 0, None, False
        return self._obs(), {"latent": int(self._world.latent)}

    def step(self, action):
        if self._world is None:
            raise InvalidConfigError("step: call reset() before step()")
        if self._over:
            raise InvalidConfigError("step: the episode is over; call reset()")
        if isinstance(action, (bool, np.bool_)) or not self.action_space.contains(action):
            raise InvalidConfigError(f"action: expected an int in [0, {self.action_space.n}), "
                                     f"got {action!r}")
        out = self._world.step(robot_action=int(action))
        terminal, said = out.terminal, out.said
        self._t += 1
        self._said = said
        info = {"executed": out.executed, "safety_stop": out.stopped,
                "human_action": out.human_action, "said": -1 if said is None else said,
                "latent": int(self._world.latent)}
        truncated = not terminal and self._t >= self.max_steps
        self._over = bool(terminal or truncated)
        return self._obs(), float(out.reward), bool(terminal), bool(truncated), info

    def render(self):
        if self.render_mode != "ansi" or self._world is None:
            return None
        h, r, e = self._world.state
        return (f"t={self._t} human={self.task.human.states[h]} robot={self.task.robot.states[r]}"
                f" progress={self.task.environment.states[e]}"
                f"{' (safety stop)' if self._world.stop_engaged else ''}")


def make_kitchen_env(size: str = "small", **kw) -> RobotEnv:
    """The shared-workspace kitchen (``"small"`` or ``"full"``) with its ground-truth human."""
    from ..domains.kitchen import SharedWorkspace

    if size not in ("small", "full"):
        raise InvalidConfigError(f"size: expected 'small' or 'full', got {size!r}")
    k = SharedWorkspace.small() if size == "small" else SharedWorkspace()
    return RobotEnv(k.task, k.ground_truth(), **kw)

