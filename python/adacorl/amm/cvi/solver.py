"""``CVIRowSolver``: constrained variational inference for the AMM's global step (Sec. 4.7.2).

For every Dirichlet row with constraints, the global step solves Eq. 4.34
(:mod:`adacorl.amm.cvi.problem`): the feasible Dirichlet closest to the unconstrained
posterior ``Dir(e)``, ``e = prior + expected counts``. For thousands of rows:

* rows whose closed form ``lambda = e`` is already feasible keep it (it IS the constrained
  optimum: the unconstrained maximiser is feasible);
* rows whose previous solution still meets the KKT conditions for the new ``e`` keep it (late
  VI iterations barely move the counts);
* rows with identical ``e`` and constraints are solved once;
* the rest go to the fast solver (:mod:`adacorl.amm.cvi.fast`) all at once, warm-started from
  their previous solution or from the LP start (:func:`adacorl.amm.cvi.fast.segment_start`):
  ~5 batched iterations per warm VI step, ~0.1 s of CPU for 2,000 rows instead of ~4 s
  with SLSQP. Every answer is checked (KKT residual, feasibility, ``L`` not below the warm
  start); rows that fail go to SLSQP (:mod:`adacorl.amm.cvi.slsqp`), the reference, whose
  answer is also never worse than the warm start, so the global step never lowers the ELBO.

Infeasible constraint sets are rejected by an LP on ``theta`` in the simplex, once per
distinct constraint structure, before any optimisation
(:func:`adacorl.amm.cvi.problem.check_feasible`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Iterator

import numpy as np

from ...errors import InvalidConfigError
from ..constraints import CompiledConstraints, ConstraintSet, RowGroup
from . import fast
from .problem import (FEAS_TOL, SUM_MAX, check_feasible, kkt_residual_rows, lp_center,
                      row_objective, violation)
from .slsqp import solve_row

__all__ = ["CVIRowSolver", "CallStats"]


@dataclass
class CallStats:
    """What one global step did for one parameter: rows constrained, rows already feasible at
    the closed form, rows whose previous solution still meets the KKT conditions, distinct
    rows optimised (``n_solved`` = ``n_fast`` by the fast solver + ``n_slsqp`` by SLSQP, the
    reference and fallback), the fast solver's batched iterations (``n_fast_iter``, summed
    over batches), SLSQP iterations (``n_iter``), rows left infeasible, wall and CPU
    seconds."""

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
class _OpenRows:
    """Rows of one constraint group whose closed form is infeasible."""

    index: int  # the group's position in ``compiled.rows_of(param)``
    group: RowGroup
    rows: np.ndarray  # (R,) flat row indices into the parameter's rows


@dataclass
class _Problems:
    """The distinct problems of one group: ``e[u]`` is solved once for every row
    ``rows[inverse == u]``; ``first[u]`` is one of those rows (its warm start)."""

    index: int
    group: RowGroup
    e: np.ndarray  # (U, n) distinct e
    first: np.ndarray  # (U,) flat row of each distinct e
    inverse: np.ndarray  # (R,) distinct problem of every row
    rows: np.ndarray  # (R,) flat rows
    lam: np.ndarray = field(init=False)  # (U, n) answers
    accepted: np.ndarray = field(init=False)  # (U,) fast answer accepted
    feasible: np.ndarray = field(init=False)  # (U, n) rejected but feasible fast answers (NaN)

    def __post_init__(self) -> None:
        self.lam = np.empty_like(self.e)
        self.accepted = np.zeros(self.e.shape[0], bool)
        self.feasible = np.full_like(self.e, np.nan)

    @classmethod
    def of(cls, open_rows: _OpenRows, e_all: np.ndarray) -> "_Problems":
        todo = open_rows.rows
        uniq, first, inverse = np.unique(e_all[todo], axis=0, return_index=True,
                                         return_inverse=True)
        return cls(open_rows.index, open_rows.group, uniq, todo[first], inverse.reshape(-1),
                   todo)


@dataclass
class _Batch:
    """Groups of one ``(n, m_eq)`` stacked for one vectorised solve: ``members[j]`` holds
    ``sizes[j]`` consecutive rows; every row carries its group's constraints ``A_eq (B, m_eq,
    n)``, ``A_in (B, m_in, n)`` (fewer inequalities padded with all-zero rows: ``0 >= 0`` is
    never violated, never binding, multiplier 0)."""

    members: list[int]
    sizes: list[int]
    A_eq: np.ndarray
    A_in: np.ndarray

    def slices(self) -> Iterator[tuple[int, slice]]:
        at = 0
        for k, m in zip(self.members, self.sizes):
            yield k, slice(at, at + m)
            at += m


def _batches(items: list[tuple[RowGroup, int]]) -> Iterator[_Batch]:
    """Batches of constraint groups, ``items[k] = (group, number of its rows)``, in order."""
    by_size: dict[tuple[int, int], list[int]] = {}
    for k, (g, _m) in enumerate(items):
        by_size.setdefault((g.A_eq.shape[1], g.A_eq.shape[0]), []).append(k)
    for (n, m_eq), ks in by_size.items():
        sizes = [items[k][1] for k in ks]
        m_in = max(items[k][0].A_in.shape[0] for k in ks)
        A_eq = np.concatenate([np.broadcast_to(items[k][0].A_eq, (items[k][1], m_eq, n))
                               for k in ks])
        A_in = np.zeros((sum(sizes), m_in, n))
        at = 0
        for k in ks:
            g, m = items[k]
            A_in[at:at + m, :g.A_in.shape[0]] = g.A_in
            at += m
        yield _Batch(ks, sizes, A_eq, A_in)


@dataclass
class CVIRowSolver:
    """The ``row_solver`` of :func:`adacorl.amm.vi.global_update` for a constraint set.

    Build with :meth:`from_constraints` (validates, checks feasibility by LP). Called as
    ``solver(param_name, prior_rows, counts_rows)`` with rows flattened row-major
    (``(n_rows, n_outcomes)``); returns the constrained Dirichlet parameters of every row of
    ``param_name`` (unconstrained rows keep ``prior + counts``), or ``None`` when the parameter
    carries no constraint. Keeps each row's last solution as its next warm start, and keeps it
    outright when it still meets the KKT conditions for the new ``e`` (relative stationarity
    below ``kkt_skip``); ``stats_`` lists one :class:`CallStats` per call.

    ``fast=True`` (default) first solves all rows at once with the fast solver; a row's
    answer is kept only when it passes the KKT check (relative stationarity <=
    ``fast_kkt_tol``, multipliers >= 0, violation <= ``FEAS_TOL``) and its ``L`` is not below
    its warm start's. Every other row goes to SLSQP (``method``, ``tol``, ``max_iter``), so
    answers never get worse.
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
        open_rows = self._closed_form_infeasible(groups, shape, e_all, st)
        if prev is not None and self.kkt_skip > 0 and open_rows:
            open_rows = self._keep_warm_optimal(open_rows, prev, e_all, out, st)
        problems = [_Problems.of(o, e_all) for o in open_rows]
        if self.fast and problems:
            st.n_fast_iter = self._fast(name, problems, prev)
        for p in problems:
            n_fast = int(p.accepted.sum())
            st.n_fast += n_fast
            st.n_solved += n_fast
            for u in np.flatnonzero(~p.accepted):
                self._slsqp(name, p, u, prev, st)
            out[p.rows] = p.lam[p.inverse]
        st.seconds = time.perf_counter() - t0
        st.cpu_seconds = time.process_time() - c0
        self.stats_.append(st)
        self._cache[name] = out.copy()
        return out

    # ------------------------------------------------------------------ the steps
    @staticmethod
    def _closed_form_infeasible(groups: list[RowGroup], shape: tuple[int, ...],
                                e_all: np.ndarray, st: CallStats) -> list[_OpenRows]:
        open_rows = []
        for gi, g in enumerate(groups):
            flat = np.ravel_multi_index(tuple(g.rows.T), shape[:-1])
            e = e_all[flat]
            st.n_rows += flat.size
            ok = violation(e / e.sum(axis=1, keepdims=True), g.A_eq, g.A_in) <= 0.0
            st.n_feasible += int(ok.sum())
            if not ok.all():
                open_rows.append(_OpenRows(gi, g, flat[~ok]))
        return open_rows

    def _keep_warm_optimal(self, open_rows: list[_OpenRows], prev: np.ndarray,
                           e_all: np.ndarray, out: np.ndarray, st: CallStats) -> list[_OpenRows]:
        """Keep previous solutions that meet the KKT conditions for the new ``e`` as tightly
        as SLSQP's own answers do (one batched check per batch of same-sized groups)."""
        still = []
        for b in _batches([(o.group, o.rows.size) for o in open_rows]):
            rows = np.concatenate([open_rows[k].rows for k in b.members])
            warm = prev[rows]
            with np.errstate(all="ignore"):
                stat, min_mu = kkt_residual_rows(warm, e_all[rows], b.A_eq, b.A_in)
                feas = violation(warm / warm.sum(axis=1, keepdims=True), b.A_eq, b.A_in)
            keep = (stat <= self.kkt_skip) & (min_mu >= -1e-9) & (feas <= FEAS_TOL)
            out[rows[keep]] = warm[keep]
            st.n_warm_optimal += int(keep.sum())
            for k, sl in b.slices():
                left = open_rows[k].rows[~keep[sl]]
                if left.size:
                    still.append(_OpenRows(open_rows[k].index, open_rows[k].group, left))
        return sorted(still, key=lambda o: o.index)

    def _center(self, name: str, p: _Problems) -> np.ndarray:
        """The fast solver's LP start of a group: a point away from every inequality's face
        (:func:`lp_center` with slacks), else the feasibility check's interior point."""
        key = (name, p.index)
        if key not in self._centers:
            t, theta = lp_center(p.group.A_eq, p.group.A_in, p.e.shape[1], slacks=True)
            self._centers[key] = theta if t > 1e-12 else self.interior[key]
        return self._centers[key]

    def _fast(self, name: str, problems: list[_Problems], prev: np.ndarray | None) -> int:
        """Vectorised solve of every distinct problem, same-sized groups in one batch. Writes
        accepted answers into ``p.lam`` (marked in ``p.accepted``) and answers that are
        feasible but failed the KKT check into ``p.feasible`` (kept if SLSQP does no better:
        with linearly dependent active constraints the least-squares multipliers of the check
        can split into a negative one at a true optimum); returns the batched iterations."""
        total = 0
        for b in _batches([(p.group, p.e.shape[0]) for p in problems]):
            E = np.concatenate([problems[k].e for k in b.members])
            rows = np.concatenate([problems[k].first for k in b.members])
            center = np.repeat(np.stack([self._center(name, problems[k]) for k in b.members]),
                               b.sizes, axis=0)
            lam0 = fast.segment_start(E, b.A_eq, b.A_in, center)
            warm_ok = np.zeros(E.shape[0], bool)
            if prev is not None:
                warm = prev[rows]
                with np.errstate(all="ignore"):
                    viol = violation(warm / warm.sum(axis=1, keepdims=True), b.A_eq, b.A_in)
                warm_ok = np.all(np.isfinite(warm) & (warm > 0), axis=1) & (viol <= FEAS_TOL)
                lam0[warm_ok] = warm[warm_ok]
            with np.errstate(all="ignore"):
                lam, conv, n_it = fast.solve_rows(E, b.A_eq, b.A_in, lam0,
                                                  max_iter=self.fast_max_iter)
            total += n_it
            good = conv & np.all(np.isfinite(lam) & (lam > 0), axis=1)
            good &= lam.sum(axis=1) <= SUM_MAX
            # the independent check of the whole batch (per-row constraints)
            ok = good.copy()
            with np.errstate(all="ignore"):
                viol = violation(lam / lam.sum(axis=1, keepdims=True), b.A_eq, b.A_in)
                L_new, L_start = row_objective(lam, E), row_objective(lam0, E)
            idx = np.flatnonzero(ok)
            if idx.size:
                with np.errstate(all="ignore"):
                    stat, min_mu = kkt_residual_rows(lam[idx], E[idx], b.A_eq[idx], b.A_in[idx])
                ok[idx] = ((stat <= self.fast_kkt_tol) & (min_mu >= -1e-9)
                           & (viol[idx] <= FEAS_TOL)
                           & (~warm_ok[idx] | (L_new[idx] >= L_start[idx]
                                               - 1e-12 * np.abs(L_start[idx]))))
            # rejected but feasible, and never below the warm start: SLSQP's rival
            rival = good & ~ok & (viol <= FEAS_TOL) & (~warm_ok | (L_new >= L_start))
            for k, sl in b.slices():
                p = problems[k]
                p.lam[ok[sl]] = lam[sl][ok[sl]]
                p.accepted[:] = ok[sl]
                p.feasible[rival[sl]] = lam[sl][rival[sl]]
        return total

    def _slsqp(self, name: str, p: _Problems, u: int, prev: np.ndarray | None,
               st: CallStats) -> None:
        """Problem ``u`` of ``p`` by SLSQP; a feasible fast answer wins when it is better."""
        e = p.e[u]
        lam0 = None if prev is None else prev[p.first[u]]
        with np.errstate(all="ignore"):  # SLSQP trial points may overflow exp()
            sol = solve_row(e, p.group.A_eq, p.group.A_in, lam0, method=self.method,
                            tol=self.tol, max_iter=self.max_iter,
                            fallback=self.interior[(name, p.index)])
        p.lam[u] = sol.lam
        alt = p.feasible[u]
        if np.all(np.isfinite(alt)) and (sol.violation > FEAS_TOL
                                         or row_objective(alt, e) > row_objective(sol.lam, e)):
            p.lam[u] = alt
            sol.violation = 0.0
        st.n_solved += 1
        st.n_slsqp += 1
        st.n_iter += sol.n_iter
        st.n_failed += int(sol.violation > FEAS_TOL)
