"""CVI's reference solver: scipy SLSQP on one row of Eq. 4.34, the checked fallback.

Two forms of the same problem (:mod:`adacorl.amm.cvi.problem`):

* ``"softmax"`` (default): ``lambda = exp(v) * softmax(u)`` with the gauge ``sum u = 0``,
  whitened by ``z = z0 + R^-1 y`` where ``R^T R`` is the (eigen-clipped, finite-difference)
  Hessian of the objective at the start ``z0``. The curvature is then about the counts ``e``
  and does not move with the concentration, SLSQP's initial quasi-Newton matrix (the
  identity) is the true curvature and its first steps are Newton steps: about 12
  iterations per cold row, 7 warm. The constraints become ``A theta(u) >= 0`` with
  Jacobian ``A (diag theta - theta theta^T)``; ``lambda > 0`` holds by construction.
* ``"lambda"``: the direct form (variables ``lambda >= lambda_min``, linear constraints). It
  needs 60-150 iterations and often stops with "positive directional derivative" on tight
  bounds (the optimum of ``theta_i <= 1e-3`` raises ``sum(lambda)`` by orders of magnitude
  and the curvature ``~ 1/lambda`` moves with it); it is the second fallback.

:func:`solve_row` runs one form, restarts from a strictly feasible point and then the other
form when the answer fails the checks, and returns the best feasible candidate (the warm
start among them), so the global step never lowers the ELBO.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from ...errors import InvalidConfigError
from .problem import FEAS_TOL, SUM_MAX, row_gradient, row_objective, violation

__all__ = ["RowSolution", "solve_row", "METHODS"]

METHODS = ("softmax", "lambda")
_V_CLIP = (-30.0, 40.0)  # sum(lambda) in [1e-13, 2e17]
_FD_STEP = 1e-6


@dataclass
class RowSolution:
    """``lam`` (n,), SLSQP ``n_iter``, ``success``, ``method`` used, ``violation`` (theta units)."""

    lam: np.ndarray
    n_iter: int
    success: bool
    method: str
    violation: float


# --------------------------------------------------------------------------- softmax form
def _unpack(z: np.ndarray, n: int) -> tuple[np.ndarray, float | np.ndarray]:
    """``z (..., n+1)`` -> ``theta (..., n)``, ``c = sum(lambda)`` ``(...)``."""
    u = z[..., :n] - z[..., :n].max(axis=-1, keepdims=True)
    th = np.exp(u)
    th /= th.sum(axis=-1, keepdims=True)
    return th, np.exp(np.clip(z[..., n], *_V_CLIP))


def _grad_z(Z: np.ndarray, e: np.ndarray, scale: float, n: int) -> np.ndarray:
    """Gradient of ``-L * scale`` in ``z`` coordinates for points ``Z (P, n+1)``."""
    th, c = _unpack(Z, n)
    lam = c[:, None] * th
    g = row_gradient(lam, e)
    gu = c[:, None] * (th * g - th * (th * g).sum(axis=1, keepdims=True))
    gv = (lam * g).sum(axis=1)
    return -np.hstack([gu, gv[:, None]]) * scale


def _whitening(z0: np.ndarray, e: np.ndarray, scale: float, n: int) -> np.ndarray:
    """``R^-1`` ``(n+1, n+1)`` from a finite-difference Hessian at ``z0``."""
    d = z0.size
    g0 = _grad_z(z0[None], e[None], scale, n)[0]
    H = (_grad_z(z0[None] + _FD_STEP * np.eye(d), np.repeat(e[None], d, axis=0), scale, n)
         - g0[None]) / _FD_STEP
    H = 0.5 * (H + H.T)
    gauge = np.zeros((d, d))
    gauge[:n, :n] = 1.0 / n  # the softmax gauge has no curvature; the equality fixes it
    H = H + np.abs(H).max() * gauge
    w, V = np.linalg.eigh(H)
    w = np.maximum(w, max(1e-8 * w.max(), 1e-300))
    return V / np.sqrt(w)[None, :]


def _solve_softmax(e: np.ndarray, A_eq: np.ndarray, A_in: np.ndarray, lam0: np.ndarray,
                   tol: float, max_iter: int) -> tuple[np.ndarray, int, bool]:
    n = e.size
    d = n + 1
    scale = 1.0 / e.sum()
    lu = np.log(lam0)
    z0 = np.append(lu - lu.mean(), np.log(lam0.sum()))
    Ri = _whitening(z0, e, scale, n)

    def z_of(y):
        return z0 + Ri @ y

    def fun(y):
        z = z_of(y)
        th, c = _unpack(z, n)
        gz = _grad_z(z[None], e[None], scale, n)[0]
        return -float(row_objective(c * th, e) * scale), Ri.T @ gz

    def jac(y, A):
        th, _ = _unpack(z_of(y), n)
        J = A * th[None, :] - (A @ th)[:, None] * th[None, :]  # d theta / d u
        return np.hstack([J, np.zeros((A.shape[0], 1))]) @ Ri

    gauge_row = np.append(np.ones(n), 0.0) @ Ri  # sum u = 0 in y coordinates

    def eq_fun(y):
        g = np.array([gauge_row @ y])
        return np.append(g, _unpack(z_of(y), n)[0] @ A_eq.T) if A_eq.shape[0] else g

    def eq_jac(y):
        return np.vstack([gauge_row[None], jac(y, A_eq)]) if A_eq.shape[0] else gauge_row[None]

    cons = [{"type": "eq", "fun": eq_fun, "jac": eq_jac}]
    if A_in.shape[0]:
        cons.append({"type": "ineq", "fun": lambda y: _unpack(z_of(y), n)[0] @ A_in.T,
                     "jac": lambda y: jac(y, A_in)})
    res = minimize(fun, np.zeros(d), jac=True, method="SLSQP", constraints=cons,
                   options={"ftol": tol, "maxiter": max_iter})
    th, c = _unpack(z_of(res.x), n)
    return c * th, int(res.nit), bool(res.success)


# --------------------------------------------------------------------------- lambda form
def _solve_lambda(e: np.ndarray, A_eq: np.ndarray, A_in: np.ndarray, lam0: np.ndarray,
                  tol: float, max_iter: int, lambda_min: float) -> tuple[np.ndarray, int, bool]:
    scale = 1.0 / e.sum()

    def fun(lam):
        return -float(row_objective(lam, e)) * scale, -row_gradient(lam, e) * scale

    cons = []
    if A_eq.shape[0]:
        cons.append({"type": "eq", "fun": lambda lam: A_eq @ lam, "jac": lambda lam: A_eq})
    if A_in.shape[0]:
        cons.append({"type": "ineq", "fun": lambda lam: A_in @ lam, "jac": lambda lam: A_in})
    res = minimize(fun, np.maximum(lam0, lambda_min), jac=True, method="SLSQP",
                   constraints=cons, bounds=[(lambda_min, None)] * e.size,
                   options={"ftol": tol, "maxiter": max_iter})
    return np.maximum(res.x, lambda_min), int(res.nit), bool(res.success)


# --------------------------------------------------------------------------- one row
@dataclass
class _Candidate:
    lam: np.ndarray
    n_iter: int
    success: bool
    method: str

    def violation(self, A_eq: np.ndarray, A_in: np.ndarray) -> float:
        return float(violation((self.lam / self.lam.sum())[None], A_eq, A_in)[0])

    def acceptable(self, A_eq: np.ndarray, A_in: np.ndarray) -> bool:
        """Finite, positive, not diverged and feasible (success is judged by the caller)."""
        lam = self.lam
        return (bool(np.all(np.isfinite(lam))) and bool(np.all(lam > 0))
                and lam.sum() <= SUM_MAX and self.violation(A_eq, A_in) <= FEAS_TOL)


def solve_row(e: np.ndarray, A_eq: np.ndarray, A_in: np.ndarray,
              lam0: np.ndarray | None = None, *, method: str = "softmax", tol: float = 1e-12,
              max_iter: int = 300, lambda_min: float = 1e-8,
              fallback: np.ndarray | None = None) -> RowSolution:
    """Solve Eq. 4.34 for one row with SLSQP.

    ``e``: ``(n,)`` prior + expected counts (> 0); ``A_eq (m_eq, n)``, ``A_in (m_in, n)``:
    ``A_eq lambda = 0``, ``A_in lambda >= 0``; ``lam0``: warm start (default ``e``);
    ``method``: ``"softmax"`` (default) or ``"lambda"`` (module doc); ``fallback``: a
    strictly feasible ``theta`` to restart from if the first run fails. The returned ``lam``
    is the best feasible candidate found (largest ``L``), among them ``lam0`` when it is
    feasible.
    """
    e = np.asarray(e, dtype=np.float64)
    if method not in METHODS:
        raise InvalidConfigError(f"method: expected 'softmax' or 'lambda', got {method!r}")
    A_eq = np.asarray(A_eq, dtype=np.float64).reshape(-1, e.size)
    A_in = np.asarray(A_in, dtype=np.float64).reshape(-1, e.size)
    start = e if lam0 is None else np.asarray(lam0, dtype=np.float64)
    cands: list[_Candidate] = []
    if lam0 is not None:
        cands.append(_Candidate(start, 0, True, "warm"))

    def run(m: str, x0: np.ndarray) -> _Candidate:
        if m == "softmax":
            cands.append(_Candidate(*_solve_softmax(e, A_eq, A_in, x0, tol, max_iter), m))
        else:
            cands.append(_Candidate(*_solve_lambda(e, A_eq, A_in, x0, tol, max_iter,
                                                   lambda_min), m))
        return cands[-1]

    total = run(method, start).n_iter
    if not (cands[-1].success and cands[-1].acceptable(A_eq, A_in)):
        # restart from a strictly feasible point, then the other form
        x0 = (fallback if fallback is not None else np.full(e.size, 1.0 / e.size)) * e.sum()
        for m in (method, "lambda" if method == "softmax" else "softmax"):
            c = run(m, x0)
            total += c.n_iter
            if c.success and c.acceptable(A_eq, A_in):
                break
    ok = [c for c in cands if c.acceptable(A_eq, A_in)]
    if not ok:  # no candidate feasible: report the least violating one
        worst = min(cands, key=lambda c: c.violation(A_eq, A_in))
        return RowSolution(worst.lam, total, False, method, worst.violation(A_eq, A_in))
    best = max(ok, key=lambda c: float(row_objective(c.lam, e)))
    return RowSolution(best.lam, total, best.success, best.method, best.violation(A_eq, A_in))
