"""CVI's fast solver (adacorl.amm.cvi.fast) against SLSQP, the reference."""

import numpy as np
import pytest

from adacorl.amm import AMMLearner
from adacorl.amm.cvi.fast import segment_start, solve_rows
from adacorl.amm.cvi.problem import lp_center, row_gradient, violation
from adacorl.amm.constraints import ConstraintSet, lower, ratio, upper, value
from adacorl.amm.cvi import CVIRowSolver, kkt_residual, row_objective, solve_row
from adacorl.errors import InfeasibleConstraintsError

from _cvi_synth import random_amm, sample


def _random_set(rng, n):
    """1-3 random C1-C4 constraints on a pi row with n actions; None if infeasible."""
    items = []
    for _ in range(rng.integers(1, 4)):
        kind = rng.choice(["ratio", "value", "upper", "lower"], p=[0.2, 0.1, 0.4, 0.3])
        i = int(rng.integers(n))
        if kind == "ratio":
            j = int((i + rng.integers(1, n)) % n)
            items.append(ratio("pi", i, j, float(rng.uniform(0.3, 3.0)), x=0, s=0))
        elif kind == "value":
            items.append(value("pi", i, float(rng.uniform(0.05, 0.6)), x=0, s=0))
        elif kind == "upper":
            items.append(upper("pi", i, float(rng.choice([1e-3, 0.05, 0.2])), x=0, s=0))
        else:
            items.append(lower("pi", i, float(rng.uniform(0.2, 0.8)), x=0, s=0))
    try:
        solver = CVIRowSolver.from_constraints(ConstraintSet(items), 1, 1, n)
    except InfeasibleConstraintsError:
        return None
    return solver


def _cases(seed, n_sets):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n_sets:
        n = int(rng.integers(2, 7))
        solver = _random_set(rng, n)
        if solver is not None:
            out.append((n, solver, rng.gamma(1.0, 8.0, size=(12, n)) + rng.uniform(0.1, 1.0)))
    return out


def test_fast_matches_slsqp_on_random_rows_and_constraints():
    worst = 0.0
    for n, solver, E in _cases(0, 25):
        g = solver.compiled.groups["pi"][0]
        t, c = lp_center(g.A_eq, g.A_in, n, slacks=True)
        c = solver.interior[("pi", 0)] if t <= 1e-12 else c
        lam, conv, _ = solve_rows(E, g.A_eq, g.A_in, segment_start(E, g.A_eq, g.A_in, c))
        assert conv.all()
        theta = lam / lam.sum(axis=1, keepdims=True)
        assert violation(theta, g.A_eq, g.A_in).max() <= 1e-9
        for b in range(E.shape[0]):
            with np.errstate(all="ignore"):  # SLSQP's trial points may overflow exp()
                ref = solve_row(E[b], g.A_eq, g.A_in, fallback=solver.interior[("pi", 0)])
            lf, lr = row_objective(lam[b], E[b]), row_objective(ref.lam, E[b])
            worst = max(worst, (lr - lf) / abs(lr))  # > 0 only if the fast answer is worse
            k = kkt_residual(lam[b], E[b], g.A_eq, g.A_in)
            assert k["stationarity"] < 1e-8 and k["min_mu"] > -1e-9
    assert worst <= 1e-8


def test_fast_path_is_used_and_agrees_with_slsqp_path():
    for n, solver, E in _cases(1, 10):
        prior, counts = np.full((1, n), 0.5), E[:1] - 0.5
        fast = solver("pi", prior, counts)
        st = solver.stats_[-1]
        slow = CVIRowSolver(solver.compiled, solver.interior, fast=False)("pi", prior, counts)
        if st.n_feasible:  # the closed form was feasible: nothing to optimise
            np.testing.assert_array_equal(fast, prior + counts)
            continue
        assert st.n_fast == st.n_solved == 1 and st.n_slsqp == 0 and st.n_fast_iter > 0
        e = (prior + counts)[0]
        assert row_objective(fast[0], e) >= row_objective(slow[0], e) - 1e-8 * abs(
            row_objective(slow[0], e))


def test_groups_with_equal_sizes_share_one_batch():
    K, S, A = 4, 5, 3
    cs = ConstraintSet([upper("T_x", (x + 1) % K, 1e-3, x=x) for x in range(K)]
                       + [lower("T_x", x, 0.7, x=x) for x in range(K)])
    solver = CVIRowSolver.from_constraints(cs, K, S, A)
    ref = CVIRowSolver.from_constraints(cs, K, S, A, fast=False)
    rng = np.random.default_rng(2)
    prior = np.full((K * S * A, K), 0.5)
    counts = rng.gamma(1, 6, size=prior.shape)
    out, want = solver("T_x", prior, counts), ref("T_x", prior, counts)
    st = solver.stats_[-1]
    assert len(solver.compiled.groups["T_x"]) == K
    assert st.n_fast == st.n_solved and st.n_slsqp == 0
    assert st.n_fast_iter < 40  # one batch for all four groups, not four runs
    e = prior + counts
    lf, lr = row_objective(out, e), row_objective(want, e)
    assert np.all(lf >= lr - 1e-8 * np.abs(lr))
    theta = (out / out.sum(1, keepdims=True)).reshape(K, S, A, K)
    for x in range(K):
        assert np.all(theta[x, :, :, (x + 1) % K] <= 1e-3 + 1e-9)
        assert np.all(theta[x, :, :, x] >= 0.7 - 1e-9)


def test_rows_the_fast_solver_cannot_finish_fall_back_to_slsqp():
    cs = ConstraintSet([upper("T_x", 3, 1e-3, x=0), lower("T_x", 0, 0.7, x=0)])
    solver = CVIRowSolver.from_constraints(cs, 4, 3, 2, fast_max_iter=1)
    rng = np.random.default_rng(3)
    prior = np.full((4 * 3 * 2, 4), 0.5)
    counts = rng.gamma(1, 5, size=prior.shape)
    out = solver("T_x", prior, counts)
    st = solver.stats_[-1]
    assert st.n_slsqp > 0 and st.n_fast + st.n_slsqp == st.n_solved and st.n_failed == 0
    g = solver.compiled.groups["T_x"][0]
    for r in range(6):
        k = kkt_residual(out[r], (prior + counts)[r], g.A_eq, g.A_in)
        assert k["violation"] <= 1e-9 and k["stationarity"] < 1e-6 and k["min_mu"] > -1e-6


def test_warm_start_never_lowers_the_objective():
    cs = ConstraintSet([upper("T_x", 3, 1e-3, x=0), lower("T_x", 0, 0.6, x=0)])
    g = cs.compile(4, 1, 1).groups["T_x"][0]
    rng = np.random.default_rng(4)
    E = rng.gamma(1, 6, size=(50, 4)) + 0.3
    lam0 = segment_start(E, g.A_eq, g.A_in, lp_center(g.A_eq, g.A_in, 4, slacks=True)[1])
    first, _, _ = solve_rows(E, g.A_eq, g.A_in, lam0)
    E2 = E * rng.uniform(0.7, 1.4, size=E.shape)  # the counts move between VI iterations
    second, conv, it = solve_rows(E2, g.A_eq, g.A_in, first)
    assert conv.all() and it < 15
    assert np.all(row_objective(second, E2) >= row_objective(first, E2) - 1e-12)


@pytest.mark.parametrize("fast", [True, False])
def test_learner_gives_the_same_fit_with_either_path(fast):
    K, S, A = 3, 4, 3
    b_x, T_x, T_s, pi = random_amm(5, K, S, A)
    data = sample(b_x, T_x, T_s, pi, 5, 30, seed=7).without_labels()
    cs = ConstraintSet([upper("T_x", 2, 0.01, x=0), lower("T_x", 1, 0.9, x=1),
                        ratio("pi", 0, 1, 0.5, x=2, s=None)])
    ref = AMMLearner(K, constraints=CVIRowSolver.from_constraints(cs, K, S, A, fast=False),
                     max_iter=8, random_state=0).fit(data, T_s)
    m = AMMLearner(K, constraints=CVIRowSolver.from_constraints(cs, K, S, A, fast=fast),
                   max_iter=8, random_state=0).fit(data, T_s)
    np.testing.assert_allclose(m.elbo_, ref.elbo_, rtol=1e-7)
    assert np.all(np.diff(m.elbo_) >= -1e-9 * np.abs(m.elbo_[:-1]))
    if fast:
        assert sum(st.n_fast for st in m.row_solver_.stats_) > 0


def test_long_rows_match_slsqp():
    """Rows of 60 entries (the low-rank Newton solve): C3, C4 and a C1 ratio."""
    n = 60
    cs = ConstraintSet([upper("pi", 0, 1e-3, x=0, s=0), lower("pi", 1, 0.5, x=0, s=0),
                        ratio("pi", 2, 3, 2.0, x=0, s=0)])
    solver = CVIRowSolver.from_constraints(cs, 1, 1, n)
    g = solver.compiled.groups["pi"][0]
    rng = np.random.default_rng(6)
    E = rng.gamma(1.0, 3.0, size=(4, n)) + 0.2
    lam, conv, _ = solve_rows(E, g.A_eq, g.A_in,
                              segment_start(E, g.A_eq, g.A_in, lp_center(g.A_eq, g.A_in, n, slacks=True)[1]))
    assert conv.all()
    for b in range(E.shape[0]):
        with np.errstate(all="ignore"):
            ref = solve_row(E[b], g.A_eq, g.A_in, fallback=solver.interior[("pi", 0)])
        lf, lr = row_objective(lam[b], E[b]), row_objective(ref.lam, E[b])
        assert lf >= lr - 1e-8 * abs(lr)
        k = kkt_residual(lam[b], E[b], g.A_eq, g.A_in)
        assert k["violation"] <= 1e-9 and k["stationarity"] < 1e-8 and k["min_mu"] > -1e-9


def test_dependent_active_constraints_are_solved():
    """The same bound twice and a value with a matching lower bound: the active rows are
    linearly dependent (the regularised multiplier block keeps the system solvable)."""
    cs = ConstraintSet([upper("pi", 0, 0.2, x=0, s=0), upper("pi", 0, 0.2, x=0, s=0),
                        value("pi", 1, 0.3, x=0, s=0), lower("pi", 1, 0.3, x=0, s=0)])
    solver = CVIRowSolver.from_constraints(cs, 1, 1, 4)
    rng = np.random.default_rng(7)
    E = rng.gamma(1.0, 5.0, size=(6, 4)) + 0.3
    E[:, 0] += 10.0  # the upper bound binds
    out = solver("pi", np.zeros_like(E)[:1] + 0.3, E[:1] - 0.3)
    g = solver.compiled.groups["pi"][0]
    k = kkt_residual(out[0], E[0], g.A_eq, g.A_in)
    assert k["violation"] <= 1e-9 and k["stationarity"] < 1e-6
    lam, conv, _ = solve_rows(E, g.A_eq, g.A_in,
                              segment_start(E, g.A_eq, g.A_in, solver.interior[("pi", 0)]))
    theta = lam / lam.sum(axis=1, keepdims=True)
    assert np.all(np.isfinite(lam)) and violation(theta, g.A_eq, g.A_in).max() <= 1e-9
    assert conv.sum() >= 5


def _upper_group(n=5):
    cs = ConstraintSet([upper("T_x", n - 1, 1e-3, x=0), upper("T_x", 1, 0.05, x=0)])
    return cs.compile(n, 1, 1).groups["T_x"][0]


@pytest.mark.parametrize("bad, name", [
    (dict(e=np.ones((3, 4))), "A_in"),               # 4 entries, constraints on 5
    (dict(lam0=np.ones((2, 5))), "lam0"),
    (dict(lam0=np.full((3, 5), -1.0)), "lam0"),
    (dict(e=np.full((3, 5), np.nan)), "e"),
    (dict(max_iter=0), "max_iter"),
    (dict(max_iter=2.5), "max_iter"),
    (dict(rtol=-1.0), "rtol"),
    (dict(A_in=np.full((2, 5), np.inf)), "A_in"),
])
def test_solve_rows_names_the_bad_argument(bad, name):
    from adacorl.errors import AdacorlError

    g = _upper_group()
    args = dict(e=np.full((3, 5), 2.0), A_eq=g.A_eq, A_in=g.A_in, lam0=np.ones((3, 5)),
                max_iter=10, rtol=1e-11)
    args.update(bad)
    with pytest.raises(AdacorlError, match=f"^{name}:"):
        solve_rows(**args)


def test_batched_kkt_check_matches_the_one_row_check():
    from adacorl.amm.cvi import kkt_residual_rows

    g = _upper_group()
    rng = np.random.default_rng(5)
    E = rng.gamma(1.0, 6.0, size=(40, 5)) + 0.2
    center = lp_center(g.A_eq, g.A_in, 5, slacks=True)[1]
    lam, conv, _ = solve_rows(E, g.A_eq, g.A_in, segment_start(E, g.A_eq, g.A_in, center))
    assert conv.all()
    # optimal rows, and perturbed (non-optimal) rows with the same active sets
    for L in (lam, lam * rng.uniform(0.9, 1.1, size=lam.shape)):
        stat, min_mu = kkt_residual_rows(L, E, g.A_eq, g.A_in)
        for b in range(E.shape[0]):
            k = kkt_residual(L[b], E[b], g.A_eq, g.A_in)
            assert stat[b] == pytest.approx(k["stationarity"], rel=1e-9, abs=1e-13)
            # the batched check counts inactive inequalities as multipliers 0
            want = min(k["min_mu"], 0.0) / (1 + np.linalg.norm(row_gradient(L[b], E[b])))
            assert min(min_mu[b], 0.0) == pytest.approx(want, rel=1e-9, abs=1e-13)
    # rows that are not Dirichlet parameters fail every check (NaN), the others are kept
    L = lam.copy()
    L[3, 0] = -1.0
    stat, min_mu = kkt_residual_rows(L, E, g.A_eq, g.A_in)
    assert np.isnan(stat[3]) and np.isnan(min_mu[3])
    assert np.all(np.isfinite(np.delete(stat, 3)))
