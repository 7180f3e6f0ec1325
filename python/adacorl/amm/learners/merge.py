"""Merge moves for the iAMM (after Hughes, Kim & Sudderth, AISTATS 2015).

VI leaves duplicated states (one true state split over several truncation slots) as a local
optimum. Each round ranks pairs of occupied states by the distance of their mean policies,
folds one into the other's expected counts, takes one global and one local step, and keeps
the first merge that raises the ELBO; VI then resumes from it. The ELBO never decreases.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..estep import LocalStep
from ..posterior import DirichletPosterior
from ..priors import PriorFamily
from ..vi import RowSolver

__all__ = ["VIRun", "merge_counts", "merge_states"]


@dataclass
class VIRun:
    """One VI run: the final ``posterior``, the ELBO of every iteration, whether it met
    ``tol``, and the prior ``family`` it ran with (the iAMM's ``beta*`` is part of it)."""

    posterior: DirichletPosterior
    elbos: list[float]
    converged: bool
    family: PriorFamily


def merge_counts(counts: dict[str, np.ndarray], j: int, k: int) -> dict[str, np.ndarray]:
    """Counts with latent state ``k`` folded into ``j`` (rows and outcomes), ``k`` emptied."""
    out = {}
    for name, u in counts.items():
        u = u.copy()
        axes = [0] if name != "T_x" else ([0] if u.shape[0] > 1 else []) + [3]
        for ax in axes:
            src = [slice(None)] * u.ndim
            dst = [slice(None)] * u.ndim
            src[ax], dst[ax] = k, j
            u[tuple(dst)] += u[tuple(src)]
            u[tuple(src)] = 0.0
        out[name] = u
    return out


def merge_states(run: VIRun, plan: LocalStep, solver: RowSolver | None, log_ts: float,
                 resume: Callable[[VIRun], VIRun], max_rounds: int = 10,
                 max_tries: int = 15) -> VIRun:
    """Try merge moves after ``run`` (module doc); ``resume(run)`` continues VI from an
    accepted merge (its first ELBO repeats the merge's). Returns the run with every accepted
    merge and the VI that followed, ELBOs appended."""
    elbos = list(run.elbos)
    lam, family, converged = run.posterior, run.family, run.converged
    for _ in range(max_rounds):
        local = plan(family.expected_log(lam))
        occ = local.counts["pi"].sum(axis=(1, 2))
        live = np.flatnonzero(occ >= 1e-3 * occ.sum())
        mean_pi = lam.pi / lam.pi.sum(axis=-1, keepdims=True)
        w = local.counts["pi"].sum(axis=2)  # (K, S) expected visits
        pairs = sorted(
            ((float(np.sum((w[j] + w[k]) * np.abs(mean_pi[j] - mean_pi[k]).sum(-1))), int(j), int(k))
             for a, j in enumerate(live) for k in live[a + 1:]),
        )[:max_tries]
        accepted = None
        for _, j, k in pairs:
            keep, drop = (j, k) if occ[j] >= occ[k] else (k, j)
            trial = copy.deepcopy(family)
            lam_try = trial.update(lam, merge_counts(local.counts, keep, drop), solver)
            value = trial.elbo(plan(trial.expected_log(lam_try)).log_z + log_ts, lam_try)
            if value > elbos[-1]:
                accepted = (trial, lam_try)
                break
        if accepted is None:
            break
        more = resume(VIRun(accepted[1], [], False, accepted[0]))
        lam, family, converged = more.posterior, more.family, more.converged
        elbos.extend(more.elbos)
    return VIRun(lam, elbos, converged, family)
