"""The CVI row objective of Eq. 4.34 and its analytic derivatives (one Dirichlet row).

``L(lambda; e) = (e - lambda) . grad lnB(lambda) + lnB(lambda)`` with
``lnB(lambda) = sum lnGamma(lambda_k) - lnGamma(sum lambda)``; equal to
``-KL(Dir(lambda) || Dir(e))`` up to a constant, so it peaks at ``lambda = e``.
"""

from __future__ import annotations

import numpy as np
from scipy.special import digamma, gammaln

__all__ = ["row_objective", "row_gradient", "fisher", "trigamma_tetragamma"]

# Bernoulli numbers B_2 .. B_14 of the asymptotic series of psi' and psi''
_BERNOULLI = (1 / 6, -1 / 30, 1 / 42, -1 / 30, 5 / 66, -691 / 2730, 7 / 6)
_SHIFT = 10.0


def trigamma_tetragamma(x, second: bool = True):
    """``psi'(x)`` and (``second``) ``psi''(x)`` for ``x > 0``, elementwise.

    The recurrences ``psi'(x) = psi'(x + 1) + 1/x^2``, ``psi''(x) = psi''(x + 1) - 2/x^3``
    carry ``x`` to at least 10, where the asymptotic series with Bernoulli numbers up to
    ``B_14`` is exact to rounding (relative error below 2e-15 for ``psi'``, 2e-14 for
    ``psi''`` over 1e-10 .. 1e13, against scipy's Hurwitz zeta). Six times faster than
    ``scipy.special.zeta(2, x)`` and ``zeta(3, x)`` together on the CVI solver's arrays,
    where they were the largest cost.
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
    """``L(lambda; e)`` (without its constant); shapes ``(..., n)`` -> ``(...)``, ``lam > 0``."""
    lam = np.asarray(lam, dtype=np.float64)
    s = lam.sum(axis=-1)
    grad_lnb = digamma(lam) - digamma(s)[..., None]
    lnb = gammaln(lam).sum(axis=-1) - gammaln(s)
    return ((np.asarray(e) - lam) * grad_lnb).sum(axis=-1) + lnb


def row_gradient(lam: np.ndarray, e: np.ndarray) -> np.ndarray:
    """``grad L = H (e - lambda)``, ``H = diag(psi'(lambda)) - psi'(sum lambda) 11^T``
    (DESIGN.md); shapes ``(..., n)`` -> ``(..., n)``."""
    lam = np.asarray(lam, dtype=np.float64)
    d = np.asarray(e) - lam
    return _trigamma(lam) * d - (_trigamma(lam.sum(axis=-1)) * d.sum(axis=-1))[..., None]


def fisher(lam: np.ndarray) -> np.ndarray:
    """``H = grad^2 lnB(lambda)`` of one row, shape ``(n, n)``, positive definite."""
    lam = np.asarray(lam, dtype=np.float64)
    return np.diag(_trigamma(lam)) - _trigamma(lam.sum())
