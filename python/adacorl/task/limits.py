"""How large a task may be: checked from the declared sizes, before anything is allocated.

A state count, a grid or a joint grid of astronomically many states would otherwise start
building name lists and tables and end in ``MemoryError`` (or, past 2^64, in a silent
integer wrap-around). Each check names the part and the size it would have.

* one factor (human, robot or environment) holds at most :data:`MAX_FACTOR_STATES` states:
  its names, its row tables and the (human x robot) safety tables are held in memory;
* the joint task ``S_H x S_R x S_E`` at most :data:`MAX_TASK_STATES` (the Rust core indexes
  joint states with 32-bit integers);
* the human x robot tables (safety radius, proximity reward) at most
  :data:`MAX_PAIR_CELLS` cells.
"""

from __future__ import annotations

import math
from typing import Iterable

from ..errors import InvalidTaskError

__all__ = ["MAX_FACTOR_STATES", "MAX_TASK_STATES", "MAX_PAIR_CELLS", "check_factor_size",
           "check_product", "check_task_size"]

MAX_FACTOR_STATES = 10_000_000
MAX_TASK_STATES = 2**32 - 1
MAX_PAIR_CELLS = 200_000_000


def _show(n: int) -> str:
    return f"{n:,}" if n < 10**15 else f"about 10^{int(math.log10(n))}"


def check_product(where: str, dims: Iterable[int], what: str = "states",
                  limit: int = MAX_FACTOR_STATES) -> int:
    """``prod(dims)`` (exact, Python integers) if it is at most ``limit``; otherwise an
    ``InvalidTaskError`` naming ``where`` and the size."""
    n = math.prod(int(d) for d in dims)
    if n > limit:
        raise InvalidTaskError(f"{where}: {_show(n)} {what} is more than a task can hold "
                               f"(at most {limit:,})")
    return n


def check_factor_size(where: str, n: int) -> int:
    return check_product(where, [n])


def check_task_size(sh: int, sr: int, se: int) -> None:
    """The joint task and the human x robot tables fit (module docs)."""
    check_product("task", [sh, sr, se], f"joint states ({sh:,} x {sr:,} x {se:,})",
                  MAX_TASK_STATES)
    check_product("safety", [sh, sr], f"(human, robot) state pairs ({sh:,} x {sr:,})",
                  MAX_PAIR_CELLS)
