"""Constrained variational inference (CVI) for the AMM's global step (thesis Sec. 4.7.2).

For a Dirichlet row with posterior ``Dir(lambda)`` and ``e = prior + expected counts`` (the
expected natural parameter of the complete conditional), Eq. 4.34 solves

    max_lambda  L(lambda; e) = (e - lambda) . grad lnB(lambda) + lnB(lambda)
    subject to  g(lambda) >= 0,  lambda > 0,

with ``lnB(lambda) = sum lnGamma(lambda_k) - lnGamma(sum lambda)``. Up to a constant,
``L(lambda; e) = -KL(Dir(lambda) || Dir(e))``, so without constraints ``lambda = e`` (the
closed form, Eq. 4.29) and with constraints CVI returns the feasible Dirichlet closest to the
unconstrained posterior. The analytic gradient (DESIGN.md) is
``grad L = H (e - lambda)``, ``H = diag(psi'(lambda)) - psi'(sum lambda) 11^T``.

Constraints act on the posterior MEAN ``theta = lambda / sum(lambda)`` and are linear and
homogeneous in ``lambda`` (:mod:`adacorl.amm.constraints`): ``A_eq lambda = 0``,
``A_in lambda >= 0``.

Reference solver (scipy SLSQP, analytic gradients). Why a reparametrisation: on the direct form
(variables ``lambda``, bounds ``lambda >= lambda_min``, linear constraints) SLSQP needs 60-150
iterations per row and often stops with "positive directional derivative": the optimum of a
tight bound such as ``theta_i <= 1e-3`` raises ``sum(lambda)`` by one to two orders of
magnitude and the curvature ``~ 1/lambda`` changes with it. SLSQP therefore runs by default
on ``lambda = exp(v) * softmax(u)`` (``u`` with the gauge ``sum u = 0``), where the curvature
is about the counts ``e`` and does not move with the concentration, whitened by the Hessian at
the start (:mod:`adacorl.amm._cvi_batch`); the constraints become ``A theta(u) >= 0`` with
Jacobian ``A (diag theta - theta theta^T)``, and ``lambda > 0`` holds by construction. This
needs about 12 iterations per cold row, 7 warm; the direct form stays available
(``method="lambda"``) and is the fallback.

Speed for thousands of rows: rows whose closed form ``lambda = e`` is already feasible are
not optimised (it IS the constrained optimum: the unconstrained maximiser is feasible); rows
with identical ``e`` and constraints are solved once; every row warm-starts from its previous
solution. The remaining rows are first solved all at once by a vectorised active-set Newton
method with the analytic Hessian (:mod:`adacorl.amm._cvi_fast`; rows of every constraint
group with the same sizes share one batch): ~5 batched iterations per warm VI step, ~0.1 s of
CPU for 2,000 rows instead of ~4 s with SLSQP. Its answers are checked (KKT residual,
feasibility, ``L`` not below the warm start); rows that fail go to SLSQP, the reference, whose
answer is also never worse than the warm start (so the global step never lowers the ELBO). Infeasible constraint sets are rejected by an LP (scipy linprog) on
``theta`` in the simplex, once per distinct constraint structure, before any optimisation.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import linprog, minimize

from ..errors import InfeasibleConstraintsError, InvalidConfigError
from . import _cvi_fast
from ._cvi_batch import solve_batch
from .constraints import CompiledConstraints, ConstraintSet, RowGroup
from .cvi_objective import fisher, row_gradient, row_objective

__all__ = [
    "row_objective",
    "row_gradient",
    "fisher",
    "solve_row",
    "RowSolution",
    "kkt_residual",
    "kkt_residual_rows",
    "check_feasible",
    "CVIRowSolver",
    "FEAS_TOL",
    "SUM_MAX",
]

FEAS_TOL = 1e-9
"""Largest constraint violation, in ``theta`` units, accepted from the optimiser."""

SUM_MAX = 1e12
"""Largest ``sum(lambda)`` accepted from the optimiser: beyond it ``lnGamma`` differences lose
the precision the objective needs (a run that ends there has diverged; it is restarted)."""



# --------------------------------------------------------------------------- feasibility
def _violation(theta: np.ndarray, A_eq: np.ndarray, A_in: np.ndarray) -> np.ndarray:
    """Largest violation per row of ``theta (R, n)`` (0 when feasible)."""
    v = np.zeros(theta.shape[0])
    if A_eq.shape[0]:
        v = np.maximum(v, np.abs(theta @ A_eq.T).max(axis=1))
    if A_in.shape[0]:
        v = np.maximum(v, (-(theta @ A_in.T)).max(axis=1))
    return v


def _interior(A_eq: np.ndarray, A_in: np.ndarray, n: int) -> tuple[float, np.ndarray]:
    """LP: max t s.t. theta_k >= t, sum theta = 1, A_eq theta = 0, A_in theta >= 0.

    Returns ``(t*, theta*)``; the constraints admit a Dirichlet mean (all entries > 0) iff
    ``t* > 0``. ``t* = -1`` when even the relaxed LP is infeasible.
    """
    c = np.zeros(n + 1)
    c[-1] = -1.0
    A_ub = [np.hstack([-np.eye(n), np.ones((n, 1))])]
    if A_in.shape[0]:
        A_ub.append(np.hstack([-A_in, np.zeros((A_in.shape[0], 1))]))
    A_ub = np.vstack(A_ub)
    b_ub = np.zeros(A_ub.shape[0])
    A_eq_full = np.vstack([np.append(np.ones(n), 0.0)[None, :],
                           np.hstack([A_eq, np.zeros((A_eq.shape[0], 1))])])
    b_eq = np.zeros(A_eq_full.shape[0])
    b_eq[0] = 1.0
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq_full, b_eq=b_eq,
                  bounds=[(0.0, 1.0)] * n + [(0.0, 1.0)], method="highs")
    if res.status != 0:
        return -1.0, np.full(n, 1.0 / n)
    return float(res.x[-1]), np.asarray(res.x[:n])


def _feasible(A_eq: np.ndarray, A_in: np.ndarray, n: int) -> bool:
    return _interior(A_eq, A_in, n)[0] > 1e-12


def _row_name(group: RowGroup, row: np.ndarray, shape: tuple[int, ...]) -> str:
    axes = ("x", "s", "a") if group.param == "T_x" else ("x", "s")
    parts = [f"{ax}={'*' if shape[k] == 1 and group.param == 'T_x' else int(row[k])}"
             for k, ax in enumerate(axes)]
    return f"{group.param}[{', '.join(parts)}]"


def check_feasible(compiled: CompiledConstraints) -> dict[tuple[str, int], np.ndarray]:
    """Reject constraint sets no Dirichlet mean can satisfy, before any optimisation.

    One LP (:func:`scipy.optimize.linprog`) per distinct row structure. On failure a deletion
    filter finds a minimal conflicting subset, and :class:`InfeasibleConstraintsError` names
    the row and those constraints. Returns a strictly positive feasible ``theta`` per group
    (key ``(param, group index)``), the fallback start of the optimiser.
    """
    out = {}
    for param, groups in compiled.groups.items():
        for gi, g in enumerate(groups):
            n = g.A_eq.shape[1]
            t, theta = _interior(g.A_eq, g.A_in, n)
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


# --------------------------------------------------------------------------- one row
@dataclass
class RowSolution:
    """``lam`` (n,), SLSQP ``n_iter``, ``success``, ``method`` used, ``violation`` (theta units)."""

    lam: np.ndarray
    n_iter: int
    success: bool
    method: str
    violation: float


def _solve_softmax(e: np.ndarray, A_eq: np.ndarray, A_in: np.ndarray, lam0: np.ndarray,
                   tol: float, max_iter: int) -> tuple[np.ndarray, int, bool]:
    lam, nit, ok = solve_batch(e[None], A_eq, A_in, lam0[None], tol, max_iter)
    return lam[0], nit, ok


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


def solve_row(e: np.ndarray, A_eq: np.ndarray, A_in: np.ndarray,
              lam0: np.ndarray | None = None, *, method: str = "softmax", tol: float = 1e-12,
              max_iter: int = 300, lambda_min: float = 1e-8,
              fallback: np.ndarray | None = None) -> RowSolution:
    """Solve Eq. 4.34 for one row with SLSQP.

    ``e``: ``(n,)`` prior + expected counts (> 0); ``A_eq (m_eq, n)``, ``A_in (m_in, n)``:
    ``A_eq lambda = 0``, ``A_in lambda >= 0``; ``lam0``: warm start (default ``e``);
    ``method``: ``"softmax"`` (default, see the module docstring) or ``"lambda"`` (direct form,
    bounds ``lambda >= lambda_min``); ``fallback``: a strictly feasible ``theta`` to restart
    from if the first run fails. The returned ``lam`` is the best feasible candidate found
    (largest ``L``), among them ``lam0`` when it is feasible.
    """
    e = np.asarray(e, dtype=np.float64)
    if method not in ("softmax", "lambda"):
        raise InvalidConfigError(f"method: expected 'softmax' or 'lambda', got {method!r}")
    A_eq = np.asarray(A_eq, dtype=np.float64).reshape(-1, e.size)
    A_in = np.asarray(A_in, dtype=np.float64).reshape(-1, e.size)
    start = e if lam0 is None else np.asarray(lam0, dtype=np.float64)
    cands: list[tuple[np.ndarray, int, bool, str]] = []
    if lam0 is not None:
        cands.append((start, 0, True, "warm"))

    def run(m: str, x0: np.ndarray) -> None:
        if m == "softmax":
            cands.append((*_solve_softmax(e, A_eq, A_in, x0, tol, max_iter), m))
        else:
            cands.append((*_solve_lambda(e, A_eq, A_in, x0, tol, max_iter, lambda_min), m))

    def good(cand) -> bool:
        lam = cand[0]
        return (cand[2] and bool(np.all(np.isfinite(lam))) and lam.sum() <= SUM_MAX
                and _violation((lam / lam.sum())[None], A_eq, A_in)[0] <= FEAS_TOL)

    run(method, start)
    total = cands[-1][1]
    if not good(cands[-1]):  # restart from a strictly feasible point, then the other form
        x0 = (fallback if fallback is not None else np.full(e.size, 1.0 / e.size)) * e.sum()
        for m in (method, "lambda" if method == "softmax" else "softmax"):
            run(m, x0)
            total += cands[-1][1]
            if good(cands[-1]):
                break
    best = None
    for lam, _, success, m in cands:
        viol = float(_violation((lam / lam.sum())[None], A_eq, A_in)[0])
        if (viol > FEAS_TOL or not np.all(np.isfinite(lam)) or np.any(lam <= 0)
                or lam.sum() > SUM_MAX):
            continue
        val = float(row_objective(lam, e))
        if best is None or val > best[0]:
            best = (val, lam, success, m, viol)
    if best is None:  # no candidate feasible: report the least violating one
        lam = min(cands, key=lambda c: _violation((c[0] / c[0].sum())[None], A_eq, A_in)[0])[0]
        viol = float(_violation((lam / lam.sum())[None], A_eq, A_in)[0])
        return RowSolution(lam, total, False, method, viol)
    return RowSolution(best[1], total, best[2], best[3], best[4])


def kkt_residual(lam: np.ndarray, e: np.ndarray, A_eq: np.ndarray, A_in: np.ndarray,
                 active_tol: float = 1e-7) -> dict[str, float]:
    """KKT check of a solution of Eq. 4.34 in ``lambda`` space.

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
        "violation": float(_violation(theta[None], A_eq, A_in)[0]),
    }


def kkt_residual_rows(lam: np.ndarray, e: np.ndarray, A_eq: np.ndarray, A_in: np.ndarray,
                      active_tol: float = 1e-7) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`kkt_residual` for rows ``lam``, ``e`` of shape ``(B, n)``; the
    constraints ``A_eq``, ``A_in`` are shared ``(m, n)`` or per row ``(B, m, n)`` (all-zero
    rows pad groups with fewer constraints: they never bind): returns ``(stationarity (B,),
    min_mu (B,))`` (multipliers scaled by ``1 + ||grad L||``)."""
    B, n = lam.shape
    A_eq, A_in = _cvi_fast.per_row(A_eq, B, n), _cvi_fast.per_row(A_in, B, n)
    g = row_gradient(lam, e)
    theta = lam / lam.sum(axis=1, keepdims=True)
    act = (np.abs(np.einsum("bn,bmn->bm", theta, A_in)) <= active_tol).astype(float)
    M = np.concatenate([A_eq, A_in * act[:, :, None]], axis=1)  # (B, m, n)
    gnorm = 1.0 + np.linalg.norm(g, axis=1)
    if M.shape[1] == 0:
        return np.linalg.norm(g, axis=1) / gnorm, np.zeros(B)
    Mt = M.transpose(0, 2, 1)  # (B, n, m)
    mult = -np.einsum("bmn,bn->bm", np.linalg.pinv(Mt), g)
    resid = g + np.einsum("bnm,bm->bn", Mt, mult)
    mu = mult[:, A_eq.shape[1]:] * act  # inactive ones are 0
    min_mu = mu.min(axis=1) if mu.shape[1] else np.zeros(B)
    return np.linalg.norm(resid, axis=1) / gnorm, min_mu / gnorm


# --------------------------------------------------------------------------- all rows
@dataclass
class CallStats:
    """What one global step did for one parameter: rows constrained, rows already feasible at
    the closed form, rows whose previous solution still meets the KKT conditions, distinct
    rows optimised (``n_solved`` = ``n_fast`` by the vectorised active-set Newton solver
    + ``n_slsqp`` by SLSQP, the reference and fallback), the fast solver's batched iterations
    (``n_fast_iter``, summed over row groups), SLSQP iterations (``n_iter``), rows left
    infeasible, wall and CPU seconds."""

    param: str
    n_rows: int = 0
    n_feasible: int = 0
    n_warm_optimal: int = 0
    n_solved: int = 0
    n_fast: int = 0
    n_fast_iter: int = 0
    n_slsqp: int = 0
    n_iter: int = 0
    n_failed: int = 0
    seconds: float = 0.0
    cpu_seconds: float = 0.0


@dataclass
class CVIRowSolver:
    """The ``row_solver`` of :func:`adacorl.amm.vi.global_update` for a constraint set.

    Build with :meth:`from_constraints` (validates, checks feasibility by LP). Called as
    ``solver(param_name, prior_rows, counts_rows)`` with rows flattened row-major
    (``(n_rows, n_outcomes)``); returns the constrained Dirichlet parameters of every row of
    ``param_name`` (unconstrained rows keep ``prior + counts``), or ``None`` when the parameter
    carries no constraint. Keeps each row's last solution as its next warm start, and keeps it
    outright when it still meets the KKT conditions for the new ``e`` (relative stationarity
    below ``kkt_skip``, checked for all rows at once);
    ``stats_`` lists one :class:`CallStats` per call.

    ``fast=True`` (default) first solves all rows of a constraint group at once with the
    vectorised active-set Newton method of :mod:`adacorl.amm._cvi_fast` (warm-started, or
    from a feasible point on the segment between ``e / sum(e)`` and an interior point); a row's
    answer is kept only when it passes the KKT check (relative stationarity <= ``fast_kkt_tol``,
    multipliers >= 0, violation <= ``FEAS_TOL``) and its ``L`` is not below its warm start's.
    Every other row goes to SLSQP as before, so answers never get worse.
    """

    compiled: CompiledConstraints = field(repr=False)
    interior: dict[tuple[str, int], np.ndarray] = field(repr=False)
    method: str = "softmax"
    tol: float = 1e-12
    max_iter: int = 300
    warm_start: bool = True
    kkt_skip: float = 1e-8
    fast: bool = True
    fast_kkt_tol: float = 1e-8
    fast_max_iter: int = 100
    stats_: list[CallStats] = field(default_factory=list, repr=False)
    _cache: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    _centers: dict[tuple[str, int], np.ndarray] = field(default_factory=dict, repr=False)

    @classmethod
    def from_constraints(cls, constraints: ConstraintSet, n_latent: int, n_states: int,
                         n_actions: int, tx_shape: tuple[int, ...] | None = None,
                         **options: Any) -> "CVIRowSolver":
        if not isinstance(constraints, ConstraintSet):
            raise InvalidConfigError(
                f"constraints: expected a ConstraintSet, got {type(constraints).__name__}"
            )
        compiled = constraints.compile(n_latent, n_states, n_actions, tx_shape)
        return cls(compiled, check_feasible(compiled), **options)

    def reset(self) -> None:
        """Forget warm starts and statistics (a new fit)."""
        self._cache.clear()
        self.stats_.clear()

    def __call__(self, name: str, prior_rows: np.ndarray,
                 counts_rows: np.ndarray) -> np.ndarray | None:
        groups = self.compiled.rows_of(name)
        if not groups:
            return None
        t0, c0 = time.perf_counter(), time.process_time()
        shape = self.compiled.shapes[name]
        e_all = np.asarray(prior_rows, dtype=np.float64) + np.asarray(counts_rows, dtype=np.float64)
        if e_all.shape != (int(np.prod(shape[:-1])), shape[-1]):
            raise InvalidConfigError(
                f"row_solver: {name} rows have shape {e_all.shape}, the constraints were "
                f"compiled for {name} of shape {shape}"
            )
        out = e_all.copy()
        prev = self._cache.get(name) if self.warm_start else None
        st = CallStats(param=name)
        open_rows = []  # (group index, group, flat rows whose closed form is infeasible)
        for gi, g in enumerate(groups):
            flat = np.ravel_multi_index(tuple(g.rows.T), shape[:-1])
            e = e_all[flat]
            st.n_rows += flat.size
            theta = e / e.sum(axis=1, keepdims=True)
            ok = _violation(theta, g.A_eq, g.A_in) <= 0.0  # closed form already optimal
            st.n_feasible += int(ok.sum())
            if not ok.all():
                open_rows.append((gi, g, flat[~ok]))
        if prev is not None and self.kkt_skip > 0 and open_rows:
            # the previous solution may already be optimal for the new e (late VI
            # iterations barely move the counts): keep it when it meets the KKT
            # conditions as tightly as SLSQP's own answers do (one batched check per
            # bucket of groups with the same sizes, see _buckets)
            still = []
            for ks, A_eq, A_in in _buckets([(g, r.size) for _, g, r in open_rows]):
                rows = np.concatenate([open_rows[k][2] for k in ks])
                warm = prev[rows]
                with np.errstate(all="ignore"):
                    stat, min_mu = kkt_residual_rows(warm, e_all[rows], A_eq, A_in)
                    feas = _cvi_fast.violation(warm / warm.sum(axis=1, keepdims=True), A_eq,
                                               A_in)
                keep = (stat <= self.kkt_skip) & (min_mu >= -1e-9) & (feas <= FEAS_TOL)
                out[rows[keep]] = warm[keep]
                st.n_warm_optimal += int(keep.sum())
                offs = np.concatenate([[0], np.cumsum([open_rows[k][2].size for k in ks])])
                for j, k in enumerate(ks):
                    left = open_rows[k][2][~keep[offs[j]:offs[j + 1]]]
                    if left.size:
                        still.append((open_rows[k][0], open_rows[k][1], left))
            open_rows = sorted(still, key=lambda r: r[0])
        pending = []  # (group index, group, distinct e, their flat rows, inverse, all flat rows)
        for gi, g, todo in open_rows:
            # identical e and constraints -> identical optimum: solve once
            uniq, first, inverse = np.unique(e_all[todo], axis=0, return_index=True,
                                             return_inverse=True)
            pending.append((gi, g, uniq, todo[first], inverse.reshape(-1), todo))
        sols = [np.empty_like(p[2]) for p in pending]
        accepted = [np.zeros(p[2].shape[0], bool) for p in pending]
        feasible = [np.full_like(p[2], np.nan) for p in pending]  # rejected but feasible
        if self.fast and pending:
            st.n_fast_iter = self._fast(name, pending, prev, sols, accepted, feasible)
        for k, (gi, g, uniq, rows, inverse, target) in enumerate(pending):
            n_fast = int(accepted[k].sum())
            st.n_fast += n_fast
            st.n_solved += n_fast
            for u in np.flatnonzero(~accepted[k]):
                lam0 = None if prev is None else prev[rows[u]]
                with np.errstate(all="ignore"):  # SLSQP trial points may overflow exp()
                    sol = solve_row(uniq[u], g.A_eq, g.A_in, lam0, method=self.method,
                                    tol=self.tol, max_iter=self.max_iter,
                                    fallback=self.interior[(name, gi)])
                sols[k][u] = sol.lam
                alt = feasible[k][u]
                if np.all(np.isfinite(alt)) and (
                        sol.violation > FEAS_TOL
                        or row_objective(alt, uniq[u]) > row_objective(sol.lam, uniq[u])):
                    sols[k][u] = alt  # the fast answer is feasible and better: keep it
                    sol.violation = 0.0
                st.n_solved += 1
                st.n_slsqp += 1
                st.n_iter += sol.n_iter
                st.n_failed += int(sol.violation > FEAS_TOL)
            out[target] = sols[k][inverse]
        st.seconds = time.perf_counter() - t0
        st.cpu_seconds = time.process_time() - c0
        self.stats_.append(st)
        self._cache[name] = out.copy()
        return out

    def _fast(self, name: str, pending: list, prev: np.ndarray | None, sols: list,
              accepted: list, feasible: list) -> int:
        """Vectorised solve of every pending distinct row; rows of groups with the same
        ``(n, m_eq)`` go in one batch (fewer inequalities padded with zero rows, which never
        bind), so a call costs a few batched iterations whatever the number of groups. Writes accepted answers into ``sols`` and marks
        them in ``accepted``; answers that are feasible but failed the KKT check go into
        ``feasible`` (kept if SLSQP does no better: with linearly dependent active
        constraints the least-squares multipliers of the check can split into a negative
        one at a true optimum); returns the batched iterations summed over batches."""
        total = 0
        for ks, A_eq, A_in in _buckets([(p[1], p[2].shape[0]) for p in pending]):
            n = A_eq.shape[2]
            E = np.concatenate([pending[k][2] for k in ks])
            sizes = [pending[k][2].shape[0] for k in ks]
            rows = np.concatenate([pending[k][3] for k in ks])
            centers = []
            for k in ks:
                key = (name, pending[k][0])
                if key not in self._centers:
                    c = _cvi_fast.center(pending[k][1].A_eq, pending[k][1].A_in, n)
                    self._centers[key] = self.interior[key] if c is None else c
                centers.append(self._centers[key])
            center = np.repeat(np.stack(centers), sizes, axis=0)
            lam0 = _cvi_fast.segment_start(E, A_eq, A_in, center)
            warm_ok = np.zeros(E.shape[0], bool)
            if prev is not None:
                warm = prev[rows]
                with np.errstate(all="ignore"):
                    viol = _cvi_fast.violation(warm / warm.sum(axis=1, keepdims=True), A_eq, A_in)
                warm_ok = np.all(np.isfinite(warm) & (warm > 0), axis=1) & (viol <= FEAS_TOL)
                lam0[warm_ok] = warm[warm_ok]
            with np.errstate(all="ignore"):
                lam, conv, n_it = _cvi_fast.solve_rows(E, A_eq, A_in, lam0,
                                                       max_iter=self.fast_max_iter)
            total += n_it
            good = conv & np.all(np.isfinite(lam) & (lam > 0), axis=1)
            good &= lam.sum(axis=1) <= SUM_MAX
            # independent check of the whole batch (per-row constraints)
            ok = good.copy()
            with np.errstate(all="ignore"):
                viol = _cvi_fast.violation(lam / lam.sum(axis=1, keepdims=True), A_eq, A_in)
                L_new, L_start = row_objective(lam, E), row_objective(lam0, E)
            idx = np.flatnonzero(ok)
            if idx.size:
                with np.errstate(all="ignore"):
                    stat, min_mu = kkt_residual_rows(lam[idx], E[idx], A_eq[idx], A_in[idx])
                ok[idx] = ((stat <= self.fast_kkt_tol) & (min_mu >= -1e-9)
                           & (viol[idx] <= FEAS_TOL)
                           & (~warm_ok[idx] | (L_new[idx] >= L_start[idx]
                                               - 1e-12 * np.abs(L_start[idx]))))
            # rejected but feasible, and never below the warm start: SLSQP's rival
            fz = good & ~ok & (viol <= FEAS_TOL) & (~warm_ok | (L_new >= L_start))
            offs = np.concatenate([[0], np.cumsum(sizes)])
            for j, k in enumerate(ks):
                sl = slice(offs[j], offs[j + 1])
                okk, fzk = ok[sl], fz[sl]
                sols[k][okk] = lam[sl][okk]
                accepted[k][:] = okk
                feasible[k][fzk] = lam[sl][fzk]
        return total


def _buckets(items: list[tuple[RowGroup, int]]):
    """Batches of constraint groups: ``items[k] = (group, number of its rows)``; yields
    ``(ks, A_eq (B, m_eq, n), A_in (B, m_in, n))`` for the items ``ks`` of one ``(n, m_eq)``,
    their rows stacked in order, each row with its group's constraints. Groups with fewer
    inequalities are padded with all-zero rows (``0 >= 0``: never violated, never binding,
    multiplier 0), so groups that differ only in their inequalities share one batch."""
    by_size: dict[tuple[int, int], list[int]] = {}
    for k, (g, _m) in enumerate(items):
        by_size.setdefault((g.A_eq.shape[1], g.A_eq.shape[0]), []).append(k)
    for (n, m_eq), ks in by_size.items():
        m_in = max(items[k][0].A_in.shape[0] for k in ks)
        A_eq = np.concatenate([np.broadcast_to(items[k][0].A_eq, (items[k][1], m_eq, n))
                               for k in ks])
        A_in = np.zeros((sum(items[k][1] for k in ks), m_in, n))
        at = 0
        for k in ks:
            g, m = items[k]
            A_in[at:at + m, :g.A_in.shape[0]] = g.A_in
            at += m
        yield ks, A_eq, A_in
