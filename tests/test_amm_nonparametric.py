"""The iAMM through AMMLearner(truncation=K) and SVI (StochasticAMMLearner)."""
import numpy as np
import pytest

from adacorl import InvalidConfigError, InvalidDataError
from adacorl.amm.data import Trajectories
from adacorl.amm.learners import AMMLearner
from adacorl.amm.model import AgentMarkovModel
from adacorl.amm.learners.stochastic import StochasticAMMLearner, step_sizes
from adacorl.domains.line_world import LineWorld


def three_state_amm():
    K, S, A = 3, 4, 3
    pi = np.full((K, S, A), 0.05)
    T_x = np.full((K, 1, 1, K), 0.05)
    for k in range(K):
        pi[k, :, k] = 0.9
        T_x[k, 0, 0, k] = 0.9
    T_s = np.random.default_rng(0).dirichlet(np.ones(S), size=(S, A))
    return AgentMarkovModel(np.full(K, 1 / K), T_x, T_s, pi)


def test_truncation_10_finds_three_states_in_most_seeds():
    m = three_state_amm()
    found = []
    for seed in range(4):
        data = m.sample(20, 30, seed=seed).without_labels()
        fit = AMMLearner(truncation=10, alpha=1.0, gamma=1.0, tx_depends_on=("x",), n_init=3,
                         max_iter=100, random_state=seed).fit(data, m.T_s)
        found.append(fit.n_used_)
        assert fit.beta_.shape == (11,) and fit.beta_.sum() == pytest.approx(1.0)
        assert fit.occupancy_.sum() == pytest.approx(data.n_steps)
        assert np.all(np.diff(fit.elbo_) >= -1e-9 * np.abs(fit.elbo_[:-1]))
    assert sum(n == 3 for n in found) >= 3, found


def test_uniform_fixed_beta_with_true_k_equals_the_parametric_learner():
    lw = LineWorld()
    data = lw.generate(5, seed=4).without_labels()
    K, alpha = 2, 3.0
    npar = AMMLearner(truncation=K, alpha=alpha, beta=np.full(K, 1 / K), max_iter=30,
                      random_state=11).fit(data, lw.T_s)
    par = AMMLearner(n_latent=K, alpha=alpha / K, max_iter=30, random_state=11).fit(data, lw.T_s)
    for name in ("b_x", "T_x", "pi"):
        np.testing.assert_allclose(getattr(npar.posterior_, name), getattr(par.posterior_, name),
                                   rtol=1e-10)
    np.testing.assert_allclose(npar.elbo_, par.elbo_, rtol=1e-10)
    assert np.array_equal(npar.labels_, par.labels_)


def test_learned_beta_elbo_never_decreases_and_rest_shrinks_tilde():
    lw = LineWorld()
    data = lw.generate(5, seed=5).without_labels()
    fit = AMMLearner(truncation=5, alpha=2.0, gamma=2.0, max_iter=40, random_state=0).fit(
        data, lw.T_s)
    assert np.all(np.diff(fit.elbo_) >= -1e-9 * np.abs(fit.elbo_[:-1]))
    assert fit.model_.n_latent == 5
    assert 1 <= fit.n_used_ <= 5


@pytest.mark.parametrize("kw", [dict(truncation=5, alpha=2.0, gamma=2.0), dict(n_latent=3)])
def test_sticky_fit_elbo_never_decreases_and_states_persist_longer(kw):
    lw = LineWorld()
    data = lw.generate(5, seed=5).without_labels()
    runs = {}
    for kappa in (0.0, 20.0):
        fit = AMMLearner(kappa=kappa, max_iter=60, merge_moves=False, random_state=0,
                         **kw).fit(data, lw.T_s)
        assert np.all(np.diff(fit.elbo_) >= -1e-9 * np.abs(fit.elbo_[:-1]))
        runs[kappa] = fit
    stay = lambda f: float(np.mean(np.diagonal(f.model_.T_x, axis1=0, axis2=3)))  # noqa: E731
    assert stay(runs[20.0]) > stay(runs[0.0])


def test_kappa_needs_x_in_tx_depends_on():
    lw = LineWorld()
    with pytest.raises(InvalidConfigError, match="^kappa: a sticky prior"):
        AMMLearner(truncation=3, kappa=1.0, tx_depends_on=("s",)).fit(
            lw.generate(2, seed=0).without_labels(), lw.T_s)


def test_changepoints_work_with_the_iamm():
    lw = LineWorld()
    data = lw.generate(5, seed=6)
    data = data.changepoints_from_labels([0, 1], 0.9, random_state=0).without_labels()
    fit = AMMLearner(truncation=4, max_iter=20, random_state=0).fit(data, lw.T_s)
    assert np.all(np.diff(fit.elbo_) >= -1e-9 * np.abs(fit.elbo_[:-1]))


@pytest.mark.parametrize("kw", [dict(n_latent=2), dict(truncation=4, gamma=1.5)])
def test_svi_full_batch_step_one_equals_batch_vi(kw):
    lw = LineWorld()
    data = lw.generate(5, seed=1).without_labels()
    vi = AMMLearner(**kw, max_iter=7, tol=0.0, merge_moves=False, random_state=3).fit(data, lw.T_s)
    svi = StochasticAMMLearner(**kw, batch_size=5, learning_rate=1.0, n_epochs=6,
                               random_state=3).fit(data, lw.T_s)
    for name in ("b_x", "T_x", "pi"):
        np.testing.assert_allclose(getattr(svi.posterior_, name), getattr(vi.posterior_, name),
                                   rtol=1e-12)
    np.testing.assert_allclose(svi.elbo_, vi.elbo_[:6], rtol=1e-12)


def test_svi_streams_from_parquet_like_from_memory(tmp_path):
    lw = LineWorld()
    data = lw.generate(40, seed=2).without_labels()
    path = data.to_parquet(tmp_path / "traces.parquet")
    kw = dict(truncation=3, batch_size=40, learning_rate=(1.0, 0.7), n_epochs=3, random_state=0)
    mem = StochasticAMMLearner(**kw).fit(data, lw.T_s)
    disk = StochasticAMMLearner(**kw).fit(path, lw.T_s)
    np.testing.assert_allclose(disk.posterior_.pi, mem.posterior_.pi, rtol=1e-12)
    assert disk.labels_ is None and mem.labels_.shape == (data.n_steps,)
    small = StochasticAMMLearner(n_latent=2, batch_size=7, n_epochs=2, random_state=0).fit(
        path, lw.T_s)
    assert small.n_iter_ == 2 * 6 and small.step_sizes_.shape == (12,)
    np.testing.assert_allclose(small.model_.pi.sum(-1), 1.0)


def test_svi_max_iter_caps_the_steps_and_none_leaves_the_epochs():
    lw = LineWorld()
    data = lw.generate(6, seed=4).without_labels()
    kw = dict(n_latent=2, batch_size=2, n_epochs=2, random_state=0)
    assert StochasticAMMLearner(**kw).fit(data, lw.T_s).n_iter_ == 2 * 3
    capped = StochasticAMMLearner(**kw, max_iter=4).fit(data, lw.T_s)
    assert capped.n_iter_ == 4 and capped.max_iter == 4  # the option is left as given
    with pytest.raises(InvalidConfigError, match="^max_iter: "):
        AMMLearner(n_latent=2, max_iter=None).fit(data, lw.T_s)  # batch VI needs a cap


def test_step_sizes_are_robbins_monro():
    nu = step_sizes((0.0, 0.6), 10000)
    assert nu[0] == 1.0 and np.all(np.diff(nu) < 0)
    assert nu.sum() > 90 and (nu**2).sum() < 10
    np.testing.assert_allclose(step_sizes((4.0, 1.0), 3), [1 / 5, 1 / 6, 1 / 7])


@pytest.mark.parametrize("kw,name", [
    (dict(truncation=0), "truncation"), (dict(truncation=-3), "truncation"),
    (dict(truncation=3, gamma=0.0), "gamma"), (dict(truncation=3, gamma=-1.0), "gamma"),
    (dict(truncation=3, alpha=0.0), "alpha"), (dict(truncation=3, alpha=-1.0), "alpha"),
    (dict(truncation=3, n_latent=2), "truncation"),
    (dict(truncation=2, beta=[0.2, 0.2, 0.2]), "beta"), (dict(truncation=3, kappa=-1.0), "kappa"),
    (dict(n_latent=2, kappa="a"), "kappa"),
])
def test_bad_iamm_config_names_the_argument(kw, name):
    lw = LineWorld()
    with pytest.raises(InvalidConfigError, match=rf"^{name}: "):
        AMMLearner(**kw).fit(lw.generate(2, seed=0).without_labels(), lw.T_s)


@pytest.mark.parametrize("kw,name", [
    (dict(batch_size=0), "batch_size"), (dict(learning_rate=(1.0, 0.4)), "learning_rate"),
    (dict(learning_rate=(-1.0, 0.7)), "learning_rate"), (dict(learning_rate=1.5), "learning_rate"),
    (dict(n_epochs=0), "n_epochs"), (dict(truncation=0, n_latent=None), "truncation"),
    (dict(max_iter=0), "max_iter"), (dict(max_iter=2.5), "max_iter"),
])
def test_bad_svi_config_names_the_argument(kw, name):
    lw = LineWorld()
    args = dict(n_latent=2)
    args.update(kw)
    with pytest.raises(InvalidConfigError, match=rf"^{name}: "):
        StochasticAMMLearner(**args).fit(lw.generate(2, seed=0).without_labels(), lw.T_s)


def test_changepoints_for_missing_traces_are_rejected():
    lw = LineWorld()
    data = lw.generate(3, seed=0)
    with pytest.raises(InvalidDataError, match="traces"):
        data.changepoints_from_labels([0, 5], 0.9)
    with pytest.raises(InvalidDataError, match="c"):
        Trajectories.from_lists([[0, 1]] * 2, [[1, 1]] * 2, c=[[1]] * 3, p_c=0.9)


def test_svi_missing_parquet_file(tmp_path):
    with pytest.raises(InvalidDataError, match="data"):
        StochasticAMMLearner(n_latent=2).fit(tmp_path / "nope.parquet", LineWorld().T_s)
