"""Data-driven VI starts (adacorl.amm.init) and their hook in AMMLearner (init=, init_iter=)."""

import numpy as np
import pytest

from adacorl.amm import AgentMarkovModel, Trajectories
from adacorl.amm.counts import sequence_counts
from adacorl.amm.init import (INITS, align_to_labels, kmeans, kmeans_posterior,
                              posterior_from_labels, window_features)
from adacorl.amm.learners import ELBO_RTOL, AMMLearner
from adacorl.amm.posterior import DirichletPosterior, make_prior
from adacorl.errors import InvalidConfigError, InvalidDataError

GOALS = (0, 3, 6)
S, A, K = 7, 3, len(GOALS)


def goal_line_world(stay: float = 0.97) -> AgentMarkovModel:
    """A well-separated AMM: on a line of 7 cells (actions left / wait / right) each latent
    state walks to its own goal cell (0, 3 or 6) with probability 0.8 and waits there; the
    goal is sticky and T_x depends on x alone (shape (K, 1, 1, K))."""
    T_s = np.zeros((S, A, S))
    for s in range(S):
        for a, step in enumerate((-1, 0, 1)):
            T_s[s, a, min(max(s + step, 0), S - 1)] = 1.0
    pi = np.full((K, S, A), 0.1)
    for x, g in enumerate(GOALS):
        for s in range(S):
            pi[x, s, 1 if s == g else (0 if s > g else 2)] = 0.8
    T_x = np.full((K, 1, 1, K), (1 - stay) / (K - 1))
    T_x[np.arange(K), 0, 0, np.arange(K)] = stay
    return AgentMarkovModel(np.full(K, 1 / K), T_x, T_s, pi)


def tiny_data() -> Trajectories:
    return Trajectories.from_lists(s=[[0, 1, 2, 2], [3, 3, 4]], a=[[2, 2, 1, 0], [1, 2, 1]],
                                   x=[[0, -1, -1, 1], [-1, -1, -1]])


def permutation_free_error(true_x: np.ndarray, pred_x: np.ndarray) -> float:
    from itertools import permutations

    return min(float(np.mean(np.asarray(p)[pred_x] != true_x)) for p in permutations(range(K)))


# ----------------------------------------------------------------------------- features
def test_window_features_match_brute_force_and_stay_inside_traces():
    data = tiny_data()
    for window in [(0, 0), (1, 1), (0, 2), (3, 0), (10, 10)]:
        got = window_features(data, 5, 3, window)
        assert got.shape == (data.n_steps, 5 + 3)
        for i in range(data.n_traces):
            lo, hi = data.offsets[i], data.offsets[i + 1]
            for t in range(lo, hi):
                steps = range(max(t - window[0], lo), min(t + window[1] + 1, hi))
                want = np.zeros(8)
                for u in steps:
                    want[data.s[u]] += 1
                    want[5 + data.a[u]] += 1
                np.testing.assert_allclose(got[t], want / len(steps), atol=1e-12)
        np.testing.assert_allclose(got[:, :5].sum(1), 1.0)
        np.testing.assert_allclose(got[:, 5:].sum(1), 1.0)


@pytest.mark.parametrize("window", [(1,), (-1, 2), (0.5, 1), "ab", None])
def test_window_features_reject_bad_window(window):
    with pytest.raises(InvalidConfigError, match="window"):
        window_features(tiny_data(), 5, 3, window)


def test_window_features_reject_too_small_sizes():
    with pytest.raises(InvalidDataError, match="n_states"):
        window_features(tiny_data(), 3, 3)


# ----------------------------------------------------------------------------- k-means
def blobs(seed: int = 0):
    rng = np.random.default_rng(seed)
    centres = np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 5.0], [5.0, 5.0]])
    truth = rng.integers(4, size=200)
    return centres[truth] + 0.3 * rng.standard_normal((200, 2)), truth


def test_kmeans_recovers_separated_blobs():
    X, truth = blobs()
    labels = kmeans(X, 4, np.random.default_rng(3))
    # each found cluster is exactly one blob
    pairs = set(zip(labels.tolist(), truth.tolist()))
    assert len(pairs) == 4 and len({p[0] for p in pairs}) == 4


def test_kmeans_is_deterministic_per_seed_and_fills_every_cluster():
    X, _ = blobs(1)
    a = kmeans(X, 6, np.random.default_rng(7))
    b = kmeans(X, 6, np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)
    assert set(a.tolist()) == set(range(6))
    # more clusters than distinct points: still valid labels in range
    few = kmeans(np.repeat(X[:2], 5, axis=0), 3, np.random.default_rng(0))
    assert few.min() >= 0 and few.max() < 3


def test_kmeans_rejects_bad_input():
    with pytest.raises(InvalidDataError, match="features"):
        kmeans(np.array([[0.0, np.nan]]), 2, np.random.default_rng(0))
    with pytest.raises(InvalidDataError, match="features"):
        kmeans(np.zeros(5), 2, np.random.default_rng(0))
    with pytest.raises(InvalidConfigError, match="n_clusters"):
        kmeans(np.zeros((5, 2)), 0, np.random.default_rng(0))


# ----------------------------------------------------------------------------- labels
def test_align_to_labels_renames_clusters_and_keeps_labels():
    clusters = np.array([2, 2, 0, 0, 1, 1])
    x = np.array([0, -1, 1, -1, -1, 2])
    np.testing.assert_array_equal(align_to_labels(clusters, x, 3), [0, 0, 1, 1, 2, 2])
    # a labelled step that disagrees with its cluster keeps its label
    x2 = np.array([0, 1, 1, -1, -1, 2])
    np.testing.assert_array_equal(align_to_labels(clusters, x2, 3), [0, 1, 1, 1, 2, 2])
    # no labels: unchanged
    np.testing.assert_array_equal(align_to_labels(clusters, None, 3), clusters)
    np.testing.assert_array_equal(align_to_labels(clusters, np.full(6, -1), 3), clusters)


def test_posterior_from_labels_is_prior_plus_counts_with_tying():
    data = tiny_data()
    x = np.array([0, 0, 1, 1, 2, 2, 0])
    prior = make_prior(3, 5, 3, 0.5, 0.7, ("x", "s"))
    post = posterior_from_labels(prior, data, x)
    counts = sequence_counts(data, x, {n: lam.shape for n, lam in prior.items()})
    for name, lam in post.items():
        np.testing.assert_allclose(lam, getattr(prior, name) + counts[name])
    assert post.T_x.shape == (3, 5, 1, 3)
    assert post.b_x.sum() == pytest.approx(prior.b_x.sum() + data.n_traces)


@pytest.mark.parametrize("x", [np.zeros(3, dtype=int), np.array([0, 0, 1, 1, 2, 3, 0]),
                               np.array([0, 0, 1, 1, 2, -1, 0])])
def test_posterior_from_labels_rejects_bad_sequences(x):
    with pytest.raises(InvalidDataError, match="x:"):
        posterior_from_labels(make_prior(3, 5, 3), tiny_data(), x)


# ----------------------------------------------------------------------------- kmeans_posterior
def test_kmeans_posterior_is_deterministic_valid_and_counts_the_data():
    m = goal_line_world()
    data = m.sample(5, 40, seed=2).without_labels()
    prior = make_prior(K, S, A, 1.0, 1.0, ("x",))
    a = kmeans_posterior(prior, data, np.random.default_rng(4))
    b = kmeans_posterior(prior, data, np.random.default_rng(4))
    assert isinstance(a, DirichletPosterior)
    for (name, la), (_, lb) in zip(a.items(), b.items()):
        np.testing.assert_array_equal(la, lb)
        assert la.shape == getattr(prior, name).shape
        assert np.all(np.isfinite(la)) and np.all(la >= getattr(prior, name))
    # one hard count per step, per trace start and per transition
    assert (a.pi - prior.pi).sum() == pytest.approx(data.n_steps)
    assert (a.b_x - prior.b_x).sum() == pytest.approx(data.n_traces)
    assert (a.T_x - prior.T_x).sum() == pytest.approx(data.n_steps - data.n_traces)


def test_kmeans_posterior_keeps_the_labels_of_labelled_steps():
    m = goal_line_world()
    full = m.sample(6, 50, seed=3)
    data = full.keep_labels([0, 1, 2])
    prior = make_prior(K, S, A, 1.0, 1.0, ("x",))
    post = kmeans_posterior(prior, data, np.random.default_rng(0))
    lab = full.subset([0, 1, 2])
    exact = sequence_counts(lab, lab.x, {n: lam.shape for n, lam in prior.items()})
    assert np.all(post.pi - prior.pi >= exact["pi"] - 1e-12)


# ----------------------------------------------------------------------------- in the learner
def test_inits_listed():
    assert INITS == ("random", "gibbs", "kmeans")


@pytest.mark.parametrize("init", INITS)
def test_every_init_is_deterministic_per_seed_and_elbo_never_decreases(init):
    m = goal_line_world()
    data = m.sample(8, 60, seed=5).without_labels()
    kw = dict(init=init, gibbs_iter=3, tx_depends_on=("x",), max_iter=60, tol=0.0)
    a = AMMLearner(K, random_state=9, **kw).fit(data, m.T_s)
    b = AMMLearner(K, random_state=9, **kw).fit(data, m.T_s)
    np.testing.assert_array_equal(a.elbo_, b.elbo_)
    np.testing.assert_array_equal(a.posterior_.pi, b.posterior_.pi)
    assert np.all(np.diff(a.elbo_) >= -ELBO_RTOL * np.abs(a.elbo_[:-1]))
    assert np.all(a.posterior_.pi > 0) and np.all(np.isfinite(a.posterior_.T_x))


def test_kmeans_init_beats_random_init_on_a_well_separated_amm():
    m = goal_line_world()
    kmeans_elbo, random_elbo, errors = [], [], []
    for seed in range(4):
        data = m.sample(20, 100, seed=seed)
        kw = dict(tx_depends_on=("x",), max_iter=300, random_state=seed)
        km = AMMLearner(K, init="kmeans", **kw).fit(data.without_labels(), m.T_s)
        rnd = AMMLearner(K, init="random", **kw).fit(data.without_labels(), m.T_s)
        kmeans_elbo.append(km.elbo_[-1])
        random_elbo.append(rnd.elbo_[-1])
        errors.append(permutation_free_error(data.x, km.labels_))
    assert np.mean(kmeans_elbo) >= np.mean(random_elbo)
    assert max(errors) < 0.15


def test_kmeans_init_semi_supervised_keeps_the_label_names():
    m = goal_line_world()
    data = m.sample(12, 80, seed=1)
    learner = AMMLearner(K, init="kmeans", tx_depends_on=("x",), max_iter=100,
                         random_state=0).fit(data.keep_labels([0, 1]), m.T_s)
    # the labelled traces fix the names: no permutation is needed
    assert np.mean(learner.labels_ != data.x) < 0.15


def test_short_restarts_then_continue_the_best():
    m = goal_line_world()
    data = m.sample(10, 60, seed=6).without_labels()
    kw = dict(tx_depends_on=("x",), max_iter=80, tol=0.0, random_state=2)
    cont = AMMLearner(K, n_init=4, init_iter=10, **kw).fit(data, m.T_s)
    assert cont.n_iter_ == 80 and cont.elbo_.shape == (80,)
    assert np.all(np.diff(cont.elbo_) >= -ELBO_RTOL * np.abs(cont.elbo_[:-1]))
    # init_iter >= max_iter is the same as full restarts
    full = AMMLearner(K, n_init=4, **kw).fit(data, m.T_s)
    same = AMMLearner(K, n_init=4, init_iter=80, **kw).fit(data, m.T_s)
    np.testing.assert_array_equal(full.elbo_, same.elbo_)
    # its first 10 iterations are the best of the 4 short runs (full restarts of 10 steps)
    shorts = AMMLearner(K, n_init=4, **{**kw, "max_iter": 10}).fit(data, m.T_s)
    np.testing.assert_array_equal(cont.elbo_[:10], shorts.elbo_)
    assert cont.elbo_[-1] > shorts.elbo_[-1]


def test_init_iter_is_validated_and_reported():
    m = goal_line_world()
    data = m.sample(2, 10, seed=0)
    assert AMMLearner(K, init_iter=5).get_params()["init_iter"] == 5
    with pytest.raises(InvalidConfigError, match="init_iter"):
        AMMLearner(K, init_iter=-2).fit(data, m.T_s)
    with pytest.raises(InvalidConfigError, match="init: expected one of"):
        AMMLearner(K, init="segments").fit(data, m.T_s)


def test_table_4_4_unsup_defaults_to_kmeans_and_finds_a_better_optimum():
    from adacorl.experiments import table_4_4

    cfg = table_4_4.Config(n_trials=2)
    assert cfg.init == "kmeans"
    for i in range(2):
        trial = table_4_4.make_trial(cfg, i)
        data = trial.train.without_labels()
        new = trial.learner().fit(data, trial.task.T_s)
        old = trial.learner(init="random").fit(data, trial.task.T_s)
        assert new.converged_ and new.elbo_[-1] > old.elbo_[-1]


def test_kmeans_sparse_and_dense_passes_agree():
    """Lloyd's passes on a CSR copy (mostly-zero window histograms) equal the dense ones."""
    from scipy import sparse

    from adacorl.amm.init import _lloyd

    rng = np.random.default_rng(3)
    centres = np.eye(40)[rng.choice(40, 4, replace=False)] * 3.0
    X = centres[rng.integers(4, size=600)] + (rng.random((600, 40)) < 0.03) * 0.5
    xx = np.einsum("td,td->t", X, X)
    dense = _lloyd(X, xx, 4, np.random.default_rng(0), 100)
    csr = _lloyd(sparse.csr_matrix(X), xx, 4, np.random.default_rng(0), 100)
    np.testing.assert_array_equal(dense[0], csr[0])
    assert dense[1] == pytest.approx(csr[1], rel=1e-12)
    assert len(np.unique(dense[0])) == 4
