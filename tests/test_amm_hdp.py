"""Pure pieces of the iAMM (adacorl.amm.priors): GEM density, beta*, the truncated row factors."""
import numpy as np
import pytest
from scipy.integrate import dblquad
from scipy.optimize import approx_fprime
from scipy.special import digamma

from adacorl import InvalidConfigError
from adacorl.amm.priors import (HDPPrior, beta_objective, gem_mean, stick_log_prior, update_beta,
                             used_states)
from adacorl.amm.posterior import DirichletPosterior, make_prior
from adacorl.amm.vi import kl_dirichlet


def test_gem_mean_is_a_distribution_with_geometric_sticks():
    b = gem_mean(2.0, 5)
    assert b.shape == (6,) and b.sum() == pytest.approx(1.0)
    assert b[0] == pytest.approx(1 / 3) and b[1] == pytest.approx(2 / 9)
    assert np.all(np.diff(b[:5]) < 0)


def test_stick_prior_k1_is_beta_1_gamma():
    for gamma in (0.5, 1.0, 3.0):
        for b1 in (0.1, 0.5, 0.9):
            val = stick_log_prior(np.array([b1, 1 - b1]), gamma)[0]
            assert val == pytest.approx(np.log(gamma) + (gamma - 1) * np.log(1 - b1))


def _beta_of_v(v1, v2):
    return np.array([v1, (1 - v1) * v2, (1 - v1) * (1 - v2)])


def test_stick_prior_k2_integrates_to_one_over_the_fractions():
    gamma = 2.5
    dens = lambda v2, v1: np.exp(stick_log_prior(_beta_of_v(v1, v2), gamma)[0])  # noqa: E731
    total, _ = dblquad(dens, 0, 1, 0, 1)
    assert total == pytest.approx(1.0, abs=1e-6)


def test_stick_prior_is_bounded_where_the_tail_empties():
    # The density of beta itself grows without bound as r_k -> 0 (its Jacobian); the prior
    # of the fractions stays finite, so emptying states earns nothing (gamma = 1: flat).
    for tail in (1e-2, 1e-6, 1e-10):
        b = np.array([1 - 2 * tail, tail, tail])
        assert stick_log_prior(b, 1.0)[0] == pytest.approx(2 * np.log(1.0))
        assert stick_log_prior(b, 2.0)[0] <= stick_log_prior(gem_mean(2.0, 2), 2.0)[0]


@pytest.mark.parametrize("kappa", [0.0, 3.0])
def test_gradients_match_finite_differences(kappa):
    rng = np.random.default_rng(0)
    beta = rng.dirichlet(np.ones(5))
    for gamma in (0.7, 2.0):
        g = stick_log_prior(beta, gamma)[1]
        num = approx_fprime(beta, lambda b: stick_log_prior(b, gamma)[0], 1e-7)
        np.testing.assert_allclose(g, num, rtol=1e-4, atol=1e-4)
    sum_elog = -rng.gamma(2.0, size=5) * 7
    own = np.array([2.0, 1.0, 3.0, 1.0])
    f = lambda b: beta_objective(b, 1.5, 2.0, 9, sum_elog, kappa, own)  # noqa: E731
    num = approx_fprime(beta, lambda b: f(b)[0], 1e-7)
    np.testing.assert_allclose(f(beta)[1], num, rtol=1e-4, atol=1e-3)


def test_beta_objective_with_kappa_is_the_sum_of_sticky_dirichlet_rows():
    from scipy.stats import dirichlet
    rng = np.random.default_rng(3)
    K, alpha, kappa = 3, 1.7, 2.5
    beta = rng.dirichlet(np.ones(K + 1))
    owners = [0, 0, 1, 2, 2, 2]  # T_x rows and their latent state
    thetas = rng.dirichlet(np.ones(K + 1), size=len(owners))
    sum_elog = np.log(thetas).sum(0)  # a point-mass q: E_q[ln theta] = ln theta
    n_own = np.bincount(owners, minlength=K).astype(float)

    def direct(b):
        return sum(dirichlet.logpdf(t, alpha * b + kappa * np.eye(K + 1)[o])
                   for t, o in zip(thetas, owners)) + stick_log_prior(b, 1.3)[0]

    other = rng.dirichlet(np.ones(K + 1))
    ours = lambda b: beta_objective(b, alpha, 1.3, len(owners), sum_elog, kappa, n_own)[0]  # noqa: E731
    # equal up to terms free of beta: compare differences between two betas
    assert ours(beta) - ours(other) == pytest.approx(direct(beta) - direct(other), rel=1e-9)


def test_update_beta_gives_equally_used_states_equal_weight():
    # Two states with identical rows: beta* must not favour the first (the Jacobian of GEM's
    # density on the simplex did, by about 23 nats per emptied state).
    lam = np.array([20.0, 20.0, 0.3, 0.3, 0.1])
    sum_elog = (digamma(lam) - digamma(lam.sum())) * 8
    best = update_beta(gem_mean(1.0, 4), 2.0, 1.0, 8, sum_elog)
    assert best[0] == pytest.approx(best[1], rel=1e-3)
    assert best[0] + best[1] > 0.6


def test_update_beta_maximises_on_the_simplex():
    rng = np.random.default_rng(1)
    K = 4
    # rows that spent most mass on states 0 and 1
    lam = np.array([30.0, 20.0, 0.5, 0.5, 0.2])
    rows = np.tile(lam, (6, 1)) * rng.uniform(0.8, 1.2, size=(6, 5))
    sum_elog = (digamma(rows) - digamma(rows.sum(1, keepdims=True))).sum(0)
    start = gem_mean(1.0, K)
    own = np.array([2.0, 2.0, 1.0, 1.0])
    for kappa in (0.0, 4.0):
        best = update_beta(start, 2.0, 1.0, 6, sum_elog, kappa, own)
        assert best.sum() == pytest.approx(1.0) and np.all(best > 0)
        f = lambda b: beta_objective(b, 2.0, 1.0, 6, sum_elog, kappa, own)[0]  # noqa: E731
        assert f(best) >= f(start)
        for _ in range(50):  # no random point of the simplex does better
            assert f(rng.dirichlet(np.ones(K + 1))) <= f(best) + 1e-8
    best = update_beta(start, 2.0, 1.0, 6, sum_elog)
    f = lambda b: beta_objective(b, 2.0, 1.0, 6, sum_elog)[0]  # noqa: E731
    assert f(best) >= f(start)
    for _ in range(50):  # no random point of the simplex does better
        assert f(rng.dirichlet(np.ones(K + 1))) <= f(best) + 1e-8
    assert best[0] + best[1] > 0.5  # the used states get the weight


def test_hdp_prior_rest_enters_expected_log_and_kl():
    fam = HDPPrior(3, 2, 2, alpha=2.0, gamma=1.0)
    assert fam.rest == pytest.approx(2.0 * 0.125)
    np.testing.assert_allclose(fam.prior.b_x, 2.0 * gem_mean(1.0, 3)[:3])
    lam = DirichletPosterior(b_x=[2.0, 1.0, 0.5], T_x=np.ones((3, 2, 2, 3)), pi=np.ones((3, 2, 2)))
    el = fam.expected_log(lam)
    assert el["b_x"][0] == pytest.approx(digamma(2.0) - digamma(3.5 + fam.rest))
    assert np.all(np.exp(el["T_x"]).sum(-1) < np.exp(lam.expected_log()["T_x"]).sum(-1))
    full = kl_dirichlet(np.append(lam.b_x, fam.rest), np.append(fam.prior.b_x, fam.rest))
    assert fam._kl_rows(lam.b_x, fam.prior.b_x) == pytest.approx(float(full))


def test_fixed_uniform_beta_without_rest_is_the_dirichlet_prior():
    fam = HDPPrior(3, 2, 2, alpha=3.0, beta=np.full(3, 1 / 3))
    assert fam.rest == 0.0 and not fam.learn_beta
    np.testing.assert_allclose(fam.prior.T_x, 1.0)


def test_used_states_rule():
    assert list(used_states(np.array([50.0, 45.0, 4.0, 1.0]), 0.02)) == [0, 1, 2]
    assert list(used_states(np.array([50.0, 45.0, 4.0, 1.0]), 0.05)) == [0, 1]


@pytest.mark.parametrize("kw,name", [
    (dict(truncation=0), "truncation"), (dict(gamma=0.0), "gamma"), (dict(gamma=-1.0), "gamma"),
    (dict(alpha=0.0), "alpha"), (dict(alpha=-2.0), "alpha"), (dict(beta=[0.5, 0.6]), "beta"),
])
def test_bad_hdp_options_name_the_argument(kw, name):
    args = dict(truncation=2, alpha=1.0, gamma=1.0)
    args.update(kw)
    K = args.pop("truncation")
    with pytest.raises(InvalidConfigError, match=name):
        HDPPrior(K, 3, 2, **args)


def test_sticky_prior_adds_kappa_to_each_rows_own_state():
    p = make_prior(3, 2, 2, alpha=0.5, kappa=4.0)
    for x in range(3):
        np.testing.assert_allclose(p.T_x[x, :, :, x], 4.5)
        np.testing.assert_allclose(np.delete(p.T_x[x], x, axis=-1), 0.5)
    np.testing.assert_allclose(p.b_x, 0.5)  # the initial state is never sticky
    fam = HDPPrior(3, 2, 2, alpha=2.0, kappa=1.5)
    ab = 2.0 * fam.beta[:3]
    np.testing.assert_allclose(fam.prior.T_x[1, 0, 1], ab + 1.5 * np.eye(3)[1])


@pytest.mark.parametrize("kw,msg", [
    (dict(kappa=-1.0), "kappa: must be finite and >= 0"), (dict(kappa="big"), "kappa: expected a number"),
    (dict(kappa=float("nan")), "kappa"), (dict(kappa=1e13), "kappa: must be <="),
    (dict(kappa=2.0, tx_depends_on=("s", "a")), "kappa: a sticky prior"),
])
def test_bad_kappa_names_the_argument(kw, msg):
    with pytest.raises(InvalidConfigError, match=msg):
        make_prior(2, 3, 2, **kw)
    with pytest.raises(InvalidConfigError, match=msg):
        HDPPrior(2, 3, 2, **kw)
