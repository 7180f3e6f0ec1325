"""Mean-field variational inference for the Bayesian AMM: the pure global pieces.

Alg. 4.1 with ``K = |X|`` (Sec. 4.4.3) alternates a local step (forward-backward on the
"tilde" parameters ``exp(E_q[ln theta])``, Eq. 4.8-4.17, done in Rust by
:func:`adacorl.amm.inference.forward_backward`) and the global step here:

* :func:`global_update` -- ``lambda = prior + expected counts`` for every Dirichlet row
  (Eq. 4.29 for ``T_x``; ``b_x`` and ``pi`` alike, Eq. 4.22-4.24), or a constrained row
  solver (CVI, Eq. 4.34) plugged in through ``row_solver``;
* :func:`elbo` -- ``sum_i ln Z_i(tilde) - sum_rows KL(Dir(lambda) || Dir(prior))``. This is
  Eq. 4.6 evaluated at the optimal local factor ``q(x) = p(x | data, tilde) `` (Eq. 4.8):
  ``E_q[ln p(x, data | theta)] + H[q(x)] = ln Z(tilde)``, and the global factors contribute
  ``-KL(q(theta) || p(theta))``.

Evaluated right after each local step, this ELBO never decreases over the iterations: the
local step is the exact coordinate maximiser for ``q(x)`` and the closed-form update is the
exact maximiser for each Dirichlet row (Eq. 4.28).
"""

from __future__ import annotations

from typing import Any, Callable, Mapping

import numpy as np
from scipy.special import digamma, gammaln

from .._validate import positive_int
from ..errors import InvalidConfigError, InvalidDataError, InvalidModelError
from .data import Trajectories
from .posterior import PARAM_NAMES, DirichletPosterior

__all__ = ["RowSolver", "global_update", "elbo", "kl_dirichlet", "kl_divergence", "as_arrays",
           "resolve_T_s"]

RowSolver = Callable[[str, np.ndarray, np.ndarray], "np.ndarray | None"]
"""``row_solver(param_name, prior_rows, counts_rows) -> lambda_rows | None``.

``param_name`` is ``"b_x"``, ``"T_x"`` or ``"pi"``; ``prior_rows`` and ``counts_rows`` are
float arrays of shape ``(n_rows, n_outcomes)``: the parameter reshaped row-major so that
row ``r`` is ``np.unravel_index(r, shape[:-1])`` -- ``b_x`` has 1 row of ``K``, ``T_x`` has
``Kx*Sx*Ax`` rows of ``K`` (indexed ``(x, s, a)``), ``pi`` has ``K*S`` rows of ``A`` (indexed
``(x, s)``). It returns the new Dirichlet parameters of every row (same shape, finite, > 0),
or ``None`` for "no constraint on this parameter" (the closed form is used). To keep the ELBO
monotone it should maximise the row objective of Eq. 4.19 over its feasible set.
"""


def as_arrays(counts: Any) -> dict[str, np.ndarray]:
    """``{"b_x", "T_x", "pi"} -> array`` from a mapping or any object with those attributes
    (``ExpectedCounts``, :class:`DirichletPosterior`)."""
    out = {}
    for name in PARAM_NAMES:
        value = counts[name] if isinstance(counts, Mapping) else getattr(counts, name, None)
        if value is None:
            raise InvalidModelError(f"counts: missing the {name!r} counts")
        out[name] = np.asarray(value, dtype=np.float64)
    return out


def kl_dirichlet(lam: np.ndarray, prior: np.ndarray) -> np.ndarray:
    """``KL(Dir(lam) || Dir(prior))`` for every row (last axis = outcomes).

    ``lam`` and ``prior`` broadcast against each other; returns shape ``broadcast[:-1]``.
    ``KL = ln G(l0) - sum ln G(l) - ln G(p0) + sum ln G(p) + sum (l - p)(psi(l) - psi(l0))``.
    """
    lam = np.asarray(lam, dtype=np.float64)
    prior = np.asarray(prior, dtype=np.float64)
    lam, prior = np.broadcast_arrays(lam, prior)
    l0 = lam.sum(axis=-1)
    p0 = prior.sum(axis=-1)
    return (gammaln(l0) - gammaln(lam).sum(axis=-1) - gammaln(p0) + gammaln(prior).sum(axis=-1)
            + ((lam - prior) * (digamma(lam) - digamma(l0)[..., None])).sum(axis=-1))


def kl_divergence(posterior: DirichletPosterior, prior: DirichletPosterior) -> float:
    """``sum over all rows of b_x, T_x, pi of KL(Dir(lambda) || Dir(prior))``.

    Same value as :func:`kl_dirichlet` summed, written as
    ``ln B(prior) - ln B(lambda) + sum (lambda - prior) E_q[ln theta]`` so that the digammas
    (shared with the local step) and the prior's ``ln B`` are computed once per object.
    """
    _check_same_shapes(posterior, prior, "posterior")
    e_log, lb, lb0 = posterior.expected_log(), posterior.log_beta(), prior.log_beta()
    total = 0.0
    for name, lam in posterior.items():
        total += float(np.sum(lb0[name]) - np.sum(lb[name])
                       + np.sum((lam - getattr(prior, name)) * e_log[name]))
    return total


def elbo(log_normalizer: np.ndarray | float, posterior: DirichletPosterior,
         prior: DirichletPosterior) -> float:
    """ELBO = ``sum(log_normalizer) - KL(posterior || prior)``.

    ``log_normalizer`` holds ``ln Z_i`` of every trace's local factor computed on
    ``posterior``'s tilde parameters (shape ``(I,)``, or their sum).
    """
    return float(np.sum(log_normalizer)) - kl_divergence(posterior, prior)


def global_update(prior: DirichletPosterior, counts: Any,
                  row_solver: RowSolver | None = None) -> DirichletPosterior:
    """The global variational step: ``lambda = prior + counts`` row-wise (Eq. 4.29).

    ``counts`` holds expected sufficient statistics with the prior's shapes (``b_x (K,)``,
    ``T_x (Kx, Sx, Ax, K)`` pooled over tied axes, ``pi (K, S, A)``), as a mapping or an
    object with those attributes (e.g. ``ExpectedCounts`` from forward-backward). With
    ``row_solver`` (see :data:`RowSolver`), each parameter's rows come from the solver
    instead, unless it returns ``None`` for that parameter.
    """
    arrays = as_arrays(counts)
    new = {}
    for name, lam0 in prior.items():
        u = arrays[name]
        if u.shape != lam0.shape:
            raise InvalidModelError(f"counts: {name} has shape {u.shape}, prior has {lam0.shape}")
        if not np.all(np.isfinite(u)) or np.any(u < -1e-9):
            raise InvalidModelError(f"counts: {name} has non-finite or negative entries")
        u = np.maximum(u, 0.0)  # expected counts may be -1e-16 after float cancellation
        lam = None
        if row_solver is not None:
            n_out = lam0.shape[-1]
            rows = row_solver(name, lam0.reshape(-1, n_out).copy(), u.reshape(-1, n_out).copy())
            if rows is not None:
                lam = _check_solver_rows(name, rows, (lam0.size // n_out, n_out)).reshape(lam0.shape)
        new[name] = lam0 + u if lam is None else lam
    return DirichletPosterior(**new)


def _check_solver_rows(name: str, rows: Any, shape: tuple[int, int]) -> np.ndarray:
    arr = np.asarray(rows, dtype=np.float64)
    if arr.shape != shape:
        raise InvalidConfigError(
            f"row_solver: returned shape {arr.shape} for {name}, expected {shape}"
        )
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InvalidConfigError(
            f"row_solver: returned non-finite or non-positive Dirichlet parameters for {name}"
        )
    return arr


def _check_same_shapes(a: DirichletPosterior, b: DirichletPosterior, what: str) -> None:
    for name, lam in a.items():
        other = getattr(b, name)
        if lam.shape != other.shape:
            raise InvalidModelError(f"{what}: {name} has shape {lam.shape}, prior has {other.shape}")


def resolve_T_s(data: Any, T_s: Any, n_states: Any, n_actions: Any) -> Any:
    """``T_s`` as given, or (``T_s=None``) a uniform placeholder of shape ``(n_states,
    n_actions, n_states)``; sizes given beside a ``T_s`` must agree with it."""
    if T_s is not None:
        shape = np.shape(T_s)
        for name, v, k in (("n_states", n_states, 0), ("n_actions", n_actions, 1)):
            if v is not None and len(shape) == 3 and positive_int(name, v) != shape[k]:
                raise InvalidConfigError(f"{name}: {v} disagrees with T_s of shape {shape}")
        return T_s
    if not isinstance(data, Trajectories):
        raise InvalidDataError(f"data: expected adacorl.amm.Trajectories, got {type(data).__name__}")
    if n_states is None or n_actions is None:
        missing = "n_states" if n_states is None else "n_actions"
        raise InvalidConfigError(f"{missing}: fit without T_s needs the sizes n_states and "
                                 "n_actions")
    S, A = positive_int("n_states", n_states), positive_int("n_actions", n_actions)
    if int(data.s.max()) >= S:
        raise InvalidDataError(f"s: state {int(data.s.max())} in data is outside n_states = {S}")
    if int(data.a.max()) >= A:
        raise InvalidDataError(f"a: action {int(data.a.max())} in data is outside "
                               f"n_actions = {A}")
    return np.full((S, A, S), 1.0 / S)
