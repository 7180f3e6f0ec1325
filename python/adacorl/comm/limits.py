"""Whether the communicating task can exist, from the sizes alone, before it is built.

The joint model multiplies the task's progress by the communication state ``s_RC`` (the
last message's slot, the steps since it and the announced intent still to keep): ``S_E x
slots x steps x intents`` progress states, the steps growing with the interval ``h``. Its progress reward is a square table over them and its rows are made one by one,
so an interruption interval ``h`` of millions of steps would allocate terabytes or run for
days. This refuses such a spec up front, naming the part and the size.
"""

from __future__ import annotations

from ..errors import InvalidModelError, InvalidTaskError
from ..task.limits import MAX_FACTOR_STATES, MAX_TASK_STATES, check_product

__all__ = ["MAX_PROGRESS_CELLS", "MAX_PROGRESS_ROWS", "check_comm_size"]

MAX_PROGRESS_CELLS = 50_000_000   # the (progress x progress) reward table, float64
MAX_PROGRESS_ROWS = 5_000_000     # progress rows x event pairs, built in Python


def check_comm_size(SH: int, SR: int, SE: int, n_events: int,
                    comm_dims: tuple[int, int, int]) -> None:
    """Raise ``InvalidModelError`` naming ``cost.h`` (and the sizes) when the joint model of
    a task of sizes ``(SH, SR, SE)`` is too large (module docs). ``comm_dims``: the
    communication state's (message slots, steps since the last message, announced
    intents); ``n_events``: the (human, robot) event pairs a progress row has."""
    slots, steps, intents = (int(v) for v in comm_dims)
    nc = slots * steps * intents
    what = (f"(S_E = {SE:,} x {slots} message slots x {steps:,} steps since the last message "
            f"x {intents} announced intents)")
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
