"""A compiled collaborative task (ADACORL step 1, thesis Sec. 5.2): the factored MMDP.

State ``s = (s_H, s_R, s_E)``, joint action ``(a_H, a_R)``, and (Eq. 3.1)
``T(s' | s, a) = T_H(s_H' | s_H, a_H) T_R(s_R' | s_R, a_R, c(s_H)) T_E(s_E' | s_E, e_H, e_R)``:
the robot's rows may depend on a context ``c(s_H)`` of the human's state (the safety stop,
a macro waiting while the human works beside it) and task progress reacts to the events
``e_H``, ``e_R`` of the two factors' outcomes. Reward ``R(s, a_H, a_R) = r_E(s_E) +
r_HR(s_H, s_R) + r_H(s_H, a_H) + r_R(s_R, a_R) + E[r_P(s_E, s_E')]``; terminal progress is
absorbing with reward 0. Joint states are indexed ``s_H + S_H * (s_R + S_R * s_E)``.

The task lives in Rust as its factor tables (``Task.core``), never as a joint table.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from .factor import Factor
from .writer import save_task

__all__ = ["Task"]


@dataclass(frozen=True, eq=False)
class Task:
    """A validated factored task; build it with :class:`~adacorl.task.TaskBuilder` or
    :func:`~adacorl.task.load_task`.

    Attributes
    ----------
    human, robot, environment : Factor
        The factors. The robot's table has one context per class of human states that
        change its dynamics; the environment's actions are the pairs (human event, robot
        event), column ``e_H * E_R + e_R``.
    robot_context : int array (S_H,)
        ``c(s_H)``.
    terminal : bool array (S_E,)
    rewards : dict of arrays
        ``env (S_E,)``, ``proximity (S_H, S_R)``, ``human (S_H, A_H)``, ``robot (S_R, A_R)``,
        ``progress (S_E, S_E)``.
    safety : bool array (S_H, S_R)
        Within the safety radius: the world's safety stop holds the robot there.
    initial : three arrays
        Initial distributions of ``s_H``, ``s_R``, ``s_E`` (independent).
    robot_wait : int or None
        The robot's no-op (what the safety stop executes).
    spec : dict or None
        The specification the task was built from (what :func:`save_task` writes).
    """

    name: str
    human: Factor
    robot: Factor
    environment: Factor
    robot_context: np.ndarray
    terminal: np.ndarray
    rewards: dict
    safety: np.ndarray
    initial: tuple
    discount: float
    horizon: int | None = None
    robot_wait: int | None = None
    spec: dict | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        core = _core.factored_task(
            self.name, self.human.core_args(), self.robot.core_args(),
            self.environment.core_args(),
            np.ascontiguousarray(self.robot_context, dtype=np.uint32),
            np.ascontiguousarray(self.terminal, dtype=bool),
            *(np.ascontiguousarray(self.rewards[k], dtype=np.float64)
              for k in ("env", "proximity", "human", "robot", "progress")),
            np.ascontiguousarray(self.safety, dtype=bool),
            *(np.ascontiguousarray(b, dtype=np.float64) for b in self.initial),
            float(self.discount), self.horizon, self.robot_wait)
        object.__setattr__(self, "core", core)

    # ------------------------------------------------------------------ sizes
    @property
    def sizes(self) -> tuple[int, int, int]:
        """``(S_H, S_R, S_E)``."""
        return self.core.sizes

    @property
    def n_states(self) -> int:
        return self.core.num_states

    @property
    def n_actions(self) -> tuple[int, int]:
        """``(A_H, A_R)``."""
        return self.core.num_actions

    def join(self, human: Any, robot: Any, env: Any) -> int:
        """The joint index of ``(s_H, s_R, s_E)``, each a name or an index."""
        return self.core.join(self.human.state("human", human), self.robot.state("robot", robot),
                              self.environment.state("environment", env))

    def split(self, state: int) -> tuple[int, int, int]:
        return self.core.split(int(state))

    def describe(self, state: int) -> str:
        h, r, e = self.split(state)
        return f"({self.human.states[h]}, {self.robot.states[r]}, {self.environment.states[e]})"

    # ------------------------------------------------------------------ for learning
    def human_T_s(self) -> np.ndarray:
        """The AMM's ``T_s[s, a, s2]`` when the human observes its own state (``s_A =
        s_H``): the human factor's dynamics, shape ``(S_H, A_H, S_H)`` (thesis Sec. 5.3.2:
        ``T_s = T_H``, known without specification)."""
        return self.human.dense()

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        """Write the task's specification to a TOML or YAML file (by suffix)."""
        return save_task(self, path)

    def __repr__(self) -> str:
        sh, sr, se = self.sizes
        return (f"Task({self.name!r}: {sh} human x {sr} robot x {se} progress = "
                f"{self.n_states:,} states; actions {self.n_actions})")

