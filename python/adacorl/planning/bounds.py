"""The bounds of R-DESPOT, computed once (thesis Sec. 5.5.1): the MDP of a model, treated as
fully observable, solved by value iteration; its values are the upper bound and its policy
the mode-MDP default policy.

``bounds(model)`` returns an :class:`MdpBounds` that planners share without copies:
``DespotConfig(upper_bound=b, default_policy=b)`` or ``solve(config, model, bounds=b)``.
A robot POMDP is solved by its structured solver (task progress swept in order, from a
relaxed upper bound, in parallel): its values bound the optimal value from above at every
sweep, so ``tolerance`` trades precomputation time for tightness only.
"""

from __future__ import annotations

from .. import _core
from .._validate import positive_float, positive_int

__all__ = ["MdpBounds", "bounds"]

MdpBounds = _core.MdpBounds


def bounds(model, *, tolerance: float = 1e-3, max_iterations: int = 10_000,
           verbose: int = 1) -> MdpBounds:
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
    verbose : int
        1: a progress bar over the progress levels of a robot POMDP; 0: silent.

    Returns
    -------
    MdpBounds
        ``values``, ``upper_bound``, ``policy`` (arrays of shape ``(num_states,)``, copied on
        access), ``iterations``, ``residual``, ``error_bound``, ``one_sided`` (values are
        themselves upper bounds), ``seconds``; accepted by :class:`DespotConfig`.
    """
    tol = positive_float("tolerance", tolerance)
    its = positive_int("max_iterations", max_iterations)
    if not verbose or not isinstance(model, _core.RobotPomdp):
        return _core.mdp_bounds(model, tol, its, None)
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("MDP bounds"), BarColumn(), TextColumn("{task.completed}/"
                  "{task.total} levels"), TextColumn("{task.fields[info]}"),
                  TimeElapsedColumn(), transient=True) as bar:
        job = bar.add_task("bounds", total=None, info="")

        def report(done, levels, sweeps, residual):
            bar.update(job, completed=done, total=levels,
                       info=f"{sweeps} sweeps, residual {residual:.1e}")

        return _core.mdp_bounds(model, tol, its, report)
