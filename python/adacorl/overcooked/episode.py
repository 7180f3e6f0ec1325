"""One game of two chefs: the one place an Overcooked episode is run (to move onto the
closed loop ``adacorl.sim`` once its external-teammate face lands)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from .kitchen import Kitchen

__all__ = ["GameLog", "play"]


@dataclass
class GameLog:
    """``states (T + 1, L)``, ``actions (T, 2)``, ``rewards (T,)``; ``beliefs (T, K)`` of the
    planning chef over the human's subtask (None without one); ``decision_s`` its decision
    times."""

    layout: str
    states: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    beliefs: Optional[np.ndarray]
    decision_s: list

    @property
    def reward(self) -> float:
        return float(self.rewards.sum())

    @property
    def soups(self) -> int:
        return int(round(self.reward / 20.0))


def play(kitchen: Kitchen, agents: Sequence, *, horizon: int = 400, seed: int = 0,
         keep_states: bool = False) -> GameLog:
    """Play ``horizon`` steps from the start with ``agents[i]`` as chef ``i``."""
    ss = np.random.SeedSequence(seed).spawn(2)
    for i, ag in enumerate(agents):
        ag.reset(kitchen, i, int(ss[i].generate_state(1)[0]))
    s = kitchen.start()
    states, actions, rewards, beliefs = [s], [], [], []
    planner = next((ag for ag in agents if getattr(ag, "belief", None) is not None), None)
    for _ in range(horizon):
        if planner is not None:
            beliefs.append(np.array(planner.belief, dtype=float))
        a = (agents[0].act(s), agents[1].act(s))
        s2, r, _ = kitchen.step(s, *a)
        for ag in agents:
            ag.observe(s, a, s2)
        actions.append(a)
        rewards.append(r)
        if keep_states:
            states.append(s2)
        s = s2
    if not keep_states:
        states.append(s)
    dec = [st["time_s"] for st in getattr(planner, "stats", [])] if planner else []
    return GameLog(kitchen.layout, np.array(states), np.array(actions, dtype=np.int64),
                   np.array(rewards), np.array(beliefs) if beliefs else None, dec)
