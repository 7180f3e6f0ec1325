"""Line World (thesis Sec. 4.9.2): an agent walks a 1-D grid between two goals, the ends.

* known state ``s`` = position ``0..size-1``; actions ``LEFT, RIGHT, WAIT``; ``T_s`` is
  deterministic (a move into a wall stays put);
* latent state ``x`` = goal: ``0`` = the left end, ``1`` = the right end;
* policy: from any cell but its goal the agent steps toward the goal with probability
  ``p_toward`` and otherwise waits or steps away equally often; at its goal it mostly waits;
* goal switching: when the step ``(s, a)`` lands on the current goal, the goal switches to the
  other end with probability ``p_switch`` (``T_x`` depends on ``(x, s, a)``); elsewhere it never
  switches, which is the knowledge the thesis's global input encodes (:meth:`no_switch_mask`).

The thesis does not publish its numbers for ``pi``/``T_x``; those here are ours (documented above).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .._validate import open_probability, positive_int, seed_of
from ..amm.data import Trajectories
from ..amm.model import AgentMarkovModel
from ..errors import InvalidConfigError
from ._simulate import simulate

__all__ = ["LEFT", "RIGHT", "WAIT", "LineWorld"]

LEFT, RIGHT, WAIT = 0, 1, 2


@dataclass(frozen=True)
class LineWorld:
    """The Line World domain; defaults are the thesis's sizes (grid of 5, traces of 20)."""

    size: int = 5
    p_toward: float = 0.8
    p_switch: float = 0.9
    trace_length: int = 20

    def __post_init__(self) -> None:
        positive_int("size", self.size, minimum=3)
        positive_int("trace_length", self.trace_length, minimum=2)
        open_probability("p_toward", self.p_toward)
        open_probability("p_switch", self.p_switch)

    n_actions = 3
    n_latent = 2

    @property
    def n_states(self) -> int:
        return self.size

    def goal_cell(self, x: int) -> int:
        return 0 if x == 0 else self.size - 1

    def next_cell(self) -> np.ndarray:
        """``next_cell()[s, a]``: the deterministic successor position, shape ``(S, A)``."""
        s = np.arange(self.size)
        return np.stack([np.maximum(s - 1, 0), np.minimum(s + 1, self.size - 1), s], axis=1)

    @cached_property
    def T_s(self) -> np.ndarray:
        """Deterministic known-state transition, shape ``(S, A, S)`` (read-only)."""
        nxt = self.next_cell()
        T = np.zeros((self.size, 3, self.size))
        np.put_along_axis(T, nxt[:, :, None], 1.0, axis=2)
        T.setflags(write=False)
        return T

    def policy(self) -> np.ndarray:
        """``pi[x, s, a]``, shape ``(2, S, 3)``."""
        S = self.size
        off = (1.0 - self.p_toward) / 2.0
        pi = np.zeros((2, S, 3))
        for x in range(2):
            g = self.goal_cell(x)
            toward, away = (LEFT, RIGHT) if x == 0 else (RIGHT, LEFT)
            for s in range(S):
                if s == g:
                    pi[x, s] = off
                    pi[x, s, WAIT] = self.p_toward
                else:
                    pi[x, s, toward] = self.p_toward
                    pi[x, s, WAIT] = off
                    pi[x, s, away] = off
        return pi

    def T_x(self) -> np.ndarray:
        """``T_x[x, s, a, x2]``, shape ``(2, S, 3, 2)``: switch on arrival at the goal."""
        nxt = self.next_cell()
        T = np.zeros((2, self.size, 3, 2))
        for x in range(2):
            arrive = nxt == self.goal_cell(x)
            T[x, :, :, x] = np.where(arrive, 1.0 - self.p_switch, 1.0)
            T[x, :, :, 1 - x] = np.where(arrive, self.p_switch, 0.0)
        return T

    def true_model(self) -> AgentMarkovModel:
        """The hand-crafted AMM: uniform initial goal and position."""
        return AgentMarkovModel(np.full(2, 0.5), self.T_x(), np.asarray(self.T_s), self.policy(),
                                np.full(self.size, 1.0 / self.size))

    def generate(self, n_traces: int, length: int | None = None, seed=None) -> Trajectories:
        """``n_traces`` traces of ``length`` steps (default ``trace_length``) with their true
        goals ``x``."""
        n_traces = positive_int("n_traces", n_traces)
        length = self.trace_length if length is None else positive_int("length", length)
        return simulate(self.true_model(), n_traces, length, np.random.default_rng(seed_of(seed)))

    # ------------------------------------------------------------------ global input
    def random_no_switch_region(self, random_state=None) -> np.ndarray:
        """A random contiguous run of interior cells (the thesis's "region of the grid where
        the agent does not switch its goal"), shape ``(n,)`` with ``1 <= n <= size - 2``."""
        rng = np.random.default_rng(seed_of(random_state))
        n = int(rng.integers(1, self.size - 1))
        start = int(rng.integers(1, self.size - n))
        return np.arange(start, start + n)

    def no_switch_mask(self, region: np.ndarray) -> np.ndarray:
        """Rows ``(s, a)`` whose step lands in ``region``, shape ``(S, A)`` bool: there the goal
        of every latent state stays put (``T_x(x | x, s, a) = 1``), whatever the goals are."""
        region = np.asarray(region, dtype=np.int64)
        if region.ndim != 1 or np.any((region < 1) | (region > self.size - 2)):
            raise InvalidConfigError(
                f"region: expected interior cells in [1, {self.size - 2}], got {region}"
            )
        return np.isin(self.next_cell(), region)
