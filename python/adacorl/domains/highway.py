"""Highway (thesis Sec. 4.9.2, a modified version of the highway domain of its refs. [2, 120]).

Two lanes and two shoulders; civilian cars drive in the lanes, the police car (the agent)
may use the whole road, drives at a constant speed faster than theirs and may switch lanes at
every step. It drives nominally, or pursues a civilian car: it enters pursuit when two
civilian cars seem to race (judged from their relative distances) and returns to nominal
driving after catching a car. The thesis gives the road, the agent, the two modes, traces of
40 steps and "an observable state space of size 200"; it publishes no coding and no numbers,
so the coding and parameters below are ours.

State coding (200 observable states)
------------------------------------
The thesis's agent acts on "distance to cars and current lane" and detects a race "based on
the relative distances of the cars". We read that as four factors:

* ``p`` -- the police's position: ``0`` left shoulder, ``1`` lane 1, ``2`` lane 2, ``3`` right
  shoulder (4 values; the whole road);
* ``d1``, ``d2`` -- the distance from the police to the civilian car ahead in lane 1 / lane 2,
  ``0..4`` car lengths (5 values each; ``0``: level with the police, ``4``: just in sight);
* ``k`` -- do the two cars keep pace with each other, i.e. did their relative distance
  ``d1 - d2`` stay the same over the last step (2 values)?

``4 * 5 * 5 * 2 = 200`` states, index ``s = ((p * 5 + d1) * 5 + d2) * 2 + k``
(:meth:`Highway.encode` / :meth:`Highway.decode`). Why this reading: the distances and the
lane alone give ``4 * 5 * 5 = 100`` states, and "relative distances" that reveal a race need
the change of the cars' gap, which one Markov state can only carry as a factor of its own;
the keep-pace bit is the smallest such factor and doubles 100 to the thesis's 200. It also
makes the race cue an event, not a place: two cars *abreast and keeping pace*
(``d1 == d2 >= 1`` and ``k == 1``), so the agent's mode depends on its history (a race seen,
no catch since), not on where it is now -- which is what makes the latent mode identifiable
from the traces rather than a function of the current state.

Known dynamics ``T_s[s, a, s2]`` (independent of the mode, thesis Eq. 4.2)
--------------------------------------------------------------------------
* the police moves deterministically: ``p' = clip(p + a - 1, 0, 3)`` for the actions
  ``STEER_LEFT, KEEP, STEER_RIGHT``;
* each car ahead (``d >= 1``) gets one length closer with probability ``p_close`` (the police
  is faster) and keeps pace otherwise, the two lanes independently;
* a car level with the police (``d == 0``) is passed (or pulled over) and the next car of its
  lane comes into sight at distance 3 or 4, equally likely;
* ``k' = 1`` iff neither car was replaced and both closed in, or both kept pace.

Latent mode ``x`` (``NOMINAL = 0``, ``PURSUIT = 1``) and policy ``pi[x, s, a]``
------------------------------------------------------------------------------
* nominal: keep the lane; when the car ahead is close (``d <= 1``) move to the other lane if
  its car is not close, else to the adjacent shoulder; from a shoulder return to the adjacent
  lane once its car is not close;
* pursuit: steer into the lane of the nearer car (ties: lane 1, the fast lane) and stay in
  it until the car is reached;
* each row puts ``p_act`` on its preferred action and the rest equally on the other two.

Mode dynamics ``T_x[x, s, a, x2]``
----------------------------------
* nominal -> pursuit with probability ``p_pursue`` when the cars race in ``s``
  (:meth:`Highway.racing`);
* pursuit -> nominal with probability ``p_catch`` when the step catches a car: the police
  moves into (or stays in) a lane whose car is level with it (:meth:`Highway.catching`);
* otherwise the mode stays. These are the rows of :meth:`Highway.no_switch_mask`, the
  knowledge the hybrid columns of Table 4.3 receive.

Defaults: ``p_close = 0.3``, ``p_act = 0.95``, ``p_pursue = 0.9``, ``p_catch = 0.9``. They
were chosen so that the mode carries evidence in 5 traces of 40 steps: the two modes prefer
different actions on about 70 % of the steps, a pursuit lasts about 7 steps and a nominal
stretch about 11 (about 27 % of the steps in pursuit, 3 switches a trace), and the
cars keep a distance for about 3 steps (``1 / p_close``), so that rows repeat;
``b_x = (0.9, 0.1)``; ``b_s``: the police in a lane, both cars at distance >= 2, ``k = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .._validate import open_probability, positive_int, seed_of
from ..amm import AgentMarkovModel, Trajectories
from ._simulate import simulate

__all__ = ["STEER_LEFT", "KEEP", "STEER_RIGHT", "NOMINAL", "PURSUIT", "N_POSITIONS",
           "N_DISTANCES", "Highway"]

STEER_LEFT, KEEP, STEER_RIGHT = 0, 1, 2
NOMINAL, PURSUIT = 0, 1
N_POSITIONS = 4  # left shoulder, lane 1, lane 2, right shoulder
N_DISTANCES = 5  # 0 (level) .. 4 (just in sight)
SPAWN = (3, 4)  # where the next car of a lane comes into sight, equally likely
CLOSE = 1  # a car at distance <= CLOSE is close (nominal driving leaves its lane)


@dataclass(frozen=True)
class Highway:
    """The Highway domain: 200 observable states, 3 actions, 2 modes, traces of 40 steps."""

    p_close: float = 0.3
    p_act: float = 0.95
    p_pursue: float = 0.9
    p_catch: float = 0.9
    trace_length: int = 40

    n_actions = 3
    n_latent = 2
    n_states = N_POSITIONS * N_DISTANCES * N_DISTANCES * 2

    def __post_init__(self) -> None:
        positive_int("trace_length", self.trace_length, minimum=2)
        for name in ("p_close", "p_act", "p_pursue", "p_catch"):
            open_probability(name, getattr(self, name))

    # ------------------------------------------------------------------ state coding
    @staticmethod
    def encode(p, d1, d2, k):
        """State index of ``(p, d1, d2, k)`` (ints or arrays, broadcast)."""
        D = N_DISTANCES
        return ((np.asarray(p) * D + np.asarray(d1)) * D + np.asarray(d2)) * 2 + np.asarray(k)

    @staticmethod
    def decode(s):
        """``(p, d1, d2, k)`` of state index ``s`` (int or array)."""
        D = N_DISTANCES
        s = np.asarray(s)
        return s // (2 * D * D), (s // (2 * D)) % D, (s // 2) % D, s % 2

    @cached_property
    def _factors(self):
        p, d1, d2, k = self.decode(np.arange(self.n_states))
        p_next = np.clip(p[:, None] + np.arange(3)[None, :] - 1, 0, N_POSITIONS - 1)  # (S, A)
        return p, d1, d2, k, p_next

    # ------------------------------------------------------------------ dynamics
    def _lane_outcomes(self):
        """Per current distance ``d``, the outcomes ``(d', moved, replaced, prob)``: moved is
        1 when the car closed in by one, replaced when a new car came into sight."""
        out = []
        for d in range(N_DISTANCES):
            if d == 0:
                out.append([(d2, 0, 1, 1.0 / len(SPAWN)) for d2 in SPAWN])
            else:
                out.append([(d - 1, 1, 0, self.p_close), (d, 0, 0, 1.0 - self.p_close)])
        return out

    @cached_property
    def _cars(self) -> np.ndarray:
        """``P(d1', d2', k' | d1, d2)``, shape ``(D, D, D, D, 2)`` (the police's move aside)."""
        D = N_DISTANCES
        lanes = self._lane_outcomes()
        P = np.zeros((D, D, D, D, 2))
        for d1 in range(D):
            for d2 in range(D):
                for e1, m1, r1, q1 in lanes[d1]:
                    for e2, m2, r2, q2 in lanes[d2]:
                        k = int(not (r1 or r2) and m1 == m2)
                        P[d1, d2, e1, e2, k] += q1 * q2
        return P

    @cached_property
    def _T_s(self) -> np.ndarray:
        p, d1, d2, _, p_next = self._factors
        S = self.n_states
        T = np.zeros((S, 3, N_POSITIONS) + self._cars.shape[2:])
        cars = self._cars[d1, d2]  # (S, D, D, 2)
        for a in range(3):
            T[np.arange(S), a, p_next[:, a]] = cars
        T = T.reshape(S, 3, S)
        T.setflags(write=False)
        return T

    @property
    def T_s(self) -> np.ndarray:
        """Known-state transition ``T_s[s, a, s2]``, shape ``(S, A, S) = (200, 3, 200)``
        (read-only; the mode does not enter, thesis Eq. 4.2)."""
        return self._T_s

    def racing(self) -> np.ndarray:
        """Per state: do the two cars seem to race -- abreast ahead of the police
        (``d1 == d2 >= 1``) and keeping pace with each other (``k == 1``)? Shape ``(S,)``."""
        _, d1, d2, k, _ = self._factors
        return (d1 == d2) & (d1 >= 1) & (k == 1)

    def catching(self) -> np.ndarray:
        """Per ``(s, a)``: does the step catch a car -- the police moves into (or stays in) a
        lane whose car is level with it (``d == 0``)? Shape ``(S, A)``."""
        _, d1, d2, _, p_next = self._factors
        return ((p_next == 1) & (d1[:, None] == 0)) | ((p_next == 2) & (d2[:, None] == 0))

    # ------------------------------------------------------------------ behaviour
    def _rows(self, preferred: np.ndarray) -> np.ndarray:
        rows = np.full(preferred.shape + (3,), (1.0 - self.p_act) / 2.0)
        np.put_along_axis(rows, preferred[..., None], self.p_act, axis=-1)
        return rows

    def targets(self) -> tuple[np.ndarray, np.ndarray]:
        """Where each mode wants the police to be next, per state: ``(nominal, pursuit)``
        positions, shapes ``(S,)`` each (see the module doc)."""
        p, d1, d2, _, _ = self._factors
        in_lane = (p == 1) | (p == 2)
        own = np.where(p == 2, d2, d1)  # the car ahead in the police's lane (or next to it)
        other = np.where(p == 2, d1, d2)
        lane = np.where(p >= 2, 2, 1)  # the police's lane, or the lane beside its shoulder
        escape = np.where(other > CLOSE, 3 - lane, np.where(lane == 1, 0, 3))
        nominal = np.where(in_lane, np.where(own <= CLOSE, escape, p),
                           np.where(own > CLOSE, lane, p))
        pursuit = np.where(d2 < d1, 2, 1)
        return nominal, pursuit

    def policy(self) -> np.ndarray:
        """``pi[x, s, a]``, shape ``(2, S, 3)``."""
        p = self._factors[0]
        pi = np.empty((2, self.n_states, 3))
        for x, target in zip((NOMINAL, PURSUIT), self.targets()):
            pi[x] = self._rows(np.sign(target - p).astype(np.int64) + 1)  # -1/0/1 -> L/K/R
        return pi

    def T_x(self) -> np.ndarray:
        """``T_x[x, s, a, x2]``, shape ``(2, S, 3, 2)``."""
        S = self.n_states
        start = np.broadcast_to(self.racing()[:, None], (S, 3)) * self.p_pursue
        stop = self.catching() * self.p_catch
        T = np.empty((2, S, 3, 2))
        T[NOMINAL, :, :, PURSUIT] = start
        T[NOMINAL, :, :, NOMINAL] = 1.0 - start
        T[PURSUIT, :, :, NOMINAL] = stop
        T[PURSUIT, :, :, PURSUIT] = 1.0 - stop
        return T

    def initial_state(self) -> np.ndarray:
        """``b_s``: the police in a lane, both cars at distance >= 2, ``k = 0``; ``(S,)``."""
        p, d1, d2, k, _ = self._factors
        ok = ((p == 1) | (p == 2)) & (d1 >= 2) & (d2 >= 2) & (k == 0)
        return ok / ok.sum()

    def true_model(self) -> AgentMarkovModel:
        """The hand-crafted AMM (mostly nominal at the start: ``b_x = (0.9, 0.1)``)."""
        return AgentMarkovModel(np.array([0.9, 0.1]), self.T_x(), self.T_s, self.policy(),
                                self.initial_state())

    def generate(self, n_traces: int, length: int | None = None, seed=None) -> Trajectories:
        """``n_traces`` traces (default length ``trace_length``) with their true modes ``x``."""
        n_traces = positive_int("n_traces", n_traces)
        length = self.trace_length if length is None else positive_int("length", length, minimum=2)
        return simulate(self.true_model(), n_traces, length, np.random.default_rng(seed_of(seed)))

    # ------------------------------------------------------------------ global input
    def no_switch_mask(self) -> np.ndarray:
        """Rows ``(s, a)`` on which the mode never switches (no race in sight, no car caught),
        shape ``(S, 3)`` bool: the knowledge given to the hybrid learners as constraints."""
        return ~np.broadcast_to(self.racing()[:, None], (self.n_states, 3)) & ~self.catching()
