"""Online POMDP planning (thesis Sec. 5.5): models, beliefs, value iteration bounds,
R-DESPOT and its interleaved variant. All hot loops run in Rust; closed-loop episodes (a
model simulating itself included: ``adacorl.sim.run_pomdp_episode``) are ``adacorl.sim``'s."""

from .belief import ExactBelief, ParticleBelief
from .bounds import MdpBounds, TabulatedPolicy, bounds
from .despot import DespotConfig, Planner, SearchInfo, solve
from .models import LASER_TAG_MAP, Pomdp, laser_tag, rock_sample, tabular_pomdp, tag, tiger
from .value_iteration import MdpSolution, policy_iteration, value_iteration

__all__ = [
    "DespotConfig", "Planner", "SearchInfo", "solve",
    "ExactBelief", "ParticleBelief",
    "Pomdp", "rock_sample", "tabular_pomdp", "tag", "tiger", "laser_tag", "LASER_TAG_MAP",
    "MdpSolution", "policy_iteration", "value_iteration",
    "MdpBounds", "TabulatedPolicy", "bounds",
]
