"""Acquisition functions: how much labelling a unit would tell the learner (pure functions).

Every function scores ``n`` units (:class:`~.units.Units`) of one dataset from the fitted
posterior's arrays; higher is more worth labelling. Shapes: ``K`` latent states, ``T`` flat
steps, ``R = Kx * Sx * Ax`` rows of ``T_x`` (PS4 tying keeps size-1 axes).

* :func:`entropy_scores` -- the posterior entropy of the unit's latent path,
  ``H[q(x_U)]`` in nats, exact by the chain rule over :mod:`.marginals`;
* :func:`eig_scores` -- the expected information gain on ``T_x`` of labelling ``U``:
  ``E_{y ~ q(x_U)} KL(Dir(lambda - u_U + n_U(y)) || Dir(lambda))`` summed over the rows of
  ``T_x``, where ``lambda`` is the fitted Dirichlet posterior of ``T_x`` (Eq. 4.26),
  ``u_U`` the unit's expected transition counts under ``q`` (Eq. 4.16-4.17 restricted to
  the transitions inside ``U``) and ``n_U(y)`` its counts if its labels were ``y``: the
  posterior one global step (Eq. 4.29) would reach with ``U`` labelled, the rest of the
  data held at its expected counts. ``E_y`` runs over ``n_samples`` exact draws of
  ``q(x)`` (forward filtering, backward sampling, Rust), so it is an unbiased Monte Carlo
  estimate; ``n_samples`` sets its error (tests check it against enumeration);
* :func:`density_scores` -- information density (Settles & Craven, EMNLP 2008):
  ``base(U) * (mean_{U'} sim(U, U'))**beta``, the base score weighted by how typical the
  unit is of the pool, ``sim`` the cosine similarity of :func:`unit_features`.

Nothing here reads the true labels of unlabelled steps.
"""

from __future__ import annotations

import numpy as np

from ..data import Trajectories
from ..inference import ffbs
from ..vi import kl_dirichlet
from .marginals import Marginals, step_entropies
from .units import Units

__all__ = ["ACQUISITIONS", "entropy_scores", "eig_scores", "unit_features", "similarity",
           "density_scores", "tx_row_index"]

ACQUISITIONS = ("entropy", "eig", "density", "random")
"""Acquisitions :func:`adacorl.amm.active.suggest` accepts."""

_FLOOR = 1e-6  # least Dirichlet parameter of a hypothetical row (a constrained row may hold
# less mass than the unit's expected counts; its parameters stay > 0)


def entropy_scores(marg: Marginals, units: Units) -> np.ndarray:
    """``H[q(x_U)] = H(x_start) + sum_{t=start}^{end-2} H(x_{t+1} | x_t)`` per unit, ``(n,)``."""
    h_marg, h_next = step_entropies(marg)
    csum = np.concatenate([[0.0], np.cumsum(h_next)])
    inner = csum[units.end - 1] - csum[units.start]
    return np.maximum(h_marg[units.start] + inner, 0.0)


def tx_row_index(data: Trajectories, tx_shape: tuple[int, ...]) -> np.ndarray:
    """Row of ``T_x`` (flattened over ``(Kx, Sx, Ax)``) used by a transition from step ``t``
    in latent state ``j``: shape ``(T, K)`` (equal columns when ``T_x`` does not depend on x)."""
    Kx, Sx, Ax, K = tx_shape
    j = np.arange(K) if Kx > 1 else np.zeros(K, dtype=np.int64)
    s = data.s if Sx > 1 else np.zeros_like(data.s)
    a = data.a if Ax > 1 else np.zeros_like(data.a)
    return (j[None, :] * Sx + s[:, None]) * Ax + a[:, None]


def eig_scores(data: Trajectories, marg: Marginals, lam_T_x: np.ndarray,
               log_params: tuple[np.ndarray, np.ndarray, np.ndarray], units: Units,
               n_samples: int, rng: np.random.Generator) -> np.ndarray:
    """Monte Carlo expected information gain on ``T_x`` per unit, ``(n,)`` (module doc).

    ``lam_T_x (Kx, Sx, Ax, K)``: the fitted Dirichlet parameters of ``T_x``; ``log_params``:
    ``(log_b_x (K,), log_T_x, log_pi (K, S, A))`` of ``q(x)``; ``marg``: its marginals."""
    lam = np.asarray(lam_T_x, dtype=np.float64)
    K = lam.shape[3]
    flat = lam.reshape(-1, K)
    rows = tx_row_index(data, lam.shape)  # (T, K)
    seeds = rng.integers(0, 2**63 - 1, size=n_samples)
    paths = np.stack([ffbs(data, *log_params, int(sd)) for sd in seeds])  # (n_samples, T)
    out = np.zeros(units.n)
    for u in range(units.n):
        t = np.arange(units.start[u], units.end[u] - 1)  # transitions inside the unit
        if t.size == 0:
            continue
        local, inv = np.unique(rows[t], return_inverse=True)
        inv = inv.reshape(t.size, K)
        m = local.size
        ubar = np.zeros((m, K))
        np.add.at(ubar, inv, marg.xi[t])  # xi[t] (n_t, K, K): row inv[t, j], column k
        y0, y1 = paths[:, t], paths[:, t + 1]  # (n_samples, n_t)
        hit = np.zeros((n_samples, m, K))
        r = inv[np.arange(t.size)[None, :], y0]  # local row of each sampled transition
        np.add.at(hit, (np.arange(n_samples)[:, None], r, y1), 1.0)
        base = flat[local]
        new = np.maximum(base[None] - ubar[None] + hit, _FLOOR)
        out[u] = float(kl_dirichlet(new, base[None]).sum(axis=1).mean())
    return out


def unit_features(data: Trajectories, units: Units, n_states: int, n_actions: int) -> np.ndarray:
    """Observable features of each unit, ``(n, S + A)``: the relative frequencies of its
    states (first ``S`` columns) and of its actions (last ``A``)."""
    F = np.zeros((units.n, n_states + n_actions))
    who = units.step_unit(data.n_steps)
    np.add.at(F, (who, data.s), 1.0)
    np.add.at(F, (who, n_states + data.a), 1.0)
    return F / units.lengths[:, None]


def similarity(features: np.ndarray) -> np.ndarray:
    """Cosine similarity of the rows of ``features (n, d)``: ``(n, n)``, in [0, 1] for
    non-negative features."""
    norm = np.linalg.norm(features, axis=1)
    unit = features / np.where(norm > 0, norm, 1.0)[:, None]
    return np.clip(unit @ unit.T, 0.0, 1.0)


def density_scores(base: np.ndarray, sim: np.ndarray, pool: np.ndarray,
                   beta: float = 1.0) -> np.ndarray:
    """Information density ``base * (mean_{U' in pool, U' != U} sim(U, U'))**beta``, ``(n,)``;
    ``pool (n,)`` bool marks the unlabelled units the mean runs over (a unit alone in the pool
    has density 1)."""
    pool = np.asarray(pool, dtype=bool)
    s = sim[:, pool]
    n_other = pool.sum() - pool.astype(np.int64)  # a unit in the pool leaves itself out
    tot = s.sum(axis=1) - np.where(pool, np.diag(sim), 0.0)
    dens = np.where(n_other > 0, tot / np.maximum(n_other, 1), 1.0)
    return base * dens ** beta
