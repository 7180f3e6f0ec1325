"""The bounds of R-DESPOT, computed once (thesis Sec. 5.5.1): the MDP of a model, treated as
fully observable, solved by value iteration; its values are the upper bound and its policy
the mode-MDP default policy.

``bounds(model)`` returns an :class:`MdpBounds` that planners share without copies:
``DespotConfig(upper_bound=b, default_policy=b)`` or ``solve(config, model, bounds=b)``.
A robot POMDP is solved by its structured solver (task progress swept in order, from a
relaxed upper bound, in parallel): its values bound the optimal value from above at every
sweep, so ``tolerance`` trades precomputation time for tightness only. It also evaluates a
policy of the observed task state alone, whose tabulated value is a lower bound that costs
the planner a lookup instead of a rollout.
"""

from __future__ import annotations

from typing import Callable

from .. import _core
from .._validate import flag, positive_float, positive_int

__all__ = ["MdpBounds", "TabulatedPolicy", "bounds"]

MdpBounds = _core.MdpBounds
TabulatedPolicy = _core.TabulatedPolicy


def bounds(model, *, tolerance: float = 1e-3, max_iterations: int = 10_000,
           lower: bool | None = None, verbose: int = 1,
           progress: Callable[[int, int, int, float], None] | None = None) -> MdpBounds:
    """Solve ``model``'s MDP once for the planner's bounds.

    Parameters
    ----------
    model : Pomdp
        An explicit model (tabular, reference problems) or a robot POMDP.
    tolerance : float
        Stop sweeping (each progress level, for a robot POMDP) when the largest change of a
        sweep falls below this.
    max_iterations : int
        Cap on sweeps (per level for a robot POMDP).
    lower : bool or None
        Also evaluate an observation-only policy (robot POMDPs: the best action on average
        over the human's intents, per task state) and keep a lower bound on its value per
        state: planners then read their default-policy value from this table instead of
        rolling the default policy out (``bounds.observation_policy``). ``None``: yes for a
        robot POMDP.
    verbose : int
        1: a progress bar (on stderr) over the progress levels of a robot POMDP; 0: silent.
    progress : callable or None
        ``progress(done, levels, sweeps, residual)`` after each progress level of a robot
        POMDP (the Rust solver calls it between sweeps, with the GIL); replaces the bar.
        Solving takes seconds for the small kitchen and about a minute for the thesis's
        1.8 M-state one on two cores.

    Returns
    -------
    MdpBounds
        ``values``, ``upper_bound``, ``policy`` (arrays of shape ``(num_states,)``, copied on
        access), ``iterations``, ``residual``, ``error_bound``, ``one_sided`` (values are
        themselves upper bounds), ``seconds``; accepted by :class:`DespotConfig`.
    """
    tol = positive_float("tolerance", tolerance)
    its = positive_int("max_iterations", max_iterations)
    robot = isinstance(model, _core.RobotPomdp)
    lower = robot if lower is None else flag("lower", lower)
    if lower and not robot:
        from ..errors import InvalidConfigError

        raise InvalidConfigError("lower: an observation-only policy needs a robot POMDP "
                                 f"(its structured solver), got {type(model).__name__}")
    if progress is not None and not callable(progress):
        from ..errors import InvalidConfigError

        raise InvalidConfigError(f"progress: expected a callable or None, got {progress!r}")
    if progress is not None or not verbose or not robot:
        return _core.mdp_bounds(model, tol, its, progress if robot else None, bool(lower))
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("MDP bounds"), BarColumn(), TextColumn("{task.completed}/"
                  "{task.total} levels"), TextColumn("{task.fields[info]}"),
                  TimeElapsedColumn(), transient=True, console=Console(stderr=True)) as bar:
        job = bar.add_task("bounds", total=None, info="")

        def report(done, levels, sweeps, residual):
            bar.update(job, completed=done, total=levels,
                       info=f"{sweeps} sweeps, residual {residual:.1e}")

        return _core.mdp_bounds(model, tol, its, report, bool(lower))
