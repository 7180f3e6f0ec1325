"""``SelfTransitionSolver``: the global input of Tables 4.2/4.3 as a ready row solver.

"Here the agent keeps its latent state": C4 ``T_x(x | x, s, a) >= bound`` on the rows
``mask[s, a]`` for every latent slot ``x`` of an untied ``(K, S, A, K)`` ``T_x`` (knowledge
that needs no names for the latent states). Solved by :class:`CVIRowSolver` (the fast
solver does all such rows at once, SLSQP checks the rest); other parameters keep the closed
form.
"""

from __future__ import annotations

import numpy as np

from ...errors import InvalidConfigError
from ..constraints import ConstraintSet, lower
from .solver import CVIRowSolver

__all__ = ["SelfTransitionSolver", "self_transition_constraints"]


def self_transition_constraints(mask: np.ndarray, n_latent: int, bound: float) -> ConstraintSet:
    """C4 ``T_x(x | x, s, a) >= bound`` for every ``x < n_latent`` and every ``(s, a)`` with
    ``mask[s, a]`` (``mask`` shape ``(S, A)``)."""
    mask = np.asarray(mask, dtype=bool)
    items = []
    for s in np.flatnonzero(mask.any(axis=1)):
        acts = tuple(int(a) for a in np.flatnonzero(mask[s]))
        for x in range(n_latent):
            items.append(lower("T_x", x, bound, x=x, s=int(s), a=acts,
                               note="global input: no latent switch here"))
    return ConstraintSet(items)


class SelfTransitionSolver:
    """A :data:`adacorl.amm.vi.RowSolver` for ``T_x(x | x, s, a) >= bound`` on the rows
    ``mask (S, A)`` for every latent slot ``x < n_latent`` (module doc)."""

    def __init__(self, mask: np.ndarray, n_latent: int, bound: float) -> None:
        self.mask = np.asarray(mask, dtype=bool)
        self.n_latent = int(n_latent)
        self.bound = float(bound)
        if self.mask.ndim != 2:
            raise InvalidConfigError(f"mask: expected an (S, A) bool array, got {self.mask.shape}")
        if not 0.0 < self.bound < 1.0:
            raise InvalidConfigError(f"bound: must lie in (0, 1), got {bound!r}")
        K, (S, A) = self.n_latent, self.mask.shape
        self.solver = CVIRowSolver.from_constraints(
            self_transition_constraints(self.mask, K, self.bound), K, S, A, (K, S, A, K))

    @property
    def stats_(self):
        """The per-call statistics of the underlying :class:`CVIRowSolver`."""
        return self.solver.stats_

    def __call__(self, name: str, prior_rows: np.ndarray, counts_rows: np.ndarray):
        if name != "T_x":
            return None
        K, (S, A) = self.n_latent, self.mask.shape
        shape = np.shape(prior_rows)
        if shape != (K * S * A, K):
            raise InvalidConfigError(
                f"row_solver: T_x rows have shape {shape}, expected ({K * S * A}, {K}) "
                f"(an untied (K, S, A, K) T_x)"
            )
        if not self.mask.any():
            return None
        return self.solver(name, prior_rows, counts_rows)
