"""Pure pieces of the iAMM (adacorl.amm.priors): GEM density, beta*, the truncated row factors."""
import numpy as np
import pytest
from scipy.integrate import dblquad
from scipy.optimize import approx_fprime
from scipy.special import digamma

from adacorl import InvalidConfigError
from adacorl.amm.priors import (HDPPrior, beta_objective, gem_log_density, gem_mean, update_beta,
                             used_states)
from adacorl.amm.posterior import DirichletPosterior
from adacorl.amm.vi import kl_dirichlet


def test_gem_mean_is_a_distribution_with_geometric_sticks():
    b = gem_mean(2.0, 5)
    assert b.shape == (6,) and b.sum() == pytest.approx(1.0)
    assert b[0] == pytest.approx(1 / 3) and b[1] == pytest.approx(2 / 9)
    assert np.all(np.diff(b[:5]) < 0)


def test_gem_density_k1_is_beta_1_gamma():
    for gamma in (0.5, 1.0, 3.0):
        for b1 in (0.1, 0.5, 0.9):
            val = gem_log_density(np.array([b1, 1 - b1]), gamma)[0]
            assert val == pytest.approx(np.log(gamma) + (gamma - 1) * np.log(1 - b1))


def test_gem_density_k2_integrates_to_one():
    gamma = 2.5
    dens = lambda b2, b1: np.exp(gem_log_density(np.array([b1, b2, 1 - b1 - b2]), gamma)[0])  # noqa: E731
    total, _ = dblquad(dens, 0, 1, 0, lambda b1: 1 - b1)
    assert total == pytest.approx(1.0, abs=1e-6)


def test_gradients_match_finite_differences():
    rng = np.random.default_rng(0)
    beta = rng.dirichlet(np.ones(5))
    for gamma in (0.7, 2.0):
        g = gem_log_density(beta, gamma)[1]
        num = approx_fprime(beta, lambda b: gem_log_density(b, gamma)[0], 1e-7)
        np.testing.assert_allclose(g, num, rtol=1e-4, atol=1e-4)
    sum_elog = -rng.gamma(2.0, size=5) * 7
    g = beta_objective(beta, 1.5, 2.0, 7, sum_elog)[1]
    num = approx_fprime(beta, lambda b: beta_objective(b, 1.5, 2.0, 7, sum_elog)[0], 1e-7)
    np.testing.assert_allclose(g, num, rtol=1e-4, atol=1e-3)


def test_update_beta_maximises_on_the_simplex():
    rng = np.random.default_rng(1)
    K = 4
    # rows that spent most mass on states 0 and 1
    lam = np.array([30.0, 20.0, 0.5, 0.5, 0.2])
    rows = np.tile(lam, (6, 1)) * rng.uniform(0.8, 1.2, size=(6, 5))
    sum_elog = (digamma(rows) - digamma(rows.sum(1, keepdims=True))).sum(0)
    start = gem_mean(1.0, K)
    best = update_beta(start, 2.0, 1.0, 6, sum_elog)
    assert best.sum() == pytest.approx(1.0) and np.all(best > 0)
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
