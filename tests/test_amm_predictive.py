"""Online use of a learned AMM: the forward filter, the per-step predictive score, filtering
decoding, fitting without T_s and traces that end in unlabelled steps (issue 14)."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest

from adacorl.amm import AgentMarkovModel, AMMLearner, GibbsSampler, Trajectories
from adacorl.amm.inference import filter_decode, forward_backward, forward_filter
from adacorl.errors import InvalidConfigError, InvalidDataError

K, S, A = 3, 4, 3


def _rows(rng, *shape):
    x = rng.random(shape) + 0.1
    return x / x.sum(axis=-1, keepdims=True)


@pytest.fixture
def model():
    rng = np.random.default_rng(0)
    return AgentMarkovModel(_rows(rng, K), _rows(rng, K, S, A, K), _rows(rng, S, A, S),
                            _rows(rng, K, S, A))


@pytest.fixture
def data(model):
    return Trajectories.concatenate([model.sample(4, 6, seed=1), model.sample(2, 3, seed=2)])


def _logs(m):
    return np.log(m.b_x), np.log(m.T_x), np.log(m.pi)


def _joint(m, s, a, xs):
    """p(x_0..n-1, a_0..n-1 | s) of a prefix, by the product of Eq. 4.2 (no T_s)."""
    p = m.b_x[xs[0]]
    for t in range(len(xs)):
        if t:
            p *= m.T_x[xs[t - 1], s[t - 1], a[t - 1], xs[t]]
        p *= m.pi[xs[t], s[t], a[t]]
    return p


def _brute(m, tr):
    """Per step: ln p(a_t | s_0..t, a_0..t-1), p(x_t | s_0..t, a_0..t) and the predictive
    distribution of a_t, all by enumerating every latent path."""
    n = len(tr.s)
    logp, filt, proba = [], [], []
    prev = 1.0
    for t in range(1, n + 1):
        paths = list(itertools.product(range(K), repeat=t))
        num = np.zeros(K)
        for xs in paths:
            num[xs[-1]] += _joint(m, tr.s, tr.a, xs)
        logp.append(np.log(num.sum() / prev))
        filt.append(num / num.sum())
        dist = np.zeros(A)
        for b in range(A):
            a2 = np.array(tr.a[:t])
            a2[-1] = b
            dist[b] = sum(_joint(m, tr.s, a2, xs) for xs in paths)
        proba.append(dist / dist.sum())
        prev = num.sum()
    return np.array(logp), np.array(filt), np.array(proba)


def _fitted(model, data, **kw):
    learner = AMMLearner(K, max_iter=3, random_state=0, **kw).fit(data, model.T_s)
    learner.model_ = model  # score the known model: the oracle compares against it
    return learner


def test_predictive_score_equals_brute_force_filter(model, data):
    learner = _fitted(model, data)
    per_step, filt, proba = zip(*(_brute(model, tr) for tr in data))
    per_step = np.concatenate(per_step)
    np.testing.assert_allclose(learner.log_predictive(data), per_step, rtol=1e-10)
    assert learner.score(data, per_step=True) == pytest.approx(per_step.mean(), rel=1e-12)
    np.testing.assert_allclose(learner.predict_action_proba(data), np.concatenate(proba),
                               rtol=1e-10)
    res = forward_filter(data, *_logs(model), use_labels=False)
    np.testing.assert_allclose(res.filtered, np.concatenate(filt), rtol=1e-10, atol=1e-14)


def test_score_default_keeps_the_T_s_terms(model, data):
    learner = _fitted(model, data)
    assert learner.score(data) == pytest.approx(model.log_likelihood(data))
    ts = model.log_likelihood(data) - learner.score(data, per_step=True) * data.n_steps
    t = np.flatnonzero(np.diff(data.trace_index, append=-1) == 0)
    assert ts == pytest.approx(np.log(model.T_s[data.s[t], data.a[t], data.s[t + 1]]).sum())


@pytest.mark.parametrize("labels,changepoints", [(False, False), (True, False), (True, True)])
def test_filter_equals_the_forward_pass(model, data, labels, changepoints):
    x = np.where(np.arange(data.n_steps) % 3 == 0, data.x, -1)
    d = data.changepoints_from_labels([0, 3], 0.8, 1).with_labels(x) if changepoints \
        else data.with_labels(x)
    logs = _logs(model)
    f = forward_filter(d, *logs, use_labels=labels, use_changepoints=changepoints)
    fb = forward_backward(d, *logs, use_labels=labels, use_changepoints=changepoints)
    np.testing.assert_allclose(f.log_normalizer, fb.log_normalizer, rtol=1e-12)
    ends = d.offsets[1:] - 1  # at a trace's end the filter is the smoother
    np.testing.assert_allclose(f.filtered[ends], fb.gamma[ends], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(np.add.reduceat(f.log_predictive, d.offsets[:-1]),
                               fb.log_normalizer, rtol=1e-12)
    np.testing.assert_allclose(f.predicted.sum(axis=1), 1.0)


def test_filter_with_tied_T_x(model, data):
    rng = np.random.default_rng(3)
    log_tx = np.log(_rows(rng, 1, S, 1, K))
    f = forward_filter(data, np.log(model.b_x), log_tx, np.log(model.pi))
    fb = forward_backward(data, np.log(model.b_x), log_tx, np.log(model.pi))
    np.testing.assert_allclose(f.log_normalizer, fb.log_normalizer, rtol=1e-12)


def test_predict_filter_is_the_argmax_of_the_filter(model, data):
    learner = _fitted(model, data)
    path = learner.predict(data, method="filter")
    res = forward_filter(data.without_labels(), *_logs(model))
    np.testing.assert_array_equal(path, res.filtered.argmax(axis=1))
    ends = data.offsets[1:] - 1
    np.testing.assert_array_equal(path[ends], learner.predict(data, method="marginal")[ends])
    np.testing.assert_array_equal(filter_decode(data.without_labels(), *_logs(model)), path)


def test_impossible_trace_is_marked(model):
    d = Trajectories.from_lists([[0, 1, 2]], [[0, 1, 2]], x=[[0, 1, 2]])
    log_tx = np.log(model.T_x).copy()
    log_tx[0, :, :, 1] = -np.inf  # 0 -> 1 impossible, but the labels ask for it
    f = forward_filter(d, np.log(model.b_x), log_tx, np.log(model.pi))
    assert f.log_normalizer[0] == -np.inf
    np.testing.assert_array_equal(filter_decode(d, np.log(model.b_x), log_tx,
                                                np.log(model.pi)), [0, -1, -1])


def test_fit_without_T_s_learns_the_same(model, data):
    kw = dict(max_iter=8, tol=0.0, random_state=4)
    a = AMMLearner(K, **kw).fit(data.without_labels(), model.T_s)
    b = AMMLearner(K, **kw).fit(data.without_labels(), n_states=S, n_actions=A)
    np.testing.assert_array_equal(a.posterior_.T_x, b.posterior_.T_x)
    np.testing.assert_array_equal(a.posterior_.pi, b.posterior_.pi)
    t = np.flatnonzero(np.diff(data.trace_index, append=-1) == 0)
    ts = np.log(model.T_s[data.s[t], data.a[t], data.s[t + 1]]).sum()
    np.testing.assert_allclose(a.elbo_ - b.elbo_, ts, rtol=1e-9)
    assert a.T_s_given_ and not b.T_s_given_
    np.testing.assert_allclose(b.model_.T_s, 1.0 / S)
    g = GibbsSampler(K, n_samples=2, burn_in=1, random_state=0).fit(data, n_states=S,
                                                                    n_actions=A)
    assert not g.T_s_given_ and g.x_.shape == (data.n_steps,)


def _tailed(data):
    x = data.x.copy()
    x[data.offsets[1:] - 1] = -1  # every trace ends in one unlabelled step
    x[data.offsets[1] - 3:data.offsets[1]] = -1  # the first in three
    return data.with_labels(x)


def test_unlabelled_tail_warns_by_default(data, model):
    with pytest.warns(UserWarning, match="unlabelled_tail='trim'"):
        learner = AMMLearner(K, max_iter=5, random_state=0).fit(_tailed(data), model.T_s)
    assert learner.unlabelled_tail_ == "infer" and learner.n_iter_ > 1


def test_unlabelled_tail_trim_is_supervised(data, model):
    d = _tailed(data)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        learner = AMMLearner(K, unlabelled_tail="trim").fit(d, model.T_s)
        inferred = AMMLearner(K, max_iter=4, unlabelled_tail="infer", random_state=0).fit(
            d, model.T_s)
    assert learner.unlabelled_tail_ == "trim" and learner.n_iter_ == 1
    assert learner.n_trimmed_steps_ == int(np.sum(d.x < 0))
    assert learner.labels_.shape == (data.n_steps,)
    keep = d.x >= 0
    trimmed = Trajectories.from_lists(
        [tr.s[tr.x >= 0] for tr in d], [tr.a[tr.x >= 0] for tr in d], x=[tr.x[tr.x >= 0]
                                                                         for tr in d])
    exact = AMMLearner(K).fit(trimmed, model.T_s)
    np.testing.assert_array_equal(learner.posterior_.T_x, exact.posterior_.T_x)
    assert keep.sum() == trimmed.n_steps
    assert inferred.unlabelled_tail_ == "infer" and inferred.n_iter_ > 1


def test_semi_supervised_data_does_not_warn(data, model):
    d = _tailed(data).keep_labels([0, 1])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        AMMLearner(K, max_iter=3, random_state=0).fit(d, model.T_s)


def test_bad_options_name_the_argument(model, data):
    learner = _fitted(model, data)
    with pytest.raises(InvalidConfigError, match="per_step"):
        learner.score(data, per_step="yes")
    with pytest.raises(InvalidConfigError, match="method"):
        learner.predict(data, method="online")
    with pytest.raises(InvalidConfigError, match="unlabelled_tail"):
        AMMLearner(K, unlabelled_tail="drop").fit(data, model.T_s)
    with pytest.raises(InvalidConfigError, match="n_states"):
        AMMLearner(K).fit(data)
    with pytest.raises(InvalidConfigError, match="n_actions"):
        AMMLearner(K).fit(data, n_states=S)
    with pytest.raises(InvalidDataError, match="n_states"):
        AMMLearner(K).fit(data, n_states=2, n_actions=A)
    with pytest.raises(InvalidConfigError, match="n_states"):
        AMMLearner(K).fit(data, model.T_s, n_states=S + 1)
    with pytest.raises(InvalidConfigError, match="n_actions"):
        AMMLearner(K).fit(data, n_states=S, n_actions=0)
    with pytest.raises(InvalidDataError, match="data"):
        learner.log_predictive([1, 2])
    with pytest.raises(InvalidDataError, match="s"):
        learner.predict_action_proba(Trajectories.from_lists([[S + 1]], [[0]]))
