"""AMM inference kernels against brute-force enumeration of every latent path (numpy)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from adacorl import InvalidConfigError, InvalidDataError, InvalidModelError, _core
from adacorl.amm import Trajectories
from adacorl.amm.inference import ffbs, forward_backward, marginal_decode, viterbi

SHAPES = [(3, 2, 2, 3), (3, 1, 1, 3), (1, 2, 1, 3), (3, 1, 2, 3), (1, 1, 1, 3)]


def _rows(rng, shape, zero_frac=0.0):
    p = rng.random(shape) + 0.05
    p[rng.random(shape) < zero_frac] = 0.0
    flat = p.reshape(-1, shape[-1])
    flat[flat.sum(axis=1) == 0, 0] = 1.0
    p = flat.reshape(shape)
    return p / p.sum(axis=-1, keepdims=True)


def _log(p):
    with np.errstate(divide="ignore"):
        return np.log(p)


def random_model(seed, K=3, S=2, A=2, t_shape=(3, 2, 2, 3), zero_frac=0.15, tilde=False):
    rng = np.random.default_rng(seed)
    lb, lt, lp = _log(_rows(rng, (K,))), _log(_rows(rng, t_shape, zero_frac)), _log(
        _rows(rng, (K, S, A)))
    if tilde:  # subnormalised "tilde" parameters, as variational inference passes them
        lb, lt, lp = lb - rng.random(lb.shape), lt - 2 * rng.random(lt.shape), lp - rng.random(
            lp.shape)
    return lb, lt, lp


def random_data(seed, lengths, K=3, S=2, A=2, label_frac=0.0, cp_frac=0.0, p_c=0.8):
    rng = np.random.default_rng(seed)
    s = [rng.integers(0, S, n) for n in lengths]
    a = [rng.integers(0, A, n) for n in lengths]
    x = [np.where(rng.random(n) < label_frac, rng.integers(0, K, n), -1) for n in lengths]
    c = [np.where(rng.random(n - 1) < cp_frac, rng.integers(0, 2, n - 1), -1) for n in lengths]
    return Trajectories.from_lists(s, a, x=x, c=c, p_c=p_c)


def brute(data, lb, lt, lp, use_labels=True, use_cp=True):
    """Enumerate every latent path of every trace: log Z, gamma, counts, MAP path, path probs."""
    K, S, A = lp.shape
    T_full = np.broadcast_to(lt, (K, S, A, K))
    log_z, gamma = [], np.zeros((data.n_steps, K))
    u_b, u_t, u_pi = np.zeros(K), np.zeros((K, S, A, K)), np.zeros((K, S, A))
    best, post = [], []
    for i, tr in enumerate(data):
        n, lo = len(tr.s), int(data.offsets[i])
        paths, weights = list(itertools.product(range(K), repeat=n)), []
        for xs in paths:
            lw = lb[xs[0]]
            for t in range(n):
                if use_labels and tr.x is not None and tr.x[t] >= 0 and tr.x[t] != xs[t]:
                    lw = -np.inf
                lw += lp[xs[t], tr.s[t], tr.a[t]]
                if t + 1 < n:
                    lw += T_full[xs[t], tr.s[t], tr.a[t], xs[t + 1]]
                    if use_cp and tr.c is not None and tr.c[t] >= 0:
                        agree = (tr.c[t] == 1) == (xs[t] == xs[t + 1])
                        lw += _log(data.p_c if agree else 1 - data.p_c)
            weights.append(lw)
        weights = np.array(weights)
        with np.errstate(divide="ignore"):
            z = np.log(np.sum(np.exp(weights)))
        log_z.append(z)
        best.append((weights.max(), paths[int(np.argmax(weights))]))
        probs = np.exp(weights - z) if np.isfinite(z) else np.zeros(len(paths))
        post.append(dict(zip(paths, probs)))
        for xs, p in zip(paths, probs):
            u_b[xs[0]] += p
            for t in range(n):
                gamma[lo + t, xs[t]] += p
                u_pi[xs[t], tr.s[t], tr.a[t]] += p
                if t + 1 < n:
                    u_t[xs[t], tr.s[t], tr.a[t], xs[t + 1]] += p
    pooled = u_t.sum(axis=tuple(ax for ax in range(3) if lt.shape[ax] == 1), keepdims=True)
    return dict(log_z=np.array(log_z), gamma=gamma, b_x=u_b, T_x=pooled, pi=u_pi, best=best,
                post=post)


def _check(res, bf):
    np.testing.assert_allclose(res.log_normalizer, bf["log_z"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.gamma, bf["gamma"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.counts.b_x, bf["b_x"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.counts.pi, bf["pi"], rtol=0, atol=1e-9)
    assert res.counts.T_x.shape == bf["T_x"].shape
    np.testing.assert_allclose(res.counts.T_x, bf["T_x"], rtol=0, atol=1e-9)


SCENARIOS = {"plain": (0.0, 0.0), "labels": (0.3, 0.0), "changepoints": (0.0, 0.6),
             "both": (0.25, 0.5)}


@pytest.mark.parametrize("t_shape", SHAPES)
@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_forward_backward_matches_brute_force(t_shape, scenario):
    label_frac, cp_frac = SCENARIOS[scenario]
    seed = SHAPES.index(t_shape) * 10 + list(SCENARIOS).index(scenario)
    lb, lt, lp = random_model(seed, t_shape=t_shape)
    data = random_data(seed + 100, [5, 1, 6, 3], label_frac=label_frac, cp_frac=cp_frac)
    bf = brute(data, lb, lt, lp)
    assert np.sum(np.isfinite(bf["log_z"])) >= 2
    _check(forward_backward(data, lb, lt, lp), bf)


@pytest.mark.parametrize("p_c", [0.7, 1.0])
def test_tilde_parameters_and_hard_changepoints(p_c):
    lb, lt, lp = random_model(7, t_shape=(3, 1, 2, 3), zero_frac=0.0, tilde=True)
    data = random_data(8, [6, 4], label_frac=0.2, cp_frac=0.7, p_c=p_c)
    _check(forward_backward(data, lb, lt, lp), brute(data, lb, lt, lp))


def test_switches_ignore_labels_and_changepoints():
    lb, lt, lp = random_model(9, t_shape=(3, 2, 1, 3))
    data = random_data(10, [5, 4], label_frac=0.4, cp_frac=0.6)
    for use_labels, use_cp in [(False, True), (True, False), (False, False)]:
        res = forward_backward(data, lb, lt, lp, use_labels=use_labels, use_changepoints=use_cp)
        _check(res, brute(data, lb, lt, lp, use_labels=use_labels, use_cp=use_cp))


def test_counts_are_consistent_and_gamma_optional():
    lb, lt, lp = random_model(11, t_shape=(3, 2, 2, 3), zero_frac=0.0)
    data = random_data(12, [6, 5, 4], cp_frac=0.3)
    res = forward_backward(data, lb, lt, lp, return_gamma=False)
    assert res.gamma is None
    assert np.isclose(res.counts.b_x.sum(), data.n_traces)
    assert np.isclose(res.counts.pi.sum(), data.n_steps)
    assert np.isclose(res.counts.T_x.sum(), data.n_steps - data.n_traces)
    full = forward_backward(data, lb, lt, lp)
    np.testing.assert_array_equal(full.log_normalizer, res.log_normalizer)


def test_multi_trace_call_equals_per_trace_calls_and_brute_force():
    lb, lt, lp = random_model(13, t_shape=(3, 1, 1, 3), zero_frac=0.0)
    data = random_data(14, [4, 6, 2, 5, 1, 3], label_frac=0.1, cp_frac=0.3)
    joint = forward_backward(data, lb, lt, lp)
    np.testing.assert_allclose(joint.log_normalizer, brute(data, lb, lt, lp)["log_z"], atol=1e-9)
    for i in range(data.n_traces):
        one = forward_backward(data.subset([i]), lb, lt, lp)
        np.testing.assert_allclose(one.log_normalizer[0], joint.log_normalizer[i], atol=1e-12)


def test_strided_input_arrays_are_accepted():
    lb, lt, lp = random_model(26, zero_frac=0.0)
    base = random_data(27, [10, 8], label_frac=0.3, cp_frac=0.3)
    s2, a2 = np.repeat(base.s, 2)[::2], np.repeat(base.a, 2)[::2]  # non-contiguous views
    strided = Trajectories(s2, a2, base.offsets, np.repeat(base.x, 2)[::2],
                           np.repeat(base.c, 2)[::2], base.p_c)
    assert not strided.s.flags.c_contiguous
    np.testing.assert_array_equal(forward_backward(strided, lb, lt, lp).gamma,
                                  forward_backward(base, lb, lt, lp).gamma)


def test_long_trace_stays_finite():
    K, S, A, n = 5, 10, 20, 100_000
    lb, lt, lp = random_model(15, K, S, A, (K, S, A, K), zero_frac=0.0)
    data = random_data(16, [n, 300], K, S, A, label_frac=0.001, cp_frac=0.01, p_c=0.9)
    res = forward_backward(data, lb, lt, lp)
    assert np.all(np.isfinite(res.log_normalizer))
    assert res.log_normalizer[0] < -1e5  # about n * ln(A): far beyond float range unscaled
    np.testing.assert_allclose(res.gamma.sum(axis=1), 1.0, atol=1e-9)
    path, log_prob = viterbi(data, lb, lt, lp)
    assert np.all(np.isfinite(log_prob)) and np.all(log_prob <= res.log_normalizer + 1e-6)
    assert np.all((path >= 0) & (path < K))


def test_impossible_trace_gives_neg_inf_not_nan():
    lb, lt, lp = random_model(17, t_shape=(3, 1, 1, 3), zero_frac=0.0)
    lp[:, 0, 1] = -np.inf  # action 1 in state 0 is impossible in every latent state
    data = Trajectories.from_lists([[0, 0, 1], [1, 1]], [[0, 1, 0], [0, 1]])
    res = forward_backward(data, lb, lt, lp)
    assert res.log_normalizer[0] == -np.inf and np.isfinite(res.log_normalizer[1])
    for arr in (res.gamma, res.counts.b_x, res.counts.T_x, res.counts.pi):
        assert not np.any(np.isnan(arr))
    assert np.all(res.gamma[:3] == 0)
    path, log_prob = viterbi(data, lb, lt, lp)
    assert np.all(path[:3] == -1) and log_prob[0] == -np.inf
    assert np.all(marginal_decode(data, lb, lt, lp)[:3] == -1)
    assert np.all(ffbs(data, lb, lt, lp, 0)[:3] == -1)


@pytest.mark.parametrize("t_shape", SHAPES[:3])
def test_viterbi_matches_brute_force(t_shape):
    lb, lt, lp = random_model(18 + SHAPES.index(t_shape), t_shape=t_shape)
    data = random_data(19, [6, 2, 5, 4], label_frac=0.2, cp_frac=0.5)
    bf = brute(data, lb, lt, lp)
    path, log_prob = viterbi(data, lb, lt, lp)
    for i, piece in enumerate(data.split(path)):
        np.testing.assert_allclose(log_prob[i], bf["best"][i][0], atol=1e-9)
        if np.isfinite(bf["best"][i][0]):
            assert tuple(piece) == bf["best"][i][1]


def test_marginal_decode_is_argmax_of_gamma():
    lb, lt, lp = random_model(20, zero_frac=0.0)
    data = random_data(21, [5, 6], cp_frac=0.4)
    gamma = brute(data, lb, lt, lp)["gamma"]
    np.testing.assert_array_equal(marginal_decode(data, lb, lt, lp), np.argmax(gamma, axis=1))


def test_ffbs_path_frequencies_match_exact_posterior():
    K, reps = 2, 20_000
    lb, lt, lp = random_model(22, K, 2, 2, (K, 2, 2, K), zero_frac=0.0)
    one = random_data(23, [4], K, label_frac=0.0, cp_frac=0.5, p_c=0.75)
    data = Trajectories.concatenate([one] * reps)  # each copy draws from its own stream
    post = brute(one, lb, lt, lp)["post"][0]
    draws = ffbs(data, lb, lt, lp, seed=5).reshape(reps, 4)
    observed = {p: 0 for p in post}
    for row in map(tuple, draws):
        observed[row] += 1
    exp = np.array([post[p] * reps for p in post])
    obs = np.array([observed[p] for p in post])
    chi2 = np.sum((obs - exp) ** 2 / exp)
    assert chi2 < 45.0, f"chi-square {chi2:.1f} over {len(post) - 1} degrees of freedom"


def test_ffbs_is_seeded_and_respects_labels_and_hard_changepoints():
    lb, lt, lp = random_model(24, zero_frac=0.0)
    rng = np.random.default_rng(25)
    truth = rng.integers(0, 3, (50, 30))  # labels and hard change-points from one true path
    x = np.where(rng.random(truth.shape) < 0.2, truth, -1)
    c = np.where(rng.random((50, 29)) < 0.5, (truth[:, 1:] == truth[:, :-1]).astype(int), -1)
    data = Trajectories.from_lists(list(rng.integers(0, 2, (50, 30))),
                                   list(rng.integers(0, 2, (50, 30))), x=list(x), c=list(c), p_c=1.0)
    a, b = ffbs(data, lb, lt, lp, 3), ffbs(data, lb, lt, lp, 3)
    np.testing.assert_array_equal(a, b)
    assert np.any(a != ffbs(data, lb, lt, lp, 4))
    known = data.x >= 0
    np.testing.assert_array_equal(a[known], data.x[known])
    cps = np.flatnonzero(data.c >= 0)
    np.testing.assert_array_equal((a[cps] == a[cps + 1]).astype(int), data.c[cps])


# ------------------------------------------------------------------ bad inputs
def _ok():
    lb, lt, lp = random_model(30, t_shape=(3, 2, 2, 3))
    return random_data(31, [4, 3], label_frac=0.3), lb, lt, lp


def test_bad_log_b_x_shape_names_argument():
    data, lb, lt, lp = _ok()
    with pytest.raises(InvalidModelError, match="log_b_x"):
        forward_backward(data, lb[:2], lt, lp)


def test_bad_log_T_x_shape_names_argument():
    data, lb, lt, lp = _ok()
    with pytest.raises(InvalidModelError, match="log_T_x: axis 1"):
        forward_backward(data, lb, np.zeros((3, 3, 2, 3)), lp)
    with pytest.raises(InvalidModelError, match="log_T_x"):
        viterbi(data, lb, lt[..., :2], lp)


def test_bad_log_pi_ndim_names_argument():
    data, lb, lt, lp = _ok()
    with pytest.raises(InvalidModelError, match="log_pi"):
        ffbs(data, lb, lt, lp[0], 0)


def test_nan_parameter_names_argument():
    data, lb, lt, lp = _ok()
    bad_pi = lp.copy()
    bad_pi[1, 0, 1] = np.nan
    # one rule, one message (Rust's, LogParams::check) through the package and the binding
    with pytest.raises(InvalidModelError, match=r"log_pi: entry \(1, 0, 1\) is NaN"):
        forward_backward(data, lb, lt, bad_pi)
    bad_t = lt.copy()
    bad_t[0, 1, 0, 2] = np.inf
    with pytest.raises(InvalidModelError, match=r"log_T_x: entry \(0, 1, 0, 2\) is inf"):
        forward_backward(data, lb, bad_t, lp)
    with pytest.raises(InvalidModelError, match=r"log_T_x: entry \(0, 1, 0, 2\) is NaN"):
        _core.amm_viterbi(data.s, data.a, data.offsets, None, None, None, lb,
                          np.where(bad_t == np.inf, np.nan, bad_t), lp)


def test_state_out_of_range_names_argument():
    _, lb, lt, lp = _ok()
    data = Trajectories.from_lists([[0, 2, 1]], [[0, 1, 1]])
    with pytest.raises(InvalidDataError, match="s: entry 1 is 2"):
        forward_backward(data, lb, lt, lp)


def test_action_out_of_range_names_argument():
    _, lb, lt, lp = _ok()
    data = Trajectories.from_lists([[0, 1, 1]], [[0, 1, 5]])
    with pytest.raises(InvalidDataError, match="a: entry 2 is 5"):
        viterbi(data, lb, lt, lp)


def test_label_out_of_range_names_argument():
    _, lb, lt, lp = _ok()
    data = Trajectories.from_lists([[0, 1, 1]], [[0, 1, 1]], x=[[0, 3, -1]])
    with pytest.raises(InvalidDataError, match="x: entry 1 is 3"):
        forward_backward(data, lb, lt, lp)
    forward_backward(data, lb, lt, lp, use_labels=False)  # labels ignored: accepted


def test_data_must_be_trajectories():
    _, lb, lt, lp = _ok()
    with pytest.raises(InvalidDataError, match="data"):
        forward_backward({"s": [0]}, lb, lt, lp)


def test_rust_boundary_validates_offsets_and_p_c():
    data, lb, lt, lp = _ok()
    s, a = data.s.copy(), data.a.copy()
    with pytest.raises(InvalidDataError, match="offsets"):
        _core.amm_forward_backward(s, a, np.array([0, 5, 5, 7]), None, None, None, lb, lt, lp)
    with pytest.raises(InvalidDataError, match="offsets: ends at 6"):
        _core.amm_viterbi(s, a, np.array([0, 6]), None, None, None, lb, lt, lp)
    c = np.full(s.size, -1)
    c[0] = 1
    with pytest.raises(InvalidConfigError, match="p_c"):
        _core.amm_ffbs(s, a, data.offsets, None, c, 0.4, lb, lt, lp, 0)
    with pytest.raises(InvalidModelError, match="log_b_x"):
        _core.amm_forward_backward(s, a, data.offsets, None, None, None, lb[:2], lt, lp)
