"""Value and policy iteration over a model's explicit part, treated as fully observable.

This is the MDP of thesis Sec. 5.5.1: its optimal policy gives the mode-MDP default policy
and its value the upper bound of R-DESPOT. Sweeps run in Rust, in parallel (block
Gauss-Seidel), without the GIL.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _core
from .._validate import positive_float, positive_int

__all__ = ["MdpSolution", "value_iteration", "policy_iteration"]


@dataclass(frozen=True)
class MdpSolution:
    """Optimal MDP value and policy; arrays have shape ``(num_states,)``.

    ``upper_bound = values + error_bound`` bounds the optimal value from above, with
    ``error_bound = gamma / (1 - gamma) * residual``. A structured solver (robot POMDPs)
    iterates down from an upper bound: then ``one_sided`` is true, ``upper_bound = values``
    and ``values - error_bound`` bounds the optimal value from below.
    """

    values: np.ndarray
    policy: np.ndarray
    upper_bound: np.ndarray
    iterations: int
    residual: float
    error_bound: float
    one_sided: bool = False


def _solve(model, tolerance, max_iterations, policy: bool) -> MdpSolution:
    tol = positive_float("tolerance", tolerance)
    its = positive_int("max_iterations", max_iterations)
    s = _core.value_iteration(model, tol, its, policy)
    return MdpSolution(values=s.values, policy=s.policy, upper_bound=s.upper_bound,
                       iterations=s.iterations, residual=s.residual,
                       error_bound=s.error_bound, one_sided=s.one_sided)


def value_iteration(model, tolerance: float = 1e-8,
                    max_iterations: int = 100_000) -> MdpSolution:
    """Value iteration until the Bellman residual is below ``tolerance``; greedy policy."""
    return _solve(model, tolerance, max_iterations, False)


def policy_iteration(model, tolerance: float = 1e-8,
                     max_iterations: int = 100_000) -> MdpSolution:
    """Policy iteration (iterative evaluation to ``tolerance``) until the policy is stable."""
    return _solve(model, tolerance, max_iterations, True)
