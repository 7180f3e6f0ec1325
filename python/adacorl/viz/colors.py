"""One colour per series name, the same in every plot and report of adacorl.

A plot that takes colours from matplotlib's cycle shifts them when a series is skipped
(a column without values, a subset of approaches), so the same learner is drawn in two
colours on two panels. Every plot asks :func:`series_color` instead: a known name has a
fixed colour, any other name a colour derived from the name itself (a stable hash, not
Python's salted ``hash``), so it does not depend on which other series are drawn.
"""

from __future__ import annotations

import hashlib
from typing import Iterable

__all__ = ["series_color", "series_colors", "PALETTE"]

# matplotlib's tab10, spelled out so that the map does not depend on the installed style.
PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf")
_EXTRA = ("#393b79", "#637939", "#8c6d31", "#843c39", "#7b4173", "#3182bd", "#e6550d",
          "#31a354", "#756bb1", "#636363")

# The series adacorl draws: learners (Tables 4.2-4.4, Overcooked), closed-loop approaches
# (Table 5.1) and communication conditions (Table 6.1). One name, one colour.
_KNOWN = {
    "Sup": PALETTE[0], "Unsup": PALETTE[1], "Semi-Sup": PALETTE[2], "Hybrid": PALETTE[3],
    "Hybrid Semi-Sup": PALETTE[3], "Hybrid Unsup": PALETTE[4], "BC": PALETTE[5],
    "MaxEnt": PALETTE[6], "MaxEnt IRL": PALETTE[6],
    "Hand-crafted": PALETTE[7], "Supervised": PALETTE[0], "Hybrid-A": PALETTE[3],
    "Hybrid-B": PALETTE[4],
    "silent": PALETTE[8], "hand-crafted": PALETTE[7], "pomdp": PALETTE[9],
}


def _norm(name: str) -> str:
    # "Hand-crafted", "hand_crafted" and "hand crafted" are one series (run folders name
    # their approaches' sub-folders by slugs).
    return "".join(ch for ch in str(name).lower() if ch.isalnum())


_BY_NORM = {_norm(k): v for k, v in reversed(list(_KNOWN.items()))}


def _known(name: str) -> str | None:
    return _KNOWN.get(str(name)) or _BY_NORM.get(_norm(name))


def series_color(name: str) -> str:
    """The colour (``#rrggbb``) of the series ``name`` (module docs); case, spaces, ``-``
    and ``_`` do not matter (``hand_crafted`` is ``Hand-crafted``)."""
    key = str(name)
    known = _known(key)
    if known is not None:
        return known
    digest = hashlib.sha256(key.encode("utf-8")).digest()
    return _EXTRA[digest[0] % len(_EXTRA)]


def series_colors(names: Iterable[str]) -> dict[str, str]:
    """``{name: colour}`` for the series of one plot: :func:`series_color`, except that an
    unknown name whose hashed colour is already taken in this plot moves on to the next
    free one (two series of one plot never share a colour)."""
    out: dict[str, str] = {}
    for n in map(str, names):
        c = series_color(n)
        if _known(n) is None and c in out.values():
            pool = _EXTRA + PALETTE
            start = pool.index(c)
            for i in range(1, len(pool) + 1):
                c = pool[(start + i) % len(pool)]
                if c not in out.values():
                    break
        out[n] = c
    return out
