"""Online POMDP planning (thesis Sec. 5.5): models, beliefs, value iteration bounds,
R-DESPOT and its interleaved variant, episode runner. All hot loops run in Rust."""

from .belief import ExactBelief, ParticleBelief
from .bounds import MdpBounds, TabulatedPolicy, bounds
from .despot import DespotConfig, Planner, SearchInfo, solve
from .episode import Episode, run_episode
from .models import LASER_TAG_MAP, Pomdp, laser_tag, rock_sample, tabular_pomdp, tag, tiger
from .value_iteration import MdpSolution, policy_iteration, value_iteration

__all__ = [
    "DespotConfig", "Planner", "SearchInfo", "solve",
    "Episode", "run_episode",
    "ExactBelief", "ParticleBelief",
    "Pomdp", "rock_sample", "tabular_pomdp", "tag", "tiger", "laser_tag", "LASER_TAG_MAP",
    "MdpSolution", "policy_iteration", "value_iteration",
    "MdpBounds", "TabulatedPolicy", "bounds",
]
