"""``suggest``: which traces or segments to label next, from a fitted learner.

:func:`suggest` is what :meth:`adacorl.amm.learners.base.BaseLearner.suggest` calls: it
checks the request, computes the marginals of the fitted ``q(x)`` on ``traces``
(:mod:`.marginals`), scores every unlabelled unit with the chosen acquisition
(:mod:`.acquisitions`) and picks a batch (:mod:`.batch`). The result is a
:class:`Suggestion`: the picked units in order, their scores, and every candidate's score.

``q(x)`` is the learner's local factor: it runs on ``exp(E_q[ln theta])`` of the fitted
``posterior_`` (VI, SVI); a learner without one (Gibbs) is read through its ``model_``
(posterior mean), and ``"eig"`` needs the posterior's Dirichlet parameters, so it is refused
there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..._validate import positive_float, positive_int
from ...errors import InvalidConfigError, InvalidDataError
from ..data import Trajectories
from .acquisitions import (ACQUISITIONS, density_scores, eig_scores, entropy_scores,
                           similarity, unit_features)
from .batch import select_batch
from .marginals import posterior_marginals
from .units import Units, check_unit, make_units

__all__ = ["Suggestion", "suggest", "fitted_log_params"]


@dataclass(frozen=True)
class Suggestion:
    """What to label next. ``picked (budget,)``: unit indices in the order chosen;
    ``units``: every unit of the traces (``units.trace/start/end``: trace and flat steps);
    ``scores (n,)``: the acquisition of every unit (NaN for labelled ones, which are never
    candidates); ``acquisition``, ``unit``: what was asked."""

    picked: np.ndarray
    units: Units
    scores: np.ndarray
    acquisition: str
    unit: str

    @property
    def traces(self) -> np.ndarray:
        """Trace index of each picked unit, ``(budget,)``."""
        return self.units.trace[self.picked]

    @property
    def steps(self) -> np.ndarray:
        """Flat steps of the picked units, in order, ``(sum of their lengths,)``."""
        if self.picked.size == 0:
            return np.zeros(0, dtype=np.int64)
        return np.concatenate([self.units.steps(int(u)) for u in self.picked])

    def rows(self) -> list[dict[str, Any]]:
        """One dict per picked unit: rank, trace, first/last step within the trace, score."""
        u = self.units
        out = []
        for rank, k in enumerate(self.picked):
            first = int(u.start[k] - self._trace_start(int(u.trace[k])))
            out.append({"rank": rank + 1, "trace": int(u.trace[k]), "first_step": first,
                        "last_step": first + int(u.lengths[k]) - 1,
                        "score": float(self.scores[k])})
        return out

    def _trace_start(self, trace: int) -> int:
        first = self.units.start[self.units.trace == trace]
        return int(first.min())

    def label(self, data: Trajectories, truth: np.ndarray) -> Trajectories:
        """``data`` with the picked units' labels taken from ``truth (T,)`` (an oracle: how
        an experiment answers the query)."""
        x = np.full(data.n_steps, -1, np.int64) if data.x is None else data.x.copy()
        st = self.steps
        x[st] = np.asarray(truth)[st]
        return data.with_labels(x)


def fitted_log_params(learner) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(log_b_x, log_T_x, log_pi)`` of the fitted ``q(x)``: ``E_q[ln theta]`` of
    ``posterior_`` where the learner has one, else the logs of ``model_``."""
    post = getattr(learner, "posterior_", None)
    if post is not None:
        e = post.expected_log()
        return e["b_x"], e["T_x"], e["pi"]
    return learner._logs()


def _check_learner(learner) -> None:
    if not hasattr(learner, "model_"):
        raise InvalidConfigError(f"learner: {type(learner).__name__} is not fitted; call "
                                 "fit(data, T_s) before suggest")


def suggest(learner, traces: Trajectories, budget: int = 1, unit: str = "trace",
            acquisition: str = "entropy", *, segment_length: int = 10, n_samples: int = 64,
            diversity: float = 0.5, beta: float = 1.0, candidates=None,
            random_state=None) -> Suggestion:
    """Rank the unlabelled units of ``traces`` and pick ``budget`` of them (module doc).

    ``unit``: ``"trace"`` or ``"segment"`` (windows of ``segment_length`` steps);
    ``acquisition``: one of :data:`~.acquisitions.ACQUISITIONS`; ``n_samples``: draws of
    ``q(x)`` for ``"eig"``; ``diversity`` in [0, 1]: the batch's redundancy discount
    (:mod:`.batch`); ``beta``: the density exponent; ``candidates``: trace indices to choose
    from (default: all; a trace given here must be unlabelled); ``random_state``: seeds
    ties, ``"random"`` and the draws of ``"eig"``."""
    _check_learner(learner)
    if not isinstance(traces, Trajectories):
        raise InvalidDataError(f"traces: expected adacorl.amm.Trajectories, got "
                               f"{type(traces).__name__}")
    m = learner.model_
    traces.check_against(m.n_states, m.n_actions, m.n_latent)
    unit = check_unit(unit)
    if not isinstance(acquisition, str) or acquisition not in ACQUISITIONS:
        raise InvalidConfigError(f"acquisition: expected one of {ACQUISITIONS}, got "
                                 f"{acquisition!r}")
    if isinstance(budget, bool):
        raise InvalidConfigError(f"budget: expected an int >= 1, got {budget!r}")
    budget = positive_int("budget", budget)
    n_samples = positive_int("n_samples", n_samples)
    diversity = positive_float("diversity", diversity, allow_zero=True)
    if diversity > 1:
        raise InvalidConfigError(f"diversity: expected a number in [0, 1], got {diversity!r}")
    beta = positive_float("beta", beta, allow_zero=True)
    if acquisition == "eig" and getattr(learner, "posterior_", None) is None:
        raise InvalidConfigError(f"acquisition: 'eig' needs a Dirichlet posterior_, which "
                                 f"{type(learner).__name__} does not have")
    units = make_units(traces, unit, segment_length)
    pool = ~units.labelled
    if candidates is not None:
        pool &= _candidate_traces(candidates, traces, units)
    n_pool = int(pool.sum())
    if budget > n_pool:
        n_lab = int(units.labelled.sum())
        raise InvalidConfigError(
            f"budget: {budget} {unit}s asked for but only {n_pool} unlabelled {unit}s are "
            f"candidates ({n_lab} of {units.n} {unit}s already carry labels)")
    rng = np.random.default_rng(random_state)
    if acquisition == "random":
        scores = rng.random(units.n)
        picked = select_batch(scores, budget, pool, None, 0.0, rng)
    else:
        logs = fitted_log_params(learner)
        marg = posterior_marginals(traces, *logs)
        sim = similarity(unit_features(traces, units, m.n_states, m.n_actions))
        if acquisition == "eig":
            scores = eig_scores(traces, marg, learner.posterior_.T_x, logs, units,
                                n_samples, rng)
        else:
            scores = entropy_scores(marg, units)
            if acquisition == "density":
                scores = density_scores(scores, sim, pool, beta)
        picked = select_batch(scores, budget, pool, sim, diversity, rng)
    shown = np.asarray(scores, dtype=np.float64).copy()
    shown[units.labelled] = np.nan
    return Suggestion(picked, units, shown, acquisition, unit)


def _candidate_traces(candidates, traces: Trajectories, units: Units) -> np.ndarray:
    try:
        idx = np.asarray(candidates)
        ok = idx.ndim == 1 and idx.size > 0 and (np.issubdtype(idx.dtype, np.integer))
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise InvalidConfigError(f"candidates: expected a non-empty list of trace indices, got "
                                 f"{candidates!r}")
    bad = idx[(idx < 0) | (idx >= traces.n_traces)]
    if bad.size:
        raise InvalidConfigError(f"candidates: trace {int(bad[0])} is outside 0..{traces.n_traces - 1}")
    if traces.x is not None:
        lab = np.add.reduceat((traces.x >= 0).astype(np.int64), traces.offsets[:-1]) > 0
        if units.kind == "trace" and np.any(lab[idx]):
            i = int(idx[np.argmax(lab[idx])])
            raise InvalidConfigError(f"candidates: trace {i} is already labelled")
    return np.isin(units.trace, idx)
