"""Batch selection: ``budget`` units at once without redundant picks.

Labelling the top ``budget`` units of a score often asks about near-copies (the same
stretch of road in five traces, two halves of one uncertain segment): their information
overlaps. :func:`select_batch` picks greedily, discounting each remaining unit by its
largest similarity to the units already picked (maximal marginal relevance)::

    score'(U) = score(U) * (1 - diversity * max_{V picked} sim(U, V))

``diversity = 0`` is plain top-``budget``; ``1`` never picks an exact copy of a picked unit
while another unit scores above zero. Ties (equal adjusted scores, e.g. a posterior certain
everywhere) are broken by a seeded random order, so the same seed gives the same batch.
"""

from __future__ import annotations

import numpy as np

__all__ = ["select_batch"]


def select_batch(scores: np.ndarray, budget: int, candidates: np.ndarray,
                 sim: np.ndarray | None, diversity: float,
                 rng: np.random.Generator) -> np.ndarray:
    """Indices of ``budget`` units among ``candidates (n,)`` (bool), in the order picked.

    ``scores (n,)`` >= 0; ``sim (n, n)`` in [0, 1] or None (no discount)."""
    scores = np.asarray(scores, dtype=np.float64)
    n = scores.size
    tie = rng.permutation(n)  # lower rank wins a tie
    adjusted = np.where(candidates, scores, -np.inf)
    discount = np.ones(n)
    picked: list[int] = []
    for _ in range(budget):
        cur = np.where(candidates, adjusted * discount, -np.inf)
        for p in picked:
            cur[p] = -np.inf
        best = np.flatnonzero(cur == cur.max())
        choice = int(best[np.argmin(tie[best])])
        picked.append(choice)
        if sim is not None and diversity > 0:
            discount = np.minimum(discount, 1.0 - diversity * sim[choice])
    return np.asarray(picked, dtype=np.int64)
