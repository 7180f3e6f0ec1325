"""Episodes of a POMDP simulating itself (Tiger, RockSample, Tag, tabular models): the
closed loop's model world, where the model with its own seeded generator samples the true
outcome and the planner acts on its belief."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import flag, positive_int
from ..errors import InvalidConfigError
from ..planning.despot import Planner, SearchInfo
from .loop import Loop
from .policies import DespotPolicy

__all__ = ["Episode", "run_pomdp_episode"]


@dataclass(frozen=True)
class Episode:
    """One episode: ``states`` has length ``len(actions) + 1``; ``search[t]`` are the
    statistics of the decision behind ``actions[t]``; ``fallbacks[t]`` the belief update's
    fallback after step t ("none", "proposal", "unweighted"; none after a terminal step)."""

    states: np.ndarray
    actions: np.ndarray
    observations: np.ndarray
    rewards: np.ndarray
    discounted_return: float
    terminated: bool
    search: list[SearchInfo]
    fallbacks: list[str]


def run_pomdp_episode(planner: Planner, *, max_steps: int = 90, belief: str = "particle",
                      num_particles: int | None = None, interleaved: bool = False,
                      random_state=0) -> Episode:
    """Run one episode of at most ``max_steps`` steps of ``planner`` on its own model.

    ``belief="particle"`` keeps ``num_particles`` particles (default: the planner's K);
    ``belief="exact"`` the exact belief of a mixed-observability model. With
    ``interleaved`` the next action is planned while the current one executes (Sec. 5.5.2).
    ``random_state`` seeds the simulator and the belief updates.
    """
    if not isinstance(planner, Planner):
        raise InvalidConfigError(f"planner: expected a Planner, got {type(planner).__name__}")
    steps = positive_int("max_steps", max_steps)
    if belief not in ("particle", "exact"):
        raise InvalidConfigError(f"belief: expected 'particle' or 'exact', got {belief!r}")
    n = planner.config.K if num_particles is None else positive_int("num_particles",
                                                                     num_particles)
    lp = Loop(planner.model, DespotPolicy(planner, flag("interleaved", interleaved)), None,
              max_steps=steps, random_state=random_state, belief=belief, num_particles=n)
    lp._inner.finish()
    d = lp._inner.record()
    return Episode(np.asarray(d["state"], dtype=np.uint64),
                   np.asarray(d["robot_action"], dtype=np.int64),
                   np.asarray(d["obs"], dtype=np.uint64), np.asarray(d["reward"]),
                   float(d["discounted_return"]), bool(d["done"]),
                   [SearchInfo(**s) for s in d["search"]], list(d["fallback"]))
