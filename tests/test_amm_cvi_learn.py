"""CVI inside AMMLearner: constraints hold after fitting in every learning mode, no constraints
gives plain VI, and true constraints improve recovery on random synthetic AMMs."""

import warnings

import numpy as np
import pytest

from _cvi_synth import hamming, match, random_amm, sample, true_constraints, wkl_T_x
from adacorl.amm import AMMLearner
from adacorl.amm.constraints import ConstraintSet, lower, ratio, upper, value
from adacorl.amm.specs import PS1, PS3, PS4
from adacorl.errors import InfeasibleConstraintsError

K, S, A = 3, 4, 3


@pytest.fixture(scope="module")
def problem():
    b_x, T_x, T_s, pi = random_amm(0, K, S, A)
    return T_x, T_s, sample(b_x, T_x, T_s, pi, 6, 30, seed=1)


def _mixed_constraints():
    return ConstraintSet([
        upper("T_x", 2, 0.01, x=0), lower("T_x", 1, 0.9, x=1), ratio("T_x", 0, 1, 0.5, x=2),
        value("pi", 0, 0.3, x=0, s=1), upper("pi", 2, 0.05, x=None, s=0),
    ])


def _mean_violation(model, cs):
    worst = 0.0
    T_x = model.T_x_full()
    for c in cs:
        xs = range(K) if c.x is None else ([c.x] if isinstance(c.x, int) else c.x)
        ss = range(S) if c.s is None else ([c.s] if isinstance(c.s, int) else c.s)
        for x in xs:
            for s in ss:
                th = T_x[x, s] if c.param == "T_x" else model.pi[x, s][None]
                for row in th:
                    t_i = row[c.i]
                    gap = {"upper": t_i - c.b, "lower": c.b - t_i,
                           "value": abs(t_i - c.b),
                           "ratio": abs(t_i - c.b * row[c.j] if c.j is not None else 0)}[c.kind]
                    worst = max(worst, gap)
    return worst


@pytest.mark.parametrize("mode", ["unsupervised", "semi-supervised", "supervised"])
def test_constraints_hold_after_fitting(problem, mode):
    T_x, T_s, data = problem
    if mode == "unsupervised":
        d = data.without_labels()
    elif mode == "semi-supervised":
        d = data.changepoints_from_labels([2, 3], p_c=0.9, random_state=0).keep_labels([0, 1])
    else:
        d = data
    cs = _mixed_constraints()
    m = AMMLearner(K, constraints=cs, max_iter=15, random_state=0).fit(d, T_s)
    assert _mean_violation(m.model_, cs) <= 1e-6
    e = m.elbo_
    assert np.all(np.diff(e) >= -1e-9 * np.abs(e[:-1]))  # the constrained step keeps VI monotone
    assert m.row_solver_.stats_ and all(st.n_failed == 0 for st in m.row_solver_.stats_)


def test_no_constraints_is_plain_vi(problem):
    T_x, T_s, data = problem
    d = data.keep_labels([0])
    plain = AMMLearner(K, max_iter=10, random_state=3).fit(d, T_s)
    loose = ConstraintSet([upper("T_x", 0, 1.0), lower("pi", 1, 0.0)])  # hold everywhere
    for cons in (ConstraintSet([]), [], loose):
        other = AMMLearner(K, max_iter=10, random_state=3, constraints=cons).fit(d, T_s)
        for name, lam in plain.posterior_.items():
            np.testing.assert_array_equal(getattr(other.posterior_, name), lam)
        np.testing.assert_array_equal(other.elbo_, plain.elbo_)


def test_specs_drive_the_learner(problem):
    T_x, T_s, data = problem
    m = AMMLearner(K, constraints=[PS1(0, [2]), PS3(1, 5), PS4(("x",))], max_iter=10,
                   random_state=0).fit(data.without_labels(), T_s)
    assert m.posterior_.T_x.shape == (K, 1, 1, K) and m.tx_depends_on_ == ("x",)
    assert m.model_.T_x[0, 0, 0, 2] <= 1e-3 + 1e-6 and m.model_.T_x[1, 0, 0, 1] >= 0.8 - 1e-6


def test_infeasible_constraints_fail_before_fitting(problem):
    T_x, T_s, data = problem
    cs = ConstraintSet([lower("T_x", 0, 0.8, x=1), upper("T_x", 0, 0.5, x=1)])
    with pytest.raises(InfeasibleConstraintsError, match=r"constraints\[0\].*constraints\[1\]"):
        AMMLearner(K, constraints=cs).fit(data, T_s)


def test_true_constraints_improve_recovery():
    """10 random AMMs (x-only T_x, a random cycle of moves): unsupervised VI with and without
    the true structure (C3 on impossible moves, C4 on stays) from the same data and init."""
    rows = []
    for seed in range(10):
        b_x, T_x, T_s, pi = random_amm(seed, K, S, A)
        data = sample(b_x, T_x, T_s, pi, 6, 30, seed=100 + seed)
        out = []
        for cons in (None, true_constraints(T_x)):
            with warnings.catch_warnings():
                warnings.simplefilter("error", RuntimeWarning)  # the ELBO never decreases
                # random starts (written before k-means became the default): from
                # k-means starts both fits already reach Hamming ~0.30 and tie
                m = AMMLearner(K, tx_depends_on=("x",), constraints=cons, max_iter=40,
                               init="random", random_state=seed).fit(data.without_labels(), T_s)
            perm = match(data.x, m.labels_, K)
            out += [hamming(data.x, m.labels_, K),
                    wkl_T_x(T_x, m.model_.T_x, data.x, data.offsets, perm)]
        rows.append(out)
    h0, kl0, h1, kl1 = np.mean(rows, axis=0)
    assert h1 < h0 and kl1 < kl0
