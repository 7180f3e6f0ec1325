"""Whether the communicating task can exist, from the sizes alone, before it is built.

The joint model multiplies the task's progress by the communication state ``s_RC`` (the
last message's slot and the steps since it, ``0..h``): ``S_E x (2 + M) x (h + 1)`` progress
states. Its progress reward is a square table over them and its rows are made one by one,
so an interruption interval ``h`` of millions of steps would allocate terabytes or run for
days. This refuses such a spec up front, naming the part and the size.
"""

from __future__ import annotations

from ..errors import InvalidModelError, InvalidTaskError
from ..task.limits import MAX_FACTOR_STATES, MAX_TASK_STATES, check_product

__all__ = ["MAX_PROGRESS_CELLS", "MAX_PROGRESS_ROWS", "check_comm_size"]

MAX_PROGRESS_CELLS = 50_000_000   # the (progress x progress) reward table, float64
MAX_PROGRESS_ROWS = 5_000_000     # progress rows x event pairs, built in Python


def check_comm_size(SH: int, SR: int, SE: int, n_events: int, n_messages: int, h: int) -> None:
    """Raise ``InvalidModelError`` naming ``cost.h`` (and the sizes) when the joint model of
    a task of sizes ``(SH, SR, SE)`` with ``n_messages`` messages and interval ``h`` is too
    large (module docs). ``n_events``: the (human, robot) event pairs a progress row has."""
    nc = (2 + n_messages) * (h + 1)
    what = (f"(S_E = {SE:,} x {2 + n_messages} message slots x {h + 1:,} steps since the "
            f"last message)")
    try:
        n = check_product("cost.h", [SE, nc], f"progress states {what}", MAX_FACTOR_STATES)
        check_product("cost.h", [n, n], f"cells of the progress reward table {what}",
                      MAX_PROGRESS_CELLS)
        check_product("cost.h", [n, n_events], f"progress rows x event pairs {what}",
                      MAX_PROGRESS_ROWS)
        check_product("cost.h", [SH, SR, n], f"joint states ({SH:,} x {SR:,} x {n:,})",
                      MAX_TASK_STATES)
    except InvalidTaskError as exc:
        raise InvalidModelError(f"{exc}; use a shorter interruption interval h") from None
