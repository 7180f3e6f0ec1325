"""CVI's fast solver: primal active-set Newton for many Dirichlet rows at once (Eq. 4.34).

Rows that share ``n`` and the numbers of constraints are solved together (each row may carry
its own ``A_eq``, ``A_in``: the rows of every :class:`~adacorl.amm.constraints.RowGroup` with
the same sizes form one batch) in one call of the Rust kernel ``_core.amm_cvi_solve_rows``
(``crates/core/src/amm/cvi.rs``), rayon over rows: every row runs its own iterations with no
per-iteration array passes, a few microseconds a row instead of ~2 ms for an SLSQP call (the
numpy version of this method, which ran all rows in lockstep over masks, cost ~25 ms a call
on the 6,720 rows of the Overcooked hybrid fit; issue 14).

Per row (variables ``lambda``; constraints linear and homogeneous in ``lambda``):

* Working set ``W``: the equalities and the inequalities held active. Each iteration solves the
  Newton KKT system of ``max L`` on ``W``,
  ``[[Q, M_W^T], [M_W, delta I]] [d; nu] = [-grad L; -M_W lambda]``,
  where ``grad L = H (e - lambda)`` (DESIGN.md) and ``Q`` is the analytic Hessian of ``L``
  (thesis Eq. 4.34-4.36 give the objective and its natural derivatives; the Euclidean ones
  follow from ``H = grad^2 lnB``), ``Q = diag(psi''(lambda) (e - lambda) - psi'(lambda)) +
  (psi'(s) - psi''(s) (E - s)) 11^T`` (``s = sum lambda``, ``E = sum e``), plus the diagonal
  term ``(g + M_W^T nu) / lambda`` (``nu`` the last multipliers): the curvature of Newton's
  method in ``log lambda``, which makes far-away steps multiplicative (the objective behaves
  like ``-e_k / lambda_k`` near 0) and vanishes at a KKT point. ``Q`` is diagonal plus rank one, so the
  system is solved by Sherman-Morrison and an ``m x m`` Schur complement. ``L`` is not
  concave everywhere (it is ``-KL`` in the second argument of a Bregman divergence), so rows
  where that direction is not an ascent direction of negative curvature use the always
  negative definite part instead: ``-H`` plus the negative parts of the ``psi''`` terms.
* Step: ratio test against the inactive inequalities and a trust region on ``lambda > 0`` (no
  entry moves by more than a factor 4; the optimum is strictly positive since
  ``grad L_k -> +inf`` as ``lambda_k -> 0``), then Armijo backtracking on ``L``; a blocking
  inequality joins ``W``.
* At a stationary point of ``W`` (``||g + M_W^T nu|| = ||Q d||`` small): drop the inequality
  with the most negative multiplier, or stop when all are ``>= 0`` (a KKT point).

The caller (:class:`adacorl.amm.cvi.solver.CVIRowSolver`) checks every answer (KKT residual,
feasibility, ``L`` not below the warm start) and hands rows that fail to SLSQP, the reference
solver.
"""

from __future__ import annotations

import numpy as np

from ... import _core
from ...errors import InvalidConfigError
from .problem import per_row, row_arrays

__all__ = ["solve_rows", "segment_start"]


def solve_rows(e: np.ndarray, A_eq: np.ndarray, A_in: np.ndarray, lam0: np.ndarray,
               max_iter: int = 100, rtol: float = 1e-11) -> tuple[np.ndarray, np.ndarray, int]:
    """Maximise ``L(lambda; e_b)`` for every row ``b`` from the feasible start ``lam0``.

    ``e``, ``lam0``: ``(B, n)``, finite and > 0; ``A_eq``: ``(m_eq, n)`` shared or ``(B,
    m_eq, n)`` per row, ``A_in`` likewise (rows of different constraint groups with the same
    sizes are solved together). Returns ``(lambda (B, n), converged (B,) bool,
    iterations)``, ``iterations`` being the slowest row's plus one (at most ``max_iter``).
    ``L`` never decreases along the way (beyond rounding, in the final polish steps). Bad
    input raises :class:`~adacorl.errors.AdacorlError` naming the argument.
    """
    e, A_eq, A_in = row_arrays(e, A_eq, A_in)
    try:
        lam0 = np.ascontiguousarray(lam0, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidConfigError(f"lam0: cannot be read as a float array ({exc})") from None
    return _core.amm_cvi_solve_rows(e, A_eq, A_in, lam0, max_iter, rtol)


def segment_start(e: np.ndarray, A_eq: np.ndarray, A_in: np.ndarray,
                  interior: np.ndarray, shrink: float = 0.999) -> np.ndarray:
    """A feasible start per row: ``E * theta`` with ``theta`` the feasible point nearest to
    ``e / E`` on the segment towards the strictly feasible ``interior`` (``(n,)`` or
    ``(B, n)``; the feasible set is convex), pulled ``1 - shrink`` further inside; ``(B, n)``.
    ``A_eq``, ``A_in`` as in :func:`solve_rows`."""
    B, n = e.shape
    A_eq, A_in = per_row(A_eq, B, n), per_row(A_in, B, n)
    E = e.sum(axis=1, keepdims=True)
    c = np.broadcast_to(interior, (B, n))
    d = e / E - c  # theta(t) = c + t d, t in [0, 1]
    t = np.ones(B)
    if A_in.shape[1]:
        c0, cd = np.einsum("bn,bmn->bm", c, A_in), np.einsum("bn,bmn->bm", d, A_in)
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(cd < 0, -c0 / cd, np.inf)
        t = np.minimum(t, r.min(axis=1))
    if A_eq.shape[1]:
        off = np.abs(np.einsum("bn,bmn->bm", d, A_eq)).max(axis=1)
        t = np.where(off > 1e-12 * (1.0 + np.abs(A_eq).max(axis=(1, 2))), 0.0, t)
    t = np.clip(t * shrink, 0.0, 1.0)
    return E * (c + t[:, None] * d)
