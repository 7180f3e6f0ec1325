"""Labels against the specifications: which labelled transitions a PS1 spec forbids.

A PS1 spec says ``T_x(x' | i, s, a) ~ 0`` for ``x'`` in its targets (thesis Sec. 4.6,
Eq. 4.35's upper bound ``eps``). A label pair ``x_t = i, x_{t+1} in targets`` at a step whose
``(s_t, a_t)`` the spec covers contradicts it: either the labels or the spec are wrong, and
the fit will pull ``T_x`` against the data. The learner still runs (the spec is the user's
statement), but the user is told where.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .data import Trajectories
from .specs import PS1

__all__ = ["ps1_label_conflicts"]


def _covers(sel: Any, values: np.ndarray) -> np.ndarray:
    if sel is None or (isinstance(sel, str) and sel.strip() == "*"):
        return np.ones(values.shape, dtype=bool)
    if isinstance(sel, (int, np.integer)):
        return values == int(sel)
    return np.isin(values, np.asarray(list(sel), dtype=np.int64))


def ps1_label_conflicts(specs: Sequence[Any], data: Trajectories, *,
                        names: Sequence[str] | None = None, limit: int = 3) -> list[str]:
    """One line per PS1 spec of ``specs`` that the labels of ``data`` contradict: how many
    labelled steps ``t -> t+1`` go from its ``i`` into one of its targets, and the first
    ``limit`` (trace, step) places. ``names``: latent state names for the message."""
    if data.x is None:
        return []
    x = np.asarray(data.x, dtype=np.int64)
    s, a = np.asarray(data.s), np.asarray(data.a)
    tid = np.asarray(data.trace_index)
    offsets = np.asarray(data.offsets)
    nxt = np.arange(1, x.size + 1)
    same = np.zeros(x.size, dtype=bool)  # t and t+1 in one trace
    same[:-1] = tid[:-1] == tid[1:]
    x2 = np.where(same, x[np.minimum(nxt, x.size - 1)], -1)
    show = (lambda k: repr(names[k])) if names is not None else str
    out = []
    for spec in specs:
        if not isinstance(spec, PS1):
            continue
        bad = (same & (x == spec.i) & np.isin(x2, spec.targets)
               & _covers(spec.s, s) & _covers(spec.a, a))
        where = np.flatnonzero(bad)
        if where.size == 0:
            continue
        places = ", ".join(f"trace {int(tid[t])} step {int(t - offsets[tid[t]])}"
                           for t in where[:limit])
        more = f" and {where.size - limit} more" if where.size > limit else ""
        out.append(f"labels break PS1 ({show(spec.i)} -> "
                   f"{{{', '.join(show(j) for j in spec.targets)}}} impossible): "
                   f"{where.size} labelled step(s) make that transition ({places}{more})")
    return out
