"""The CVI row problem (thesis Eq. 4.34), written once: objective, derivatives, feasibility.

For one Dirichlet row with posterior ``Dir(lambda)`` and ``e = prior + expected counts``:

    max_lambda  L(lambda; e) = (e - lambda) . grad lnB(lambda) + lnB(lambda)
    subject to  A_eq theta = 0,  A_in theta >= 0,  theta = lambda / sum(lambda),

with ``lnB(lambda) = sum lnGamma(lambda_k) - lnGamma(sum lambda)``. Up to a constant
``L = -KL(Dir(lambda) || Dir(e))``: it peaks at ``lambda = e`` (the closed form, Eq. 4.29).
The constraints (C1-C4, :mod:`adacorl.amm.constraints`) are linear and homogeneous in
``lambda``, so they hold for ``lambda`` iff they hold for ``theta``.

Here: ``L`` and its gradient (DESIGN.md: ``grad L = H (e - lambda)``), the Fisher matrix
``H``, fast polygammas, the violation of a row (``theta`` units), the LP that finds a
strictly feasible point (the infeasibility check and the solvers' start), the KKT check
every solver's answer must pass, and the acceptance limits :data:`FEAS_TOL` and
:data:`SUM_MAX`.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog
from scipy.special import digamma, gammaln

from ... import _core
from ...errors import InfeasibleConstraintsError, InvalidConfigError
from ..constraints import CompiledConstraints, RowGroup

__all__ = [
    "FEAS_TOL", "SUM_MAX", "trigamma_tetragamma", "row_objective", "row_gradient",
    "per_row", "row_arrays", "violation", "lp_center", "check_feasible", "kkt_residual",
    "kkt_residual_rows",
]

FEAS_TOL = 1e-9
"""Largest constraint violation, in ``theta`` units, accepted from an optimiser."""

SUM_MAX = 1e12
"""Largest ``sum(lambda)`` accepted from an optimiser: beyond it ``lnGamma`` differences lose
the precision the objective needs (a run that ends there has diverged; it is restarted)."""

# Bernoulli numbers B_2 .. B_14 of the asymptotic series of psi' and psi''
_BERNOULLI = (1 / 6, -1 / 30, 1 / 42, -1 / 30, 5 / 66, -691 / 2730, 7 / 6)
_SHIFT = 10.0


# --------------------------------------------------------------------------- objective
def trigamma_tetragamma(x, second: bool = True):
    """``psi'(x)`` and (``second``) ``psi''(x)`` for ``x > 0``, elementwise.

    The recurrences ``psi'(x) = psi'(x + 1) + 1/x^2``, ``psi''(x) = psi''(x + 1) - 2/x^3``
    carry ``x`` to at least 10, where the asymptotic series with Bernoulli numbers up to
    ``B_14`` is exact to rounding (relative error below 2e-15 for ``psi'``, 2e-14 for
    ``psi''`` over 1e-10 .. 1e13, against scipy's Hurwitz zeta). Six times faster than
    ``scipy.special.zeta(2, x)`` and ``zeta(3, x)`` together on the solvers' arrays.
    """
    y = np.array(x, dtype=np.float64)
    t1 = np.zeros(y.shape)
    t2 = np.zeros(y.shape) if second else None
    small = y < _SHIFT
    while small.any():
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            inv = 1.0 / np.where(small, y, np.inf)
            inv2 = inv * inv
            t1 += inv2
            if second:
                t2 -= 2.0 * inv2 * inv
        y = np.where(small, y + 1.0, y)
        small = y < _SHIFT
    inv = 1.0 / y
    inv2 = inv * inv
    s1 = np.zeros(y.shape)
    s2 = np.zeros(y.shape)
    for k in range(len(_BERNOULLI), 0, -1):
        s1 = s1 * inv2 + _BERNOULLI[k - 1]
        if second:
            s2 = s2 * inv2 + _BERNOULLI[k - 1] * (2 * k + 1)
    t1 += inv + 0.5 * inv2 + inv2 * inv * s1
    if not second:
        return t1
    t2 += -inv2 - inv2 * inv - inv2 * inv2 * s2
    return t1, t2


def _trigamma(x):
    return trigamma_tetragamma(x, second=False)


def row_objective(lam: np.ndarray, e: np.ndarray) -> np.ndarray:
    """``L(lambda; e)`` of Eq. 4.34 (without its constant); ``(..., n) -> (...)``, ``lam > 0``."""
    lam = np.asarray(lam, dtype=np.float64)
    s = lam.sum(axis=-1)
    return (((np.asarray(e) - lam) * (digamma(lam) - digamma(s)[..., None])).sum(axis=-1)
            + gammaln(lam).sum(axis=-1) - gammaln(s))


def row_gradient(lam: np.ndarray, e: np.ndarray) -> np.ndarray:
    """``grad L = H (e - lambda)``, ``H = diag(psi'(lambda)) - psi'(sum lambda) 11^T``
    (DESIGN.md); ``(..., n) -> (..., n)``."""
    lam = np.asarray(lam, dtype=np.float64)
    d = np.asarray(e) - lam
    return _trigamma(lam) * d - (_trigamma(lam.sum(axis=-1)) * d.sum(axis=-1))[..., None]


# --------------------------------------------------------------------------- feasibility
def per_row(A: np.ndarray, B: int, n: int) -> np.ndarray:
    """Constraints ``(m, n)`` shared by ``B`` rows, or ``(B, m, n)`` per row -> ``(B, m, n)``."""
    A = np.asarray(A, dtype=np.float64)
    if A.ndim == 3:
        return A
    A = A.reshape(-1, n)
    return np.broadcast_to(A[None], (B, A.shape[0], n))


def row_arrays(e: np.ndarray, A_eq: np.ndarray, A_in: np.ndarray) -> tuple[np.ndarray, ...]:
    """``e (B, n)`` and the constraints per row, ``(B, m, n)``, as the Rust kernels read them
    (C-contiguous float64; shared ``(m, n)`` constraints are broadcast to every row)."""
    try:
        e = np.ascontiguousarray(e, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidConfigError(f"e: cannot be read as a float array ({exc})") from None
    if e.ndim != 2:
        raise InvalidConfigError(f"e: expected rows of shape (B, n), got shape {e.shape}")
    B, n = e.shape
    out = [e]
    for name, A in (("A_eq", A_eq), ("A_in", A_in)):
        try:
            A = np.asarray(A, dtype=np.float64)
            if A.ndim != 3:
                A = A.reshape(-1, n)
        except (TypeError, ValueError) as exc:
            raise InvalidConfigError(f"{name}: cannot be read as (m, {n}) or (B, m, {n}) "
                                     f"constraints ({exc})") from None
        out.append(np.ascontiguousarray(per_row(A, B, n)))
    return tuple(out)


def violation(theta: np.ndarray, A_eq: np.ndarray, A_in: np.ndarray) -> np.ndarray:
    """Largest violation per row of ``theta (B, n)`` (0 when feasible); the constraints are
    shared ``(m, n)`` or per row ``(B, m, n)``."""
    B, n = theta.shape
    v = np.zeros(B)
    if np.ndim(A_eq) == 2 and np.ndim(A_in) == 2:  # shared: one matrix product each
        if A_eq.shape[0]:
            v = np.maximum(v, np.abs(theta @ A_eq.T).max(axis=1))
        if A_in.shape[0]:
            v = np.maximum(v, (-(theta @ A_in.T)).max(axis=1))
        return v
    A_eq, A_in = per_row(A_eq, B, n), per_row(A_in, B, n)
    if A_eq.shape[1]:
        v = np.maximum(v, np.abs(np.einsum("bn,bmn->bm", theta, A_eq)).max(axis=1))
    if A_in.shape[1]:
        v = np.maximum(v, (-np.einsum("bn,bmn->bm", theta, A_in)).max(axis=1))
    return v


def lp_center(A_eq: np.ndarray, A_in: np.ndarray, n: int, *,
              slacks: bool = False) -> tuple[float, np.ndarray]:
    """LP (scipy ``linprog``): ``max t`` over ``theta`` in the simplex with ``A_eq theta = 0``,
    ``theta_k >= t`` and ``A_in theta >= 0`` (``slacks=False``) or, with ``slacks=True``,
    ``a_i . theta / |a_i|_1 >= t`` (a point every inequality's face is away from, so a start
    on the segment from it can move).

    Returns ``(t*, theta* (n,))``; the constraints admit a Dirichlet mean (every entry > 0)
    iff ``t* > 0`` (``slacks=False``). ``(-1, uniform)`` when the LP itself is infeasible.
    """
    A_eq = np.asarray(A_eq, dtype=np.float64).reshape(-1, n)
    A_in = np.asarray(A_in, dtype=np.float64).reshape(-1, n)
    ub = [np.hstack([-np.eye(n), np.ones((n, 1))])]
    if slacks:
        an = A_in / np.maximum(np.abs(A_in).sum(axis=1, keepdims=True), 1e-300)
        ub.append(np.hstack([-an, np.ones((an.shape[0], 1))]))
    elif A_in.shape[0]:
        ub.append(np.hstack([-A_in, np.zeros((A_in.shape[0], 1))]))
    A_ub = np.vstack(ub)
    A_e = np.vstack([np.append(np.ones(n), 0.0)[None, :],
                     np.hstack([A_eq, np.zeros((A_eq.shape[0], 1))])])
    b_e = np.zeros(A_e.shape[0])
    b_e[0] = 1.0
    c = np.zeros(n + 1)
    c[-1] = -1.0
    res = linprog(c, A_ub=A_ub, b_ub=np.zeros(A_ub.shape[0]), A_eq=A_e, b_eq=b_e,
                  bounds=[(0.0, 1.0)] * (n + 1), method="highs")
    if res.status != 0:
        return -1.0, np.full(n, 1.0 / n)
    return float(res.x[-1]), np.asarray(res.x[:n])


def _feasible(A_eq: np.ndarray, A_in: np.ndarray, n: int) -> bool:
    return lp_center(A_eq, A_in, n)[0] > 1e-12


def _row_name(group: RowGroup, row: np.ndarray, shape: tuple[int, ...]) -> str:
    axes = ("x", "s", "a") if group.param == "T_x" else ("x", "s")
    parts = [f"{ax}={'*' if shape[k] == 1 and group.param == 'T_x' else int(row[k])}"
             for k, ax in enumerate(axes)]
    return f"{group.param}[{', '.join(parts)}]"


def check_feasible(compiled: CompiledConstraints) -> dict[tuple[str, int], np.ndarray]:
    """Reject constraint sets no Dirichlet mean can satisfy, before any optimisation.

    One LP (:func:`lp_center`) per distinct row structure. On failure a deletion filter finds
    a minimal conflicting subset, and :class:`InfeasibleConstraintsError` names the row and
    those constraints. Returns a strictly positive feasible ``theta`` per group (key
    ``(param, group index)``), the fallback start of the optimisers.
    """
    out = {}
    for param, groups in compiled.groups.items():
        for gi, g in enumerate(groups):
            n = g.A_eq.shape[1]
            t, theta = lp_center(g.A_eq, g.A_in, n)
            if t > 1e-12:
                out[(param, gi)] = theta
                continue
            keep = list(range(len(g.labels)))
            n_eq = g.A_eq.shape[0]
            for k in list(keep):  # deletion filter: drop k if the rest stays infeasible
                trial = [m for m in keep if m != k]
                eq = g.A_eq[[m for m in trial if m < n_eq]].reshape(-1, n)
                ineq = g.A_in[[m - n_eq for m in trial if m >= n_eq]].reshape(-1, n)
                if not _feasible(eq, ineq, n):
                    keep = trial
            rows = g.rows
            where = _row_name(g, rows[0], compiled.shapes[param])
            more = f" (and {rows.shape[0] - 1} more rows with the same constraints)" \
                if rows.shape[0] > 1 else ""
            listed = "; ".join(g.labels[m] for m in keep)
            raise InfeasibleConstraintsError(
                f"constraints: row {where}{more} cannot satisfy {listed} together: no "
                f"distribution with every entry > 0 meets them"
            )
    return out


# --------------------------------------------------------------------------- KKT check
def kkt_residual(lam: np.ndarray, e: np.ndarray, A_eq: np.ndarray, A_in: np.ndarray,
                 active_tol: float = 1e-7) -> dict[str, float]:
    """KKT check of one row's solution ``lam (n,)`` of Eq. 4.34 in ``lambda`` space.

    Stationarity ``grad L + A_eq^T nu + A_act^T mu = 0`` with ``mu >= 0`` on the active
    inequalities (``theta``-violation below ``active_tol``); multipliers by least squares.
    Returns ``stationarity`` (``||residual|| / (1 + ||grad L||)``), ``min_mu`` (most negative
    inequality multiplier, 0 if none) and ``violation`` (theta units).
    """
    lam = np.asarray(lam, dtype=np.float64)
    n = lam.size
    A_eq = np.asarray(A_eq, dtype=np.float64).reshape(-1, n)
    A_in = np.asarray(A_in, dtype=np.float64).reshape(-1, n)
    g = row_gradient(lam, e)
    theta = lam / lam.sum()
    act = A_in[np.abs(A_in @ theta) <= active_tol]
    M = np.vstack([A_eq, act]).T
    if M.shape[1]:
        mult, *_ = np.linalg.lstsq(M, -g, rcond=None)
        resid = g + M @ mult
        mu = mult[A_eq.shape[0]:]
    else:
        resid, mu = g, np.zeros(0)
    return {
        "stationarity": float(np.linalg.norm(resid) / (1.0 + np.linalg.norm(g))),
        "min_mu": float(mu.min()) if mu.size else 0.0,
        "violation": float(violation(theta[None], A_eq, A_in)[0]),
    }


def kkt_residual_rows(lam: np.ndarray, e: np.ndarray, A_eq: np.ndarray, A_in: np.ndarray,
                      active_tol: float = 1e-7) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`kkt_residual` for rows ``lam``, ``e`` of shape ``(B, n)``; the
    constraints ``A_eq``, ``A_in`` are shared ``(m, n)`` or per row ``(B, m, n)`` (all-zero
    rows pad groups with fewer constraints: they never bind): returns ``(stationarity (B,),
    min_mu (B,))`` (multipliers scaled by ``1 + ||grad L||``), NaN for rows whose ``lam`` or
    ``e`` is not finite and > 0 (they fail every check).

    In Rust (``_core.amm_cvi_kkt_rows``, rayon over rows; minimum-norm least-squares
    multipliers by a one-sided Jacobi SVD, singular values cut as numpy's ``pinv`` cuts
    them): numpy's batched ``pinv`` of thousands of ``(n, m)`` matrices was a third of CVI's
    time in the Overcooked hybrid fit (issue 14).
    """
    lam = np.asarray(lam, dtype=np.float64)
    e, A_eq, A_in = row_arrays(np.broadcast_to(e, lam.shape), A_eq, A_in)
    ok = np.all(np.isfinite(lam) & (lam > 0) & np.isfinite(e) & (e > 0), axis=1)
    stat, min_mu = np.full(lam.shape[0], np.nan), np.full(lam.shape[0], np.nan)
    if ok.all():
        return _core.amm_cvi_kkt_rows(np.ascontiguousarray(lam), e, A_eq, A_in, active_tol)
    if ok.any():
        stat[ok], min_mu[ok] = _core.amm_cvi_kkt_rows(
            np.ascontiguousarray(lam[ok]), e[ok], A_eq[ok], A_in[ok], active_tol)
    return stat, min_mu
