"""Data-driven starting points for variational AMM learning (Sec. 4.4.3 is silent on them).

Mean-field VI (Alg. 4.1) only climbs to the nearest local optimum of the ELBO, so where it
starts matters: on the sandwich task a random start ends well below the optimum that the
true labels lead to. The functions here build a start from the observable data alone:

1. :func:`window_features` -- for every step, the histogram of the states and actions seen
   in a window around it in the same trace. An intent shows as a place the agent heads for
   and lingers at (a goal), so steps of one intent share such histograms;
2. :func:`kmeans` -- seeded Lloyd iterations with k-means++ seeding on those features, one
   cluster per latent state;
3. :func:`align_to_labels` -- where the data carries labels, clusters are renamed to the
   labels they overlap most (Munkres) and labelled steps keep their labels;
4. :func:`posterior_from_labels` -- the hard assignment becomes Dirichlet parameters
   ``lambda = prior + counts(x)`` (the full conditional of Alg. 4.2, lines 3-5), which VI
   then refines.

:func:`kmeans_posterior` chains the four. Everything is a pure function of its arguments and
a seeded :class:`numpy.random.Generator`: the same seed gives the same start. No function
here sees the true labels of unlabelled steps.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.optimize import linear_sum_assignment

from .._validate import positive_int
from ..errors import InvalidConfigError, InvalidDataError
from .counts import sequence_counts
from .data import Trajectories
from .posterior import DirichletPosterior

__all__ = ["INITS", "DEFAULT_WINDOW", "window_features", "kmeans", "align_to_labels",
           "posterior_from_labels", "kmeans_posterior"]

INITS = ("random", "gibbs", "kmeans")
"""Initialisations :class:`adacorl.amm.AMMLearner` accepts as ``init``."""

DEFAULT_WINDOW = (0, 10)
"""``(back, ahead)`` steps of the feature window: the step itself and the 10 after it. The
window looks ahead because an intent is a goal: the places an agent is about to reach say
more about its intent than the ones it left (on the sandwich task a forward window of 10
gave a higher final ELBO than symmetric ones; see benchmarks/RESULTS.md)."""


def _check_window(window) -> tuple[int, int]:
    try:
        back, ahead = (int(w) for w in window)
    except (TypeError, ValueError):
        raise InvalidConfigError(
            f"window: expected a pair (back, ahead) of ints >= 0, got {window!r}") from None
    if back < 0 or ahead < 0 or (back, ahead) != tuple(window):
        raise InvalidConfigError(f"window: expected a pair (back, ahead) of ints >= 0, got {window!r}")
    return back, ahead


def window_features(data: Trajectories, n_states: int, n_actions: int,
                    window: tuple[int, int] = DEFAULT_WINDOW) -> np.ndarray:
    """Per-step windowed histograms, shape ``(T, S + A)``.

    Row ``t`` holds the relative frequencies of the states (first ``S`` columns) and of the
    actions (last ``A``) over steps ``t - back .. t + ahead`` of ``t``'s trace (clipped at the
    trace ends), so each half of a row sums to 1. Computed with cumulative sums per trace:
    ``O(T (S + A))`` whatever the window.
    """
    back, ahead = _check_window(window)
    S = positive_int("n_states", n_states)
    A = positive_int("n_actions", n_actions)
    if int(data.s.max()) >= S or int(data.a.max()) >= A:
        raise InvalidDataError(
            f"data: states/actions up to {int(data.s.max())}/{int(data.a.max())} do not fit "
            f"n_states = {S}, n_actions = {A}")
    T = data.n_steps
    onehot = np.zeros((T, S + A))
    onehot[np.arange(T), data.s] = 1.0
    onehot[np.arange(T), S + data.a] = 1.0
    # csum[j] = sum of rows < j, per trace: windows never cross a trace boundary.
    csum = np.zeros((T + 1, S + A))
    np.cumsum(onehot, axis=0, out=csum[1:])
    t = np.arange(T)
    trace = data.trace_index
    start, end = data.offsets[trace], data.offsets[trace + 1]
    lo = np.maximum(t - back, start)
    hi = np.minimum(t + ahead + 1, end)
    feats = (csum[hi] - csum[lo]) / (hi - lo)[:, None]
    return feats


def kmeans(features: np.ndarray, n_clusters: int, rng: np.random.Generator, *,
           n_restarts: int = 4, max_iter: int = 100) -> np.ndarray:
    """Hard clustering of ``features (T, D)`` into ``n_clusters``: labels ``(T,)`` in
    ``[0, n_clusters)``.

    Lloyd's algorithm from k-means++ seeds (Arthur & Vassilvitskii 2007), ``n_restarts`` times;
    the partition with the least within-cluster squared distance is kept. A cluster that
    empties is re-seeded at the point farthest from its centre, so every cluster is used
    whenever there are at least ``n_clusters`` distinct rows.
    """
    X = np.asarray(features, dtype=np.float64)
    if X.ndim != 2 or X.shape[0] == 0 or not np.all(np.isfinite(X)):
        raise InvalidDataError(f"features: expected a finite (T, D) array, got shape {X.shape}")
    K = positive_int("n_clusters", n_clusters)
    positive_int("n_restarts", n_restarts)
    positive_int("max_iter", max_iter)
    # Window histograms are mostly zeros (a window sees a few states of S): on a sparse copy
    # every distance and centre update costs O(nnz K) instead of O(T D K), and |x|^2 is
    # computed once, not per pass (issue 14: k-means dominated hybrid fits at |S| = 224).
    xx = np.einsum("td,td->t", X, X)
    if np.count_nonzero(X) < 0.25 * X.size:
        X = sparse.csr_matrix(X)
    best, best_cost = None, np.inf
    for _ in range(n_restarts):
        labels, cost = _lloyd(X, xx, K, rng, max_iter)
        if cost < best_cost:
            best, best_cost = labels, cost
    return best


def _sq_dist(X, xx: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Squared distances ``(T, K)`` of the rows of ``X`` (dense or CSR, ``|x|^2 = xx``) to
    the centres ``C (K, D)``."""
    d = xx[:, None] - 2.0 * np.asarray(X @ C.T) + np.einsum("kd,kd->k", C, C)[None, :]
    return np.maximum(d, 0.0)


def _row(X, j: int) -> np.ndarray:
    return X[j].toarray().ravel() if sparse.issparse(X) else X[j]


def _lloyd(X, xx: np.ndarray, K: int, rng: np.random.Generator, max_iter: int
           ) -> tuple[np.ndarray, float]:
    T = X.shape[0]
    centres = np.empty((K, X.shape[1]))
    centres[0] = _row(X, int(rng.integers(T)))
    d = _sq_dist(X, xx, centres[:1])[:, 0]
    for k in range(1, K):  # k-means++: the next seed with probability ~ squared distance
        total = d.sum()
        j = rng.integers(T) if total <= 0 else rng.choice(T, p=d / total)
        centres[k] = _row(X, int(j))
        d = np.minimum(d, _sq_dist(X, xx, centres[k:k + 1])[:, 0])
    labels = np.full(T, -1)
    steps = np.arange(T)
    for _ in range(max_iter):
        dist = _sq_dist(X, xx, centres)
        new = dist.argmin(1)
        if np.array_equal(new, labels):
            break
        labels = new
        # Every centre at once: the (K, T) membership matrix times X.
        member = sparse.csr_matrix((np.ones(T), (labels, steps)), shape=(K, T))
        sums = member @ X
        sums = sums.toarray() if sparse.issparse(sums) else np.asarray(sums)
        sizes = np.bincount(labels, minlength=K)
        for k in range(K):
            if sizes[k]:
                centres[k] = sums[k] / sizes[k]
            else:  # empty cluster: take the worst-served point
                far = int(dist[steps, labels].argmax())
                centres[k] = _row(X, far)
                labels[far] = k
    dist = _sq_dist(X, xx, centres)
    return labels, float(dist[steps, labels].sum())


def align_to_labels(clusters: np.ndarray, x: np.ndarray | None, n_latent: int) -> np.ndarray:
    """Rename ``clusters (T,)`` to latent states, keeping the known labels of ``x (T,)``.

    Clusters are matched one-to-one to latent states by the Munkres assignment that
    maximises their overlap with the labelled steps (``x >= 0``); then labelled steps take
    their label. Without labels the clusters are returned unchanged.
    """
    clusters = np.asarray(clusters, dtype=np.int64)
    if x is None or not np.any(np.asarray(x) >= 0):
        return clusters.copy()
    x = np.asarray(x, dtype=np.int64)
    known = x >= 0
    overlap = np.zeros((n_latent, n_latent))
    np.add.at(overlap, (clusters[known], x[known]), 1.0)
    rows, cols = linear_sum_assignment(-overlap)
    rename = np.empty(n_latent, dtype=np.int64)
    rename[rows] = cols
    out = rename[clusters]
    out[known] = x[known]
    return out


def posterior_from_labels(prior: DirichletPosterior, data: Trajectories,
                          x: np.ndarray) -> DirichletPosterior:
    """``lambda = prior + counts(x)`` for a complete flat latent sequence ``x (T,)``
    (values in ``[0, K)``), counted with the prior's shapes (PS4 tying included)."""
    x = np.asarray(x, dtype=np.int64)
    K = prior.n_latent
    if x.shape != (data.n_steps,) or x.min() < 0 or x.max() >= K:
        raise InvalidDataError(
            f"x: expected {data.n_steps} latent states in [0, {K}), got shape {x.shape}, "
            f"range [{x.min() if x.size else '-'}, {x.max() if x.size else '-'}]")
    counts = sequence_counts(data, x, {name: lam.shape for name, lam in prior.items()})
    return DirichletPosterior(**{name: lam + counts[name] for name, lam in prior.items()})


def kmeans_posterior(prior: DirichletPosterior, data: Trajectories, rng: np.random.Generator,
                     *, window: tuple[int, int] = DEFAULT_WINDOW,
                     n_restarts: int = 4) -> DirichletPosterior:
    """A VI start from k-means on windowed state/action histograms (see the module doc).

    Shapes follow ``prior`` (``K``, ``S``, ``A``, ``T_x`` tying). Labelled steps of ``data``
    keep their labels and name the clusters; unlabelled steps take their cluster's state.
    """
    feats = window_features(data, prior.n_states, prior.n_actions, window)
    clusters = kmeans(feats, prior.n_latent, rng, n_restarts=n_restarts)
    x = align_to_labels(clusters, data.x, prior.n_latent)
    return posterior_from_labels(prior, data, x)
