"""R-DESPOT (Ye, Somani, Hsu & Lee, JAIR 2017), the online planner of thesis Sec. 5.5.

A solver is a configuration plus ``solve(config, model) -> Planner``; ``planner.plan(
belief)`` searches and returns an action, ``planner.action_info()`` the search statistics
of the last decision. The interleaved variant of Sec. 5.5.2 is ``plan_during(belief,
action)`` (search while ``action`` executes, the root expanded with it only) followed by
``action_after(obs, belief)`` (best action of the root child matching ``obs``; a fresh
search when no expanded child matches).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Union

import numpy as np

from .. import _core
from .._validate import seed_of
from ..errors import InvalidConfigError

__all__ = ["DespotConfig", "SearchInfo", "Planner", "solve"]


@dataclass(frozen=True)
class DespotConfig:
    """Options of R-DESPOT, named as in the paper.

    Attributes
    ----------
    K : int
        Number of sampled scenarios (500).
    D : int
        Maximum depth of the search tree and of the default-policy rollouts (90).
    lambda_ : float
        Regularisation lambda, charged per belief node of the policy (0: plain anytime
        DESPOT; the paper tunes it per problem).
    epsilon_0 : float
        Target gap: a search stops once ``upper - lower`` at the root is at most this.
    xi : float
        A node is explored while its gap exceeds ``xi`` times its share of the root gap
        (0.95).
    time_budget : float or None
        Wall-clock seconds per decision (adacorl's robot uses 0.3). ``None`` needs
        ``max_trials``.
    max_trials : int or None
        Cap on trials per decision; use it (with ``time_budget=None``) for searches that do
        not depend on machine load.
    time_margin : "auto" or float
        Seconds the search stops before ``time_budget`` so that the whole decision (belief
        sampling, search, releasing the tree) returns within it. ``"auto"`` (the default)
        learns it from the overruns of the last 512 decisions that the clock ended: 2
        times their largest, or from 511 decisions on their second largest
        (``MARGIN_FACTOR`` and ``margin_rank`` in ``crates/core/src/planning/despot/margin.rs``),
        at most half the budget; 1 % of the budget before the first. A float fixes it (0: stop at the budget).
    upper_bound : "mdp", "reward_range", float, array of shape (num_states,) or MdpBounds
        Per-scenario upper bound: the MDP value (closed form where the model has one, else
        value iteration plus its error bound), ``r_max / (1 - gamma)``, a constant, the
        user's value per state (explicit models; it must bound the optimal value for the
        search to stay sound), or bounds computed once by :func:`~adacorl.planning.bounds`
        and shared between planners.
    default_policy : "mode_mdp", "scenario_mdp", int, int array (num_states,), MdpBounds or TabulatedPolicy
        Rollout policy for the lower bound: the MDP action at the scenarios' most likely
        state (mode-MDP, Sec. 5.5.1; the default), a fixed action, or ``"scenario_mdp"``:
        every scenario follows the MDP action at its own state. The last is cheaper but
        clairvoyant, so its value is optimistic, not a lower bound (on RockSample it equals
        the MDP upper bound and the search stops at once); kept for comparison only. A
        per-state action table (or an ``MdpBounds``' policy) is used as mode-MDP uses the
        MDP policy. A ``TabulatedPolicy`` (``bounds.observation_policy``) acts on the
        observed state only and its value per state is a lower bound: a node's default value
        is then a table lookup, not a rollout.
    random_state : None, int or numpy Generator
        Seeds the planner's generator (scenarios and their random streams).
    threads : int
        Search threads (1; 0: one per core). With more than one, that many trials run at
        once and their expansions are simulated in parallel: the same ``random_state``,
        ``max_trials`` and ``threads`` give the same decisions (see docs/planning.md).
    reuse_min : float or None
        :meth:`Planner.plan_after` keeps the last decision's subtree under the executed
        action and the observation when it holds at least this share of the K scenarios
        (in (0, 1]); the search then goes on growing it instead of a new tree. ``None``
        (the default): every decision searches afresh from the belief.
    """

    K: int = 500
    D: int = 90
    lambda_: float = 0.0
    epsilon_0: float = 1e-3
    xi: float = 0.95
    time_budget: Optional[float] = 0.3
    max_trials: Optional[int] = None
    time_margin: Union[str, float] = "auto"
    upper_bound: Union[str, float, np.ndarray] = "mdp"
    default_policy: Union[str, int, np.ndarray] = "mode_mdp"
    random_state: object = 0
    threads: int = 1
    reuse_min: Optional[float] = None

    def validated(self) -> dict:
        """The keyword arguments of the Rust planner.

        Each rule is checked once: the Rust core checks every number it receives (ranges,
        budgets, sizes: ``DespotConfig::validate`` in ``crates/core/src/planning/despot/config.rs``)
        and the binding every type and every bound (``crates/py/src/planning/despot.rs``: one
        parser for ``upper_bound``, one for ``default_policy``), each error naming the
        option as ``name: ...``. Python converts only what Rust never sees:
        ``time_margin="auto"`` (``None`` there) and ``random_state`` (a seed).
        """
        margin = self.time_margin
        if isinstance(margin, str):
            if margin != "auto":
                raise InvalidConfigError(
                    f"time_margin: expected 'auto' or a number of seconds, got {margin!r}")
            margin = None
        return dict(k=self.K, depth=self.D, lambda_=self.lambda_, epsilon_0=self.epsilon_0,
                    xi=self.xi, time_budget=self.time_budget, max_trials=self.max_trials,
                    upper_bound=self.upper_bound, default_policy=self.default_policy,
                    seed=seed_of(self.random_state), time_margin=margin, threads=self.threads,
                    reuse_min=self.reuse_min)


@dataclass(frozen=True)
class SearchInfo:
    """Statistics of one decision.

    ``gap = root_upper - root_lower`` at the end of the search; ``bounds_crossed`` warns
    that the default-policy value exceeded the upper bound at the root (bad bounds);
    ``crossed_nodes`` counts tree nodes where that happened (their upper bound was raised);
    ``time_s`` is the whole decision's wall time and ``margin_s`` how long before the budget
    the search was told to stop (``DespotConfig.time_margin``);
    ``reused_tree`` is true when the decision grew the last decision's tree: an interleaved
    decision from the tree grown while the previous action executed, or
    :meth:`Planner.plan_after` keeping the subtree under the executed action and the
    observation (``DespotConfig.reuse_min``).
    """

    trials: int
    tree_depth: int
    num_nodes: int
    root_upper: float
    root_lower: float
    gap: float
    time_s: float
    margin_s: float
    bounds_crossed: bool
    crossed_nodes: int
    reused_tree: bool


class Planner:
    """An R-DESPOT planner for one model; build with :func:`solve`."""

    def __init__(self, config: DespotConfig, model, inner):
        self.config = config
        self.model = model
        self._inner = inner

    def plan(self, belief) -> int:
        """Search from ``belief`` (ParticleBelief or ExactBelief); return the best action."""
        return self._inner.plan(belief)

    def action_info(self) -> Optional[SearchInfo]:
        """Statistics of the last decision (None before the first)."""
        d = self._inner.last_stats()
        return None if d is None else SearchInfo(**d)

    def root_action_values(self) -> Optional[dict]:
        """``{action: (lower, upper)}`` of the root's expanded actions after the last plain
        decision (:meth:`plan`, :meth:`plan_after`; unweighted, like the root's bounds in
        :meth:`action_info`), or None before one."""
        v = self._inner.root_action_values()
        return None if v is None else {int(a): (float(lo), float(up)) for a, lo, up in v}

    def plan_after(self, action: int, obs: int, belief) -> int:
        """The decision after ``action`` was executed and ``obs`` received (``belief``
        updated). With ``DespotConfig.reuse_min`` set, the last decision's subtree under
        ``(action, obs)`` is kept when it was expanded and holds at least ``reuse_min * K``
        scenarios: its scenarios (the last decision's that gave ``obs``, a sample of the
        updated belief under the model) and its nodes' bounds carry over and the search
        goes on growing it, so ``belief`` is then not sampled. Otherwise as :meth:`plan`.
        """
        return self._inner.plan_after(action, obs, belief)

    def plan_during(self, belief, action: int) -> None:
        """Interleaved planning: search while ``action`` executes from ``belief``."""
        self._inner.plan_during(belief, action)

    def action_after(self, obs: int, belief) -> int:
        """Interleaved planning: the action once ``obs`` arrived (``belief`` updated)."""
        return self._inner.action_after(obs, belief)


def solve(config: DespotConfig, model, bounds=None) -> Planner:
    """Validate ``config``, resolve the bounds once (value iteration if needed), return a
    :class:`Planner`. ``bounds`` (an :class:`~adacorl.planning.MdpBounds` of ``model``)
    stands for the config's MDP upper bound and mode-MDP default policy, so planners of one
    model share one solution; when it carries an observation-only policy
    (``bounds.observation_policy``), that policy with its tabulated value is the default
    policy."""
    if not isinstance(config, DespotConfig):
        raise InvalidConfigError(f"config: expected a DespotConfig, got {type(config).__name__}")
    if bounds is not None:
        if not isinstance(bounds, _core.MdpBounds):
            raise InvalidConfigError(f"bounds: expected MdpBounds, got {type(bounds).__name__}")
        from dataclasses import replace

        config = replace(
            config,
            upper_bound=bounds if isinstance(config.upper_bound, str) and config.upper_bound == "mdp"
            else config.upper_bound,
            default_policy=(bounds.observation_policy or bounds)
            if isinstance(config.default_policy, str) and config.default_policy == "mode_mdp"
            else config.default_policy)
    kwargs = config.validated()
    return Planner(config, model, _core.Despot(model, **kwargs))
