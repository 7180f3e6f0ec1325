"""The single-agent sandwich-preparation task (thesis Sec. 4.9.3, Fig. 4-3, Table 4.4).

A human makes ``n_sandwiches`` sandwiches in a small kitchen, one after the other. For each
he fetches bread at the pantry, cooks it at one of two cooking stations (ketchup on the far
left of the table, mustard middle left) and wraps it at one of two wrapping stations on the
right half of the table: a ketchup sandwich goes in the red napkin, a mustard one in the
yellow napkin.

Kitchen (default 7 x 4 grid; row 0 is the table side, ``K``/``M`` cooking, ``R``/``Y``
wrapping, ``P`` the pantry)::

    K . M . R . Y
    . . . . . . .
    . . . . . . .
    . . . P . . .

AMM factors (parametric case, Sec. 4.9.3):

* ``s`` = grid cell ``row * width + col`` (observable); ``S = width * height``.
* ``a`` = motion primitive: up, down, left, right, interact (``interact`` works at a station
  and waits in place elsewhere). ``T_s`` is deterministic; a move into a wall stays put.
* ``x`` = intent, one per landmark: fetch (pantry), cook_ketchup, cook_mustard, wrap_red,
  wrap_yellow.

Two models of the same human:

* :meth:`SandwichTask.generate` -- the *simulated human* that makes the data. It is not
  Markovian: every activity lasts a duration drawn uniformly from its interval
  ``durations[x] = (lo, hi)`` (steps spent at the intent's station), after which the next
  intent follows the recipe.
* :meth:`SandwichTask.true_model` -- the *hand-crafted AMM*, its Markovian version: the same
  policy and recipe, with a geometric stay at the station whose mean equals the interval's
  mean, ``T_x(x | x, station(x)) = 1 - 2 / (lo + hi)``. Since the intent changes only with
  position, ``T_x`` has shape ``(K, S, 1, K)`` (PS4 tying, DESIGN.md conventions).

Both share the bounded-rational policy of the thesis: for each intent a rational MDP policy
(reward ``goal_reward`` for interacting at the intent's station, ``-step_cost`` otherwise,
discount ``discount``, solved by value iteration) turned into ``pi(a|s,x) ~ exp(rationality *
Q_x(s, a))`` by a softmax.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from .._validate import positive_float, positive_int
from ..amm.data import Trajectories
from ..amm.model import AgentMarkovModel
from ..errors import InvalidConfigError

__all__ = [
    "ACTIONS", "INTENTS", "FETCH", "COOK_KETCHUP", "COOK_MUSTARD", "WRAP_RED", "WRAP_YELLOW",
    "SandwichTask", "sandwich_amm", "generate",
]

ACTIONS = ("up", "down", "left", "right", "interact")
UP, DOWN, LEFT, RIGHT, INTERACT = range(5)
_MOVES = {UP: (-1, 0), DOWN: (1, 0), LEFT: (0, -1), RIGHT: (0, 1), INTERACT: (0, 0)}

INTENTS = ("fetch", "cook_ketchup", "cook_mustard", "wrap_red", "wrap_yellow")
FETCH, COOK_KETCHUP, COOK_MUSTARD, WRAP_RED, WRAP_YELLOW = range(5)


def _default_durations() -> tuple[tuple[int, int], ...]:
    # (lo, hi) steps at the station per intent; with travel this gives traces of ~200 steps
    # for four sandwiches, the length the thesis reports.
    return ((8, 14), (11, 17), (11, 17), (8, 14), (8, 14))


@dataclass(frozen=True)
class SandwichTask:
    """The kitchen, the recipe and the simulated human (see module doc for the model).

    ``stations`` gives the ``(row, col)`` of each intent's landmark (in :data:`INTENTS` order);
    the default puts the table along row 0 and the pantry at the bottom middle.
    """

    width: int = 7
    height: int = 4
    stations: tuple[tuple[int, int], ...] = ((3, 3), (0, 0), (0, 2), (0, 4), (0, 6))
    durations: tuple[tuple[int, int], ...] = field(default_factory=_default_durations)
    n_sandwiches: int = 4
    p_ketchup: float = 0.5
    rationality: float = 3.0
    discount: float = 0.95
    goal_reward: float = 1.0
    step_cost: float = 0.05
    max_steps: int = 2000
    #: ``P(x' | x finished)`` of shape ``(K, K)`` replacing the sandwich recipe (other
    #: intent-driven tasks reuse this human: the handover task's cabinets and stoves).
    recipe: tuple[tuple[float, ...], ...] | None = None
    #: Intents whose completion finishes one item (a sandwich): ``generate`` stops after
    #: ``n_sandwiches`` of them.
    finishing: tuple[int, ...] = (WRAP_RED, WRAP_YELLOW)

    def __post_init__(self) -> None:
        positive_int("width", self.width)
        positive_int("height", self.height)
        positive_int("n_sandwiches", self.n_sandwiches)
        positive_int("max_steps", self.max_steps)
        positive_float("rationality", self.rationality)
        positive_float("goal_reward", self.goal_reward)
        positive_float("step_cost", self.step_cost, allow_zero=True)
        if not 0.0 < float(self.discount) < 1.0:
            raise InvalidConfigError(f"discount: must lie in (0, 1), got {self.discount!r}")
        if not 0.0 <= float(self.p_ketchup) <= 1.0:
            raise InvalidConfigError(f"p_ketchup: must lie in [0, 1], got {self.p_ketchup!r}")
        K = len(INTENTS)
        if len(self.stations) != K:
            raise InvalidConfigError(f"stations: expected {K} (row, col) pairs, got {len(self.stations)}")
        for i, rc in enumerate(self.stations):
            if len(rc) != 2 or not (0 <= rc[0] < self.height and 0 <= rc[1] < self.width):
                raise InvalidConfigError(
                    f"stations: entry {i} ({INTENTS[i]}) is {rc}, outside the "
                    f"{self.height} x {self.width} grid"
                )
        if len(set(map(tuple, self.stations))) != K:
            raise InvalidConfigError(f"stations: two intents share a cell: {self.stations}")
        if self.recipe is not None:
            P = np.asarray(self.recipe, dtype=np.float64)
            if P.shape != (K, K) or np.any(P < 0) or np.any(np.abs(P.sum(axis=1) - 1) > 1e-9) \
                    or np.any(np.diag(P) != 0):
                raise InvalidConfigError(
                    f"recipe: expected a ({K}, {K}) matrix of next-intent distributions with a "
                    f"zero diagonal, got {self.recipe!r}")
        if not self.finishing or any(not 0 <= int(x) < K for x in self.finishing):
            raise InvalidConfigError(f"finishing: expected intents in [0, {K}), got "
                                     f"{self.finishing!r}")
        if len(self.durations) != K:
            raise InvalidConfigError(f"durations: expected {K} (lo, hi) pairs, got {len(self.durations)}")
        for i, lh in enumerate(self.durations):
            if (len(lh) != 2 or any(isinstance(v, bool) or not isinstance(v, (int, np.integer))
                                    for v in lh) or not 1 <= lh[0] <= lh[1]):
                raise InvalidConfigError(
                    f"durations: entry {i} ({INTENTS[i]}) is {lh}; need integers 1 <= lo <= hi"
                )

    # ------------------------------------------------------------------ sizes and maps
    @property
    def n_states(self) -> int:
        return self.width * self.height

    @property
    def n_actions(self) -> int:
        return len(ACTIONS)

    @property
    def n_latent(self) -> int:
        return len(INTENTS)

    def cell(self, row: int, col: int) -> int:
        return row * self.width + col

    @cached_property
    def station_states(self) -> np.ndarray:
        """``s`` of each intent's station, shape ``(K,)``."""
        return np.array([self.cell(r, c) for r, c in self.stations], dtype=np.int64)

    @cached_property
    def successor(self) -> np.ndarray:
        """Deterministic next cell ``succ[s, a]``, shape ``(S, A)``."""
        succ = np.zeros((self.n_states, self.n_actions), dtype=np.int64)
        for r in range(self.height):
            for c in range(self.width):
                for a, (dr, dc) in _MOVES.items():
                    r2, c2 = r + dr, c + dc
                    if not (0 <= r2 < self.height and 0 <= c2 < self.width):
                        r2, c2 = r, c  # a wall: stay put
                    succ[self.cell(r, c), a] = self.cell(r2, c2)
        return succ

    @cached_property
    def T_s(self) -> np.ndarray:
        """Known-state dynamics ``T_s[s, a, s2]`` (deterministic), shape ``(S, A, S)``."""
        S, A = self.n_states, self.n_actions
        T = np.zeros((S, A, S))
        T[np.arange(S)[:, None], np.arange(A)[None, :], self.successor] = 1.0
        T.setflags(write=False)
        return T

    def next_intent(self) -> np.ndarray:
        """The recipe ``P(x' | x finished)``, shape ``(K, K)``: fetch -> cook (ketchup with
        ``p_ketchup``), ketchup -> red, mustard -> yellow, wrap -> fetch (next sandwich);
        or the ``recipe`` given."""
        if self.recipe is not None:
            return np.asarray(self.recipe, dtype=np.float64).copy()
        P = np.zeros((self.n_latent, self.n_latent))
        P[FETCH, COOK_KETCHUP] = self.p_ketchup
        P[FETCH, COOK_MUSTARD] = 1.0 - self.p_ketchup
        P[COOK_KETCHUP, WRAP_RED] = 1.0
        P[COOK_MUSTARD, WRAP_YELLOW] = 1.0
        P[WRAP_RED, FETCH] = 1.0
        P[WRAP_YELLOW, FETCH] = 1.0
        return P

    # ------------------------------------------------------------------ the policy
    def q_values(self, tol: float = 1e-10, max_iter: int = 100_000) -> np.ndarray:
        """Per-intent optimal ``Q_x(s, a)`` by value iteration, shape ``(K, S, A)``.

        Reward ``goal_reward`` for ``interact`` at the intent's station, ``-step_cost`` for
        every other step (the thesis: high positive reward for completing the intent, a small
        negative reward otherwise)."""
        K, S, A = self.n_latent, self.n_states, self.n_actions
        Q = np.zeros((K, S, A))
        for x in range(K):
            r = np.full((S, A), -self.step_cost)
            r[self.station_states[x], INTERACT] = self.goal_reward
            V = np.zeros(S)
            for _ in range(max_iter):
                q = r + self.discount * V[self.successor]
                V_new = q.max(axis=1)
                done = np.max(np.abs(V_new - V)) < tol
                V = V_new
                if done:
                    break
            Q[x] = r + self.discount * V[self.successor]
        return Q

    @cached_property
    def pi(self) -> np.ndarray:
        """Bounded-rational policy ``pi[x, s, a] ~ exp(rationality * Q_x(s, a))``, shape
        ``(K, S, A)``."""
        z = self.rationality * self.q_values()
        z -= z.max(axis=2, keepdims=True)
        p = np.exp(z)
        p /= p.sum(axis=2, keepdims=True)
        p.setflags(write=False)
        return p

    # ------------------------------------------------------------------ the two models
    def mean_durations(self) -> np.ndarray:
        return np.array([(lo + hi) / 2.0 for lo, hi in self.durations])

    def true_model(self) -> AgentMarkovModel:
        """The hand-crafted AMM: Markovian version of the simulated human (module doc).

        ``b_x`` puts all mass on ``fetch``; ``b_s`` is uniform (the generator's start);
        ``T_x`` has shape ``(K, S, 1, K)``."""
        K, S = self.n_latent, self.n_states
        T_x = np.zeros((K, S, 1, K))
        T_x[:, :, 0, :] = np.eye(K)[:, None, :]
        leave = 1.0 / self.mean_durations()  # geometric stay with the interval's mean
        nxt = self.next_intent()
        for x in range(K):
            s = self.station_states[x]
            T_x[x, s, 0, :] = leave[x] * nxt[x]
            T_x[x, s, 0, x] = 1.0 - leave[x]
        b_x = np.zeros(K)
        b_x[FETCH] = 1.0
        return AgentMarkovModel(b_x, T_x, self.T_s, np.array(self.pi),
                                b_s=np.full(S, 1.0 / S))

    def generate(self, n_traces: int, length: int | None = None,
                 seed: Any = None) -> Trajectories:
        """Traces of the simulated (non-Markovian) human, with their true intents ``x``.

        Each trace starts at a uniformly drawn cell with intent ``fetch`` and ends with the
        last step of wrapping the ``n_sandwiches``-th sandwich (about 200 steps by default;
        cut at ``max_steps``). An activity ends after ``d ~ U{lo..hi}`` steps at its station
        (steps there under any action count; stepping away pauses the clock). ``length`` is
        checked but ignored: episodes end naturally (the :class:`~adacorl.domains.base.Domain`
        protocol allows it; use ``max_steps`` to cap them). ``seed``: an int or a numpy
        Generator; the same seed gives the same traces.
        """
        n_traces = positive_int("n_traces", n_traces)
        if length is not None:
            positive_int("length", length)
        rng = _rng(seed)
        cdf = np.cumsum(self.pi, axis=2)
        nxt = self.next_intent()
        lo = np.array([d[0] for d in self.durations])
        hi = np.array([d[1] for d in self.durations])
        wraps = tuple(int(x) for x in self.finishing)
        ss, aa, xx = [], [], []
        for _ in range(n_traces):
            s = int(rng.integers(self.n_states))
            x, work, done = FETCH, 0, 0
            need = int(rng.integers(lo[x], hi[x] + 1))
            ts, ta, tx = [], [], []
            while len(ts) < self.max_steps:
                a = int(np.searchsorted(cdf[x, s], rng.random(), side="right"))
                a = min(a, self.n_actions - 1)  # guards a round-off at the cdf's end
                ts.append(s)
                ta.append(a)
                tx.append(x)
                if s == self.station_states[x]:
                    work += 1
                s = int(self.successor[s, a])
                if work >= need:
                    if x in wraps:
                        done += 1
                        if done == self.n_sandwiches:
                            break
                    x = int(rng.choice(self.n_latent, p=nxt[x]))
                    work = 0
                    need = int(rng.integers(lo[x], hi[x] + 1))
            ss.append(ts)
            aa.append(ta)
            xx.append(tx)
        return Trajectories.from_lists(ss, aa, xx)


def _rng(seed: Any) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is None:
        return np.random.default_rng()
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidConfigError(f"seed: expected None, an int >= 0 or a numpy Generator, got {seed!r}")
    return np.random.default_rng(int(seed))


def sandwich_amm(task: SandwichTask | None = None) -> AgentMarkovModel:
    """The hand-crafted AMM of the (default) sandwich task."""
    return (task or SandwichTask()).true_model()


def generate(n_traces: int, seed: Any = None, task: SandwichTask | None = None) -> Trajectories:
    """Traces of the (default) simulated sandwich-making human; see :meth:`SandwichTask.generate`."""
    return (task or SandwichTask()).generate(n_traces, seed=seed)
