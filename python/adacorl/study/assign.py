"""Counterbalancing: the orders of a balanced Latin square (Williams 1949) and the
least-filled cell (psiTurk's rule: sessions abandoned long ago do not hold a cell)."""

from __future__ import annotations

from typing import Sequence

from .._validate import positive_int

__all__ = ["balanced_latin_square", "least_filled"]


def balanced_latin_square(n: int) -> list[list[int]]:
    """The rows of a Williams design over ``n`` conditions: each condition once in each
    position, and each condition immediately follows each other one equally often. ``n``
    rows for even ``n``; for odd ``n`` the square and its mirror, ``2 n`` rows."""
    n = positive_int("n", n)
    # First row 0, 1, n-1, 2, n-2, ...; row r adds r (mod n).
    first, lo, hi = [0], 1, n - 1
    while len(first) < n:
        first.append(lo)
        lo += 1
        if len(first) < n:
            first.append(hi)
            hi -= 1
    rows = [[(c + r) % n for c in first] for r in range(n)]
    if n % 2 == 1:
        rows += [list(reversed(row)) for row in rows]
    return rows


def least_filled(counts: Sequence[int]) -> int:
    """The cell with the fewest live sessions (the first of equals)."""
    if not counts:
        raise ValueError("counts: no cells")
    return min(range(len(counts)), key=lambda i: (counts[i], i))
