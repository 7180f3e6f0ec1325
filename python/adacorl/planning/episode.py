"""Closed-loop episodes run in Rust: plan, act in a simulator, update the belief."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import flag, positive_int, seed_of
from ..errors import InvalidConfigError
from .despot import Planner, SearchInfo

__all__ = ["Episode", "run_episode"]


@dataclass(frozen=True)
class Episode:
    """One episode: ``states`` has length ``len(actions) + 1``; ``search[t]`` are the
    statistics of the decision behind ``actions[t]``; ``fallbacks[t]`` the belief update's
    fallback after step t ("none", "proposal", "unweighted")."""

    states: np.ndarray
    actions: np.ndarray
    observations: np.ndarray
    rewards: np.ndarray
    discounted_return: float
    terminated: bool
    search: list[SearchInfo]
    fallbacks: list[str]


def run_episode(planner: Planner, *, max_steps: int = 90, belief: str = "particle",
                num_particles: int | None = None, interleaved: bool = False,
                random_state=0) -> Episode:
    """Run one episode of at most ``max_steps`` steps.

    ``belief="particle"`` keeps ``num_particles`` particles (default: the planner's K);
    ``belief="exact"`` the exact belief of a mixed-observability model. With
    ``interleaved`` the next action is planned while the current one executes (Sec. 5.5.2).
    ``random_state`` seeds the simulator and the belief updates.
    """
    steps = positive_int("max_steps", max_steps)
    if belief not in ("particle", "exact"):
        raise InvalidConfigError(f"belief: expected 'particle' or 'exact', got {belief!r}")
    n = planner.config.K if num_particles is None else positive_int("num_particles",
                                                                     num_particles)
    d = planner._inner.run_episode(steps, n, belief == "exact", flag("interleaved", interleaved),
                                   seed_of(random_state))
    d["search"] = [SearchInfo(**s) for s in d["search"]]
    return Episode(**d)
