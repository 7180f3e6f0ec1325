"""Blocked Gibbs sampler with FFBS (Alg. 4.2) and its agreement with VI."""

import itertools

import numpy as np
import pytest

from adacorl.amm import AgentMarkovModel
from adacorl.amm.learners.gibbs import GibbsSampler, sample_dirichlet_rows
from adacorl.amm.learners import AMMLearner
from adacorl.errors import InvalidConfigError, InvalidDataError

K, S, A = 2, 3, 3


def separated_model(seed: int = 0) -> AgentMarkovModel:
    """Two latent states with almost disjoint policies: the posterior is well identified."""
    rng = np.random.default_rng(seed)
    T_s = rng.dirichlet(np.ones(S), size=(S, A))
    pi = np.empty((K, S, A))
    pi[0] = [0.85, 0.10, 0.05]
    pi[1] = [0.05, 0.10, 0.85]
    T_x = np.empty((K, S, A, K))
    T_x[0] = [0.9, 0.1]
    T_x[1] = [0.1, 0.9]
    return AgentMarkovModel(np.array([0.5, 0.5]), T_x, T_s, pi)


def best_perm(true_x, pred_x):
    return min(itertools.permutations(range(K)),
               key=lambda p: np.mean(np.asarray(p)[pred_x] != true_x))


def relabel(m: AgentMarkovModel, perm) -> dict:
    inv = np.argsort(np.asarray(perm))
    return {"b_x": m.b_x[inv], "T_x": m.T_x_full()[inv][..., inv], "pi": m.pi[inv]}


def test_dirichlet_rows_sum_to_one_and_have_the_right_mean():
    rng = np.random.default_rng(0)
    lam = np.array([[[1.0, 3.0, 6.0]], [[0.5, 0.5, 9.0]]])
    draws = np.stack([sample_dirichlet_rows(lam, rng) for _ in range(4000)])
    np.testing.assert_allclose(draws.sum(axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(draws.mean(axis=0), lam / lam.sum(-1, keepdims=True), atol=0.01)
    tiny = sample_dirichlet_rows(np.full((50, 3), 1e-4), rng)  # Gammas underflow to 0
    np.testing.assert_allclose(tiny.sum(axis=-1), 1.0, atol=1e-12)


def test_fully_labelled_chain_keeps_labels_and_samples_the_exact_posterior():
    m = separated_model(1)
    data = m.sample(5, 30, seed=2)
    g = GibbsSampler(K, alpha=1.0, rho=1.0, n_samples=400, burn_in=0, random_state=0).fit(
        data, m.T_s)
    assert np.all(g.x_samples_ == data.x)
    exact = AMMLearner(K).fit(data, m.T_s)
    np.testing.assert_array_equal(g.posterior_.pi, exact.posterior_.pi)
    np.testing.assert_allclose(g.model_.pi, exact.model_.pi, atol=0.03)


def test_labelled_steps_stay_clamped_in_every_sample():
    m = separated_model(0)
    truth = m.sample(4, 25, seed=3)
    x = np.where(np.arange(truth.n_steps) % 3 == 0, truth.x, -1)
    data = truth.with_labels(x)
    g = GibbsSampler(K, n_samples=5, burn_in=5, random_state=1).fit(data, m.T_s)
    lab = x >= 0
    assert np.all(g.x_samples_[:, lab] == x[lab])
    assert g.x_samples_.shape == (5, data.n_steps) and len(g.samples_) == 5
    assert g.log_likelihood_.shape == (10,)


def test_certain_changepoints_forbid_switches_in_samples():
    m = separated_model(0)
    data = m.sample(3, 20, seed=4).without_labels()
    c = np.where(np.arange(data.n_steps) % 20 == 19, -1, 1)
    data = data.with_changepoints(c, p_c=1.0)
    g = GibbsSampler(K, n_samples=10, burn_in=5, random_state=2).fit(data, m.T_s)
    for xs in g.x_samples_:
        for piece in data.split(xs):
            assert np.all(piece == piece[0])


def test_same_seed_same_chain():
    m = separated_model(0)
    data = m.sample(3, 20, seed=5).without_labels()
    a = GibbsSampler(K, n_samples=5, burn_in=2, random_state=9).fit(data, m.T_s)
    b = GibbsSampler(K, n_samples=5, burn_in=2, random_state=9).fit(data, m.T_s)
    np.testing.assert_array_equal(a.x_samples_, b.x_samples_)
    np.testing.assert_array_equal(a.model_.pi, b.model_.pi)


def test_gibbs_and_vi_posterior_means_agree():
    m = separated_model(2)
    truth = m.sample(12, 60, seed=6)
    data = truth.without_labels()
    tied = ("x",)  # T_x(x' | x): few, well-populated rows, so the posterior is well identified
    g = GibbsSampler(K, n_samples=150, burn_in=50, tx_depends_on=tied, random_state=0).fit(
        data, m.T_s)
    v = AMMLearner(K, n_init=2, init="gibbs", gibbs_iter=10, tx_depends_on=tied,
                   random_state=0).fit(data, m.T_s)
    pg = relabel(g.model_, best_perm(truth.x, g.labels_))
    pv = relabel(v.model_, best_perm(truth.x, v.labels_))
    for name in ("b_x", "T_x", "pi"):
        assert np.abs(pg[name] - pv[name]).max() < 0.08, name
    assert np.abs(pv["pi"] - m.pi).max() < 0.15  # both near the truth, too


@pytest.mark.parametrize("kwargs, name", [
    (dict(n_latent=0), "n_latent"),
    (dict(n_samples=0), "n_samples"),
    (dict(burn_in=-1), "burn_in"),
    (dict(alpha=0.0), "alpha"),
    (dict(rho=float("nan")), "rho"),
    (dict(random_state="seed"), "random_state"),
])
def test_bad_config_names_the_argument(kwargs, name):
    m = separated_model(0)
    data = m.sample(2, 5, seed=0)
    kw = dict(n_latent=K, n_samples=2, burn_in=0)
    kw.update(kwargs)
    with pytest.raises(InvalidConfigError, match=rf"^{name}: "):
        GibbsSampler(**kw).fit(data, m.T_s)


def test_bad_data_names_the_argument():
    m = separated_model(0)
    with pytest.raises(InvalidDataError, match=r"^data: "):
        GibbsSampler(K).fit(None, m.T_s)
    data = m.sample(2, 5, seed=0)
    with pytest.raises(InvalidDataError, match=r"^x: label 1"):
        GibbsSampler(1).fit(data, m.T_s)


def test_gibbs_mean_matches_the_exact_posterior_mean_on_a_tiny_problem():
    # E[theta | data] = sum_x p(x | data) E[theta | x, data], all paths x enumerated
    from scipy.special import gammaln, logsumexp

    from adacorl.amm.counts import sequence_counts
    from adacorl.amm.posterior import make_prior

    m = separated_model(3)
    truth = m.sample(2, 5, seed=7)
    x_obs = np.full(truth.n_steps, -1)
    x_obs[[0, 6]] = truth.x[[0, 6]]  # two labels break the label-switching symmetry
    data = truth.with_labels(x_obs)
    prior = make_prior(K, S, A, alpha=1.0, rho=1.0, tx_depends_on=("x",))
    shapes = {n: lam.shape for n, lam in prior.items()}
    log_beta = lambda v: gammaln(v).sum(-1) - gammaln(v.sum(-1))  # noqa: E731
    logw, means = [], []
    for x in itertools.product(range(K), repeat=data.n_steps):
        x = np.asarray(x)
        if np.any((x_obs >= 0) & (x != x_obs)):
            continue
        c = sequence_counts(data, x, shapes)
        logw.append(sum((log_beta(lam + c[n]) - log_beta(lam)).sum() for n, lam in prior.items()))
        means.append({n: (lam + c[n]) / (lam + c[n]).sum(-1, keepdims=True)
                      for n, lam in prior.items()})
    w = np.exp(np.asarray(logw) - logsumexp(logw))
    g = GibbsSampler(K, 1.0, 1.0, n_samples=6000, burn_in=100, random_state=0,
                     tx_depends_on=("x",)).fit(data, m.T_s)
    for name in ("b_x", "T_x", "pi"):
        exact = sum(wi * mi[name] for wi, mi in zip(w, means))
        # atol: about 4 Monte Carlo standard errors of the sparsest row (4 transitions)
        np.testing.assert_allclose(getattr(g.model_, name), exact, atol=0.04, err_msg=name)
