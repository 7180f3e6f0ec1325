"""The robot's decision-making model, ADACORL step 3 (thesis Sec. 5.4, Eq. 5.1-5.7).

``compile(task, human)`` combines the task (step 1) and the human's Agent Markov Model
(step 2) into the robot's POMDP: state ``(s, x_H)``, actions ``A_R``,
``T_c(s', x' | s, x, a_R) = sum_aH pi(a_H | s_A, x) T(s' | s, a_R, a_H) T_x(x' | s_A, x, a_H)``
(Eq. 5.3-5.6 before Eq. 5.2's factorisation), reward
``R_c(s, x, a_R) = sum_aH pi(a_H | s_A, x) R(s, a_H, a_R)`` (Eq. 5.7); ``s`` observed,
``x_H`` hidden (mixed observability: the belief over ``x_H`` is exact). The model is
computed on the fly in Rust from the factor tables: a 9-million-state POMDP costs the
memory of its factors.

The human observes ``s_A = g(s, a_R)`` (Sec. 5.3.2). By default ``s_A = s_H``; ``g`` may be
an int table of shape ``(S_E | 1, S_H, A_R | 1)`` (size-1 axes broadcast) mapping progress,
the human's state and the robot's action to the AMM's observable state.
"""

from __future__ import annotations

import numpy as np

from .. import _core
from .._validate import positive_int
from ..amm.model import AgentMarkovModel
from ..errors import InvalidModelError
from ..task.model import Task

__all__ = ["RobotPomdp", "compile"]


def _check_g(g, task: Task, n_observed: int) -> np.ndarray:
    S_H, _, S_E = task.sizes
    A_R = task.n_actions[1]
    arr = np.asarray(g)
    if arr.ndim != 3 or arr.shape[1] != S_H or arr.shape[0] not in (1, S_E) or \
            arr.shape[2] not in (1, A_R):
        raise InvalidModelError(
            f"g: expected shape (S_E | 1, S_H, A_R | 1) = ({S_E} | 1, {S_H}, {A_R} | 1), got "
            f"{arr.shape}")
    if not np.issubdtype(arr.dtype, np.integer):
        raise InvalidModelError(f"g: expected integer observable states, got dtype {arr.dtype}")
    bad = (arr < 0) | (arr >= n_observed)
    if bad.any():
        i = tuple(int(v) for v in np.argwhere(bad)[0])
        raise InvalidModelError(f"g: entry {i} is {int(arr[i])}, outside the AMM's observable "
                                f"states 0..{n_observed}")
    return np.ascontiguousarray(arr, dtype=np.uint32)


class RobotPomdp(_core.RobotPomdp):
    """The robot's POMDP (a :class:`~adacorl.planning.Pomdp`: every planner, belief and
    value-iteration function takes it). ``task``, ``human`` and ``g`` are what it was
    compiled from; states are ``s * K + x`` with ``s`` the task's joint index.
    ``responses`` ``(asks, p_r, p_t, p_a)`` makes the robot hear the human (thesis Sec.
    6.8): observations become ``observed * (K + 1) + said`` (see
    :func:`adacorl.comm.compile_comm`)."""

    task: Task
    human: AgentMarkovModel
    g: np.ndarray | None

    def __new__(cls, task: Task, human: AgentMarkovModel, g=None, responses=None):
        if not isinstance(task, Task):
            raise InvalidModelError(f"task: expected an adacorl.task.Task, got "
                                    f"{type(task).__name__}")
        if not isinstance(human, AgentMarkovModel):
            raise InvalidModelError(f"human: expected an AgentMarkovModel, got "
                                    f"{type(human).__name__}")
        A_H = task.n_actions[0]
        if human.n_actions != A_H:
            raise InvalidModelError(f"human: the AMM has {human.n_actions} actions, the task's "
                                    f"human factor {A_H}")
        g_arr = None
        if g is None:
            S_H = task.sizes[0]
            if human.n_states != S_H:
                raise InvalidModelError(
                    f"human: the AMM has {human.n_states} observable states, the task's human "
                    f"factor {S_H} (s_A = s_H); give g to map task states to the AMM's")
            T_H = task.human_T_s()
            diff = np.abs(human.T_s - T_H)
            if diff.max() > 1e-6:
                s, a, s2 = (int(v) for v in np.unravel_index(int(diff.argmax()), diff.shape))
                raise InvalidModelError(
                    f"human.T_s: differs from the task's human dynamics at (s={s}, a={a}, "
                    f"s'={s2}): {human.T_s[s, a, s2]:.6g} vs {T_H[s, a, s2]:.6g}; was the AMM "
                    "learned with task.human_T_s()?")
        else:
            g_arr = _check_g(g, task, human.n_states)
        T_x = np.ascontiguousarray(human.T_x_full(), dtype=np.float64)
        self = super().__new__(cls, task.core, np.ascontiguousarray(human.b_x), T_x,
                               np.ascontiguousarray(human.pi), g_arr, responses)
        self.task = task
        self.human = human
        self.g = g_arr
        return self

    @property
    def sizes(self) -> tuple[int, int, int, int]:
        """``(S_H, S_R, S_E, K)``."""
        return (*self.task.sizes, self.num_latent)

    def state(self, human, robot, env, x: int) -> int:
        """The POMDP state of task state ``(human, robot, env)`` (names or indices) and
        latent ``x``."""
        x = positive_int("x", x, minimum=0, error=InvalidModelError)
        if x >= self.num_latent:
            raise InvalidModelError(f"x: {x} is outside 0..{self.num_latent}")
        return self.task.join(human, robot, env) * self.num_latent + x

    def __repr__(self) -> str:
        sh, sr, se, k = self.sizes
        return (f"RobotPomdp({self.task.name!r}: {sh} x {sr} x {se} task states x {k} intents "
                f"= {self.num_states:,} states, {self.num_actions} robot actions)")


def compile(task: Task, human: AgentMarkovModel, g=None) -> RobotPomdp:
    """ADACORL step 3: the robot POMDP of ``task`` with the human model ``human`` (module
    docs). Errors name what does not fit (sizes, ``g``, ``T_s``)."""
    return RobotPomdp(task, human, g)
