"""CVI's fast solver: vectorised primal active-set Newton for many Dirichlet rows (Eq. 4.34).

Rows that share ``n`` and the numbers of constraints are solved together (each row may carry
its own ``A_eq``, ``A_in``: the rows of every :class:`~adacorl.amm.constraints.RowGroup` with
the same sizes form one batch), so one iteration is a handful of numpy operations over
``(B, n)`` and one batched ``(B, m, m)`` solve, instead of ``B`` SLSQP calls (~2 ms each).

Per row (variables ``lambda``; constraints linear and homogeneous in ``lambda``):

* Working set ``W``: the equalities and the inequalities held active. Each iteration solves the
  Newton KKT system of ``max L`` on ``W``,
  ``[[Q, M_W^T], [M_W, delta I]] [d; nu] = [-grad L; -M_W lambda]``,
  where ``grad L = H (e - lambda)`` (DESIGN.md) and ``Q`` is the analytic Hessian of ``L``
  (thesis Eq. 4.34-4.36 give the objective and its natural derivatives; the Euclidean ones
  follow from ``H = grad^2 lnB``), ``Q = diag(psi''(lambda) (e - lambda) - psi'(lambda)) +
  (psi'(s) - psi''(s) (E - s)) 11^T`` (``s = sum lambda``, ``E = sum e``), plus a diagonal
  term that vanishes at a KKT point (:func:`_terms`). ``Q`` is diagonal plus rank one, so the
  system is solved by Sherman-Morrison and an ``m x m`` Schur complement. ``L`` is not
  concave everywhere (it is ``-KL`` in the second argument of a Bregman divergence), so rows
  where that direction is not an ascent direction of negative curvature use the always
  negative definite part instead: ``-H`` plus the negative parts of the ``psi''`` terms.
* Step: ratio test against the inactive inequalities and a trust region on ``lambda > 0`` (no
  entry moves by more than a factor ``_STEP``; the optimum is strictly positive since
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

from .problem import per_row, row_objective, trigamma_tetragamma

__all__ = ["solve_rows", "segment_start"]

_ARMIJO = 1e-4
_STEP = 4.0  # largest factor an entry of lambda may move by in one step
_DELTA = 1e-13  # multiplier-block regularisation: keeps dependent active rows solvable


def _terms(lam: np.ndarray, e: np.ndarray, shift: np.ndarray) -> tuple[np.ndarray, ...]:
    """Gradient ``g (B, n)`` of ``L`` and the pieces of its Hessian (one polygamma pass).

    ``Q = diag(diag - t1) + (t1s + rank1) 11^T`` with ``t1 = psi'(lambda)``,
    ``t1s = psi'(s)``, ``diag = psi''(lambda) (e - lambda) + (g + shift) / lambda``,
    ``rank1 = -psi''(s) (E - s)``. The ``(g + shift) / lambda`` term (``shift = A_W^T nu``,
    the last multipliers) is the curvature of Newton's method in ``log lambda``: it makes
    far-away steps multiplicative (the objective behaves like ``-e_k / lambda_k`` near 0,
    where a plain Newton step only grows ``lambda_k`` by half) and vanishes at a KKT point,
    so the final steps are exact Newton steps.
    """
    s = lam.sum(axis=1)
    d = e - lam
    D = e.sum(axis=1) - s
    t1, t2 = trigamma_tetragamma(lam)  # psi', psi''
    t1s, t2s = trigamma_tetragamma(s)
    g = t1 * d - (t1s * D)[:, None]
    return g, t2 * d + (g + shift) / lam, -t2s * D, t1, t1s


def _kkt_solve_lowrank(Dq, c, g, M, act, lam, scale):
    """Solve ``[[Q, M^T], [M, delta I]] [d; nu] = [-g; -M lambda]`` for
    ``Q = diag(Dq) + c 11^T`` by Sherman-Morrison and the ``m x m`` Schur complement:
    ``O(n m^2)`` a row instead of ``O((n + m)^3)`` (rows of ~100 entries stay cheap).
    Inactive rows of ``M`` are zero and get ``nu = 0``; ``delta`` (relative to ``scale``)
    keeps dependent active rows solvable. Non-finite results mark a singular ``Q``."""
    Di = 1.0 / Dq  # (B, n)
    w = c / (1.0 + c * Di.sum(axis=1))  # Q^-1 = diag(Di) - w Di Di^T

    def qinv(X):  # X (B, n, k)
        return Di[:, :, None] * X - (w[:, None, None] * Di[:, :, None]) * np.einsum(
            "bn,bnk->bk", Di, X)[:, None, :]

    QiMt = qinv(M.transpose(0, 2, 1))  # (B, n, m)
    Qig = qinv(-g[:, :, None])[:, :, 0]
    delta = np.where(act, _DELTA * scale[:, None], 1.0)
    S = np.einsum("bmn,bnk->bmk", M, QiMt)
    j = np.arange(M.shape[1])
    S[:, j, j] -= delta
    rhs = np.einsum("bmn,bn->bm", M, Qig) + np.einsum("bmn,bn->bm", M, lam)
    try:
        nu = np.linalg.solve(S, rhs[:, :, None])[:, :, 0] * act
    except np.linalg.LinAlgError:  # singular S (Q not invertible): flagged as non-finite
        nu = np.stack([np.linalg.lstsq(a, r, rcond=None)[0] if np.all(np.isfinite(a))
                       else np.full(r.shape, np.nan) for a, r in zip(S, rhs)]) * act
    d = Qig - np.einsum("bnm,bm->bn", QiMt, nu)
    return d, nu


def _pieces(diag, rank1, t1, t1s, safe: bool) -> tuple[np.ndarray, np.ndarray]:
    """``Q = diag(Dq) + c 11^T`` as ``(Dq (B, n), c (B,))``; ``safe``: drop the positive parts
    of ``diag`` and ``rank1``, leaving ``-H`` plus negative semi-definite terms (negative
    definite, with ``Dq < 0``)."""
    if safe:
        diag, rank1 = np.minimum(diag, 0.0), np.minimum(rank1, 0.0)
    return diag - t1, t1s + rank1


def _direction(Dq, c, g, M, act, lam):
    """Newton direction ``d``, multipliers ``nu`` and ``Q d`` for ``Q = diag(Dq) + c 11^T``."""
    scale = np.abs(Dq).max(axis=1) + np.abs(c)
    d, nu = _kkt_solve_lowrank(Dq, c, g, M, act, lam, scale)
    return d, nu, Dq * d + (c * d.sum(axis=1))[:, None]


def _newton(lam, e, A, n_eq, W, nu0):
    """One working-set Newton direction per row; returns ``(g, d, nu, ||Q d||)``."""
    B, n = lam.shape
    act = np.concatenate([np.ones((B, n_eq), bool), W], axis=1)  # (B, m)
    M = A * act[:, :, None]  # inactive rows zeroed
    g, diag, rank1, t1, t1s = _terms(lam, e, np.einsum("bm,bmn->bn", nu0 * act, A))
    Dq, c = _pieces(diag, rank1, t1, t1s, False)
    Ds, cs = _pieces(diag, rank1, t1, t1s, True)
    with np.errstate(all="ignore"):
        d, nu, Qd = _direction(Dq, c, g, M, act, lam)
    # keep the full Hessian only where it gives an ascent direction of negative curvature
    curv = (d * Qd).sum(axis=1)
    ok = (curv < 0) & ((g * d).sum(axis=1) >= 0) & np.all(np.isfinite(d), axis=1)
    bad = ~ok
    if bad.any():
        d[bad], nu[bad], Qd[bad] = _direction(Ds[bad], cs[bad], g[bad], M[bad], act[bad],
                                              lam[bad])
    # g + M^T nu = -Q d: the norm of Q d is the stationarity residual on the working set
    return g, d, nu, np.linalg.norm(Qd, axis=1)


def solve_rows(e: np.ndarray, A_eq: np.ndarray, A_in: np.ndarray, lam0: np.ndarray,
               max_iter: int = 100, rtol: float = 1e-11) -> tuple[np.ndarray, np.ndarray, int]:
    """Maximise ``L(lambda; e_b)`` for every row ``b`` from the feasible start ``lam0``.

    ``e``, ``lam0``: ``(B, n)``; ``A_eq``: ``(m_eq, n)`` shared or ``(B, m_eq, n)`` per row,
    ``A_in`` likewise (rows of different constraint groups with the same sizes are solved
    together). Returns ``(lambda (B, n), converged (B,) bool, iterations)``. ``L`` never
    decreases along the way (beyond rounding, in the final polish steps).
    """
    e = np.asarray(e, dtype=np.float64)
    lam = np.array(lam0, dtype=np.float64)
    B, n = lam.shape
    A_in = per_row(A_in, B, n)
    A_eq = per_row(A_eq, B, n)
    n_eq = A_eq.shape[1]
    A = np.concatenate([A_eq, A_in], axis=1)  # (B, m, n)
    a_scale = np.maximum(np.abs(A_in).sum(axis=2), 1e-300)
    tight = 1e-12 * lam.sum(axis=1, keepdims=True) * a_scale
    W = np.einsum("bn,bmn->bm", lam, A_in) <= tight  # start with the (nearly) active ones
    Lval = row_objective(lam, e)
    done = np.zeros(B, bool)
    conv = np.zeros(B, bool)
    NU = np.zeros((B, A.shape[1]))
    POL = np.zeros(B, np.int64)  # unconditional steps taken at the rounding floor
    it = 0
    for it in range(1, max_iter + 1):
        live = np.flatnonzero(~done)
        if live.size == 0:
            break
        lm, el, Wl, Lv = lam[live], e[live], W[live], Lval[live]
        g, d, nu, res = _newton(lm, el, A[live], n_eq, Wl, NU[live])
        NU[live] = nu
        dec = (g * d).sum(axis=1)
        # stationary: residual at tolerance, or three polish steps at the rounding floor (a
        # decrement <= 0 is rounding too: _newton gives ascent directions, so such a row
        # takes its Newton step unconditionally below, counted as a polish step)
        stat = (res <= rtol * (1.0 + np.linalg.norm(g, axis=1))) | (POL[live] >= 3)
        # stationary on W: release the most negative multiplier, or finish
        mu = nu[:, n_eq:]
        mu_n = mu / (1.0 + np.linalg.norm(g, axis=1))[:, None]
        worst = np.argmin(np.where(Wl, mu_n, np.inf), axis=1) if mu.shape[1] else None
        if worst is not None:
            wv = mu_n[np.arange(live.size), worst]
            drop = stat & Wl.any(axis=1) & (wv < -1e-10)
            Wl[np.flatnonzero(drop), worst[drop]] = False
            POL[live[drop]] = 0
        else:
            drop = np.zeros(live.size, bool)
        done[live[stat & ~drop]] = True
        conv[live[stat & ~drop]] = True
        mv = ~stat
        if mv.any():
            r = np.flatnonzero(mv)
            lr, dr, er = lm[r], d[r], el[r]
            # ratio test: inactive inequalities and lambda > 0
            amax = np.ones(r.size)
            block = np.full(r.size, -1)
            if A_in.shape[1]:
                Ar = A_in[live[r]]
                cv, cd = np.einsum("bn,bmn->bm", lr, Ar), np.einsum("bn,bmn->bm", dr, Ar)
                with np.errstate(divide="ignore", invalid="ignore"):
                    ratio = np.where(~Wl[r] & (cd < 0), -cv / cd, np.inf)
                ratio = np.maximum(ratio, 0.0)
                k = np.argmin(ratio, axis=1)
                rk = ratio[np.arange(r.size), k]
                hit = rk < amax
                amax = np.where(hit, rk, amax)
                block = np.where(hit, k, -1)
            with np.errstate(divide="ignore", invalid="ignore"):
                # trust region in log lambda: no entry shrinks or grows by more than _STEP
                pos = np.where(dr < 0, -(1.0 - 1.0 / _STEP) * lr / dr,
                               (_STEP - 1.0) * lr / dr).min(axis=1)
            pos_hit = pos < amax
            amax = np.where(pos_hit, pos, amax)
            block = np.where(pos_hit, -1, block)
            alpha = amax.copy()
            slope = np.maximum(dec[r], 0.0)
            accepted = np.zeros(r.size, bool)
            newL = Lv[r].copy()
            # decrement below the rounding of L: Armijo cannot tell, take the Newton step
            tiny = dec[r] <= 1e-13 * (1.0 + np.abs(Lv[r]))
            if tiny.any():
                tr = lr[tiny] + alpha[tiny, None] * dr[tiny]
                okp = np.all(tr > 0, axis=1)
                ti = np.flatnonzero(tiny)[okp]
                accepted[ti] = True
                newL[ti] = row_objective(tr[okp], er[ti])
                POL[live[r[ti]]] += 1
            for _ in range(40):
                todo = np.flatnonzero(~accepted)
                if todo.size == 0:
                    break
                trial = lr[todo] + alpha[todo, None] * dr[todo]
                with np.errstate(invalid="ignore"):
                    Lt = row_objective(np.maximum(trial, 1e-300), er[todo])
                ok = np.isfinite(Lt) & (Lt >= Lv[r][todo] + _ARMIJO * alpha[todo] * slope[todo])
                ok &= np.all(trial > 0, axis=1)
                accepted[todo[ok]] = True
                newL[todo[ok]] = Lt[ok]
                alpha[todo[~ok]] *= 0.5
            lnew = lr + np.where(accepted, alpha, 0.0)[:, None] * dr
            full = accepted & (alpha == amax) & (block >= 0)
            Wr = Wl[r]
            Wr[np.flatnonzero(full), block[full]] = True
            Wl[r] = Wr
            lm[r] = lnew
            Lv[r] = np.where(accepted, newL, Lv[r])
            # no progress possible (rounding): a KKT point if the decrement is negligible and
            # no active multiplier is negative; the caller's KKT check has the last word
            stuck = r[~accepted]
            neg = (np.where(Wl[stuck], mu_n[stuck], 0.0) < -1e-10).any(axis=1) \
                if mu.shape[1] else np.zeros(stuck.size, bool)
            done[live[stuck]] = True
            conv[live[stuck]] = (dec[stuck] <= 1e-9 * (1.0 + np.abs(Lv[stuck]))) & ~neg
        lam[live], W[live], Lval[live] = lm, Wl, Lv
    return lam, conv, it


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
