"""The chefs that play a kitchen: cloned humans (the proxy, the BC partner), the greedy
chef, and the planning robot (R-DESPOT over :class:`adacorl._core.OvercookedPartner`).

An agent is ``reset(kitchen, position, seed)``, then ``act(state) -> action`` each step and
``observe(state, actions, next_state)`` after it. ``belief`` (the planner's distribution
over the human's subtask, or None) is what the replay draws.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from .. import _core
from ..baselines.bc import MLPPolicy, unstuck
from ..errors import InvalidConfigError
from .kitchen import Kitchen

__all__ = ["BCAgent", "GreedyAgent", "PlannerAgent", "HumanModel"]


class BCAgent:
    """A behaviour-cloned chef: samples its action from the net's distribution (with the
    un-sticking rule of :func:`adacorl.baselines.bc.unstuck` after 3 steps in place)."""

    belief = None

    def __init__(self, policy: MLPPolicy, name: str = "bc", stuck_steps: int = 3):
        self.policy, self.name, self.stuck_steps = policy, name, stuck_steps

    def reset(self, kitchen: Kitchen, position: int, seed: int) -> None:
        self.kitchen, self.position = kitchen, position
        self.rng = np.random.default_rng(seed)
        self.history: list[tuple[int, int]] = []
        self.last = 4

    def act(self, state: np.ndarray) -> int:
        me = (int(state[3 * self.position]), int(state[3 * self.position + 1]))
        self.history = (self.history + [me])[-(self.stuck_steps + 1):]
        stuck = len(self.history) > self.stuck_steps and len(set(self.history)) == 1
        p = self.policy.proba(self.kitchen.features(state, self.position))[0]
        p = unstuck(p, stuck, self.last)
        self.last = int(self.rng.choice(len(p), p=p))
        return self.last

    def observe(self, state, actions, next_state) -> None:
        pass


class GreedyAgent:
    """The greedy chef of the Rust core (the planner's rollout policy), as a teammate."""

    belief = None
    name = "greedy"

    def reset(self, kitchen: Kitchen, position: int, seed: int) -> None:
        self.kitchen, self.position = kitchen, position

    def act(self, state: np.ndarray) -> int:
        return int(self.kitchen.game.greedy_action(np.asarray(state, dtype=np.int64), self.position))

    def observe(self, state, actions, next_state) -> None:
        pass


class HumanModel:
    """What the planner believes of the human: an AMM ``b_x (K,)``, ``T_x (K, S, A, K)``,
    ``pi (K, S, A)`` over the human's own state with the held object (``S = 16 n_cells``);
    ``K = 1`` is a behaviour-cloning table."""

    def __init__(self, b_x, T_x, pi, name: str):
        self.b_x = np.ascontiguousarray(b_x, dtype=np.float64)
        self.T_x = np.ascontiguousarray(T_x, dtype=np.float64)
        self.pi = np.ascontiguousarray(pi, dtype=np.float64)
        self.name = name

    @classmethod
    def from_amm(cls, model, name: str = "amm") -> "HumanModel":
        return cls(model.b_x, model.T_x_full(), model.pi, name)

    @classmethod
    def from_bc_table(cls, pi_sa: np.ndarray, name: str = "bc") -> "HumanModel":
        S, A = pi_sa.shape
        return cls(np.ones(1), np.ones((1, S, A, 1)), pi_sa[None], name)


class PlannerAgent:
    """The robot: R-DESPOT each step from the exact belief over the human's subtask (thesis
    Sec. 5.4-5.5), the belief then filtered with the human's action (the AMM forward
    filter). ``config`` is a :class:`adacorl.planning.DespotConfig`."""

    def __init__(self, human: HumanModel, config, *, discount: float = 0.97,
                 shaping: float = 1.0, name: str = "ours"):
        self.human, self.config, self.discount, self.shaping = human, config, discount, shaping
        self.name = name
        self.stats: list[dict] = []

    def reset(self, kitchen: Kitchen, position: int, seed: int) -> None:
        from dataclasses import replace

        from ..planning import despot

        if position not in (0, 1):
            raise InvalidConfigError(f"position: expected 0 or 1, got {position!r}")
        self.kitchen, self.position = kitchen, position
        h = self.human
        self.model = _core.OvercookedPartner(kitchen.layout, h.b_x, h.T_x, h.pi, position,
                                             self.discount, self.shaping, kitchen.auto_cook)
        self.planner = despot.solve(replace(self.config, random_state=seed), self.model)
        self.belief = h.b_x.copy()
        self.stats = []

    def act(self, state: np.ndarray) -> int:
        from ..planning.belief import ExactBelief

        b = ExactBelief(self.model, observed=self.model.observe(state), probs=self.belief)
        a = int(self.planner.plan(b))
        info = self.planner.action_info()
        self.stats.append({"time_s": info.time_s, "trials": info.trials})
        return a

    def observe(self, state, actions, next_state) -> None:
        self.belief = np.asarray(self.model.filter(list(self.belief),
                                                   np.asarray(state, dtype=np.int64),
                                                   int(actions[1 - self.position])))
