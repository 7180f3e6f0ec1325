"""Parametric AMM learning: Dirichlet posterior pieces, the local step, VI (AMMLearner)."""

import itertools

import numpy as np
import pytest
from scipy.special import digamma, logsumexp
from scipy.stats import dirichlet

from adacorl.amm import AgentMarkovModel, Trajectories
from adacorl.amm.learners import ELBO_RTOL, AMMLearner
from adacorl.amm.estep import LocalStep
from adacorl.amm.posterior import DirichletPosterior, make_prior, tx_shape
from adacorl.amm.vi import elbo, global_update, kl_dirichlet, kl_divergence
from adacorl.errors import InvalidConfigError, InvalidDataError, InvalidModelError

K, S, A = 2, 3, 3


def toy_model(seed: int = 0, stay: float = 0.9) -> AgentMarkovModel:
    """Two latent states with clearly different policies and sticky dynamics."""
    rng = np.random.default_rng(seed)
    T_s = rng.dirichlet(np.ones(S), size=(S, A))
    pi = np.empty((K, S, A))
    pi[0] = [0.75, 0.15, 0.10]
    pi[1] = [0.10, 0.15, 0.75]
    T_x = np.empty((K, S, A, K))
    T_x[0] = [stay, 1 - stay]
    T_x[1] = [1 - stay, stay]
    return AgentMarkovModel(np.array([0.6, 0.4]), T_x, T_s, pi)


def permutation_error(true_x: np.ndarray, pred_x: np.ndarray) -> tuple[float, tuple[int, ...]]:
    """Smallest Hamming error over relabellings of ``pred_x`` (K! tries, K small)."""
    best = (2.0, ())
    for perm in itertools.permutations(range(K)):
        err = float(np.mean(np.asarray(perm)[pred_x] != true_x))
        best = min(best, (err, perm))
    return best


def param_error(true: AgentMarkovModel, learned: AgentMarkovModel, perm=tuple(range(K))) -> float:
    """Largest absolute difference over b_x, T_x (full), pi after relabelling ``learned``."""
    p = np.asarray(perm)
    inv = np.argsort(p)  # learned state j is true state p[j]
    b = learned.b_x[inv]
    T = learned.T_x_full()[inv][..., inv]
    pi = learned.pi[inv]
    return max(np.abs(b - true.b_x).max(), np.abs(T - true.T_x_full()).max(),
               np.abs(pi - true.pi).max())


# ----------------------------------------------------------------------------- pure pieces
def test_kl_dirichlet_matches_entropy_identity():
    rng = np.random.default_rng(1)
    for _ in range(5):
        p, q = rng.uniform(0.3, 5, size=4), rng.uniform(0.3, 5, size=4)
        cross = -(dirichlet.logpdf(np.full(4, 0.25), q) - np.sum((q - 1) * np.log(0.25)))
        # E_p[ln q(theta)] = -lnB(q) + sum (q_i - 1) E_p[ln theta_i]
        e_log = digamma(p) - digamma(p.sum())
        e_ln_q = -cross + np.sum((q - 1) * e_log)
        want = -dirichlet.entropy(p) - e_ln_q
        assert kl_dirichlet(p, q) == pytest.approx(want, rel=1e-10, abs=1e-12)
    assert kl_dirichlet(p, p) == pytest.approx(0.0, abs=1e-12)
    rows = rng.uniform(0.5, 3, size=(3, 2, 4))
    assert kl_dirichlet(rows, 1.0).shape == (3, 2)
    assert np.all(kl_dirichlet(rows, 1.0) > 0)


def test_expected_log_matches_monte_carlo():
    post = DirichletPosterior(b_x=[2.0, 5.0], T_x=np.full((2, 1, 1, 2), 3.0),
                              pi=np.array([[[1.0, 2.0]], [[4.0, 0.5]]]))
    draws = np.random.default_rng(0).dirichlet(post.pi[1, 0], size=200_000)
    mc = np.log(draws).mean(axis=0)
    np.testing.assert_allclose(post.expected_log()["pi"][1, 0], mc, atol=0.02)
    # tilde parameters are subnormalised (Jensen)
    assert np.all(np.exp(post.expected_log()["b_x"]).sum() < 1)


def test_posterior_mean_is_normalised_lambda():
    m = toy_model()
    prior = make_prior(K, S, A, alpha=2.0, rho=np.arange(1, A + 1), tx_depends_on=("x", "a"))
    assert prior.T_x.shape == (K, 1, A, K) == tx_shape(K, S, A, ("x", "a"))
    mean = prior.mean(m.T_s)
    np.testing.assert_allclose(mean.pi[1, 2], np.arange(1, A + 1) / 6)
    np.testing.assert_allclose(mean.T_x.sum(axis=-1), 1.0)


def test_global_update_is_prior_plus_counts_and_row_solver_hook():
    prior = make_prior(K, S, A, alpha=0.5, rho=2.0)
    rng = np.random.default_rng(3)
    counts = {name: rng.uniform(0, 4, size=lam.shape) for name, lam in prior.items()}
    post = global_update(prior, counts)
    for name, lam in post.items():
        np.testing.assert_array_equal(lam, getattr(prior, name) + counts[name])
    seen = {}

    def solver(name, prior_rows, counts_rows):
        seen[name] = (prior_rows.shape, counts_rows.shape)
        return np.full(prior_rows.shape, 7.0) if name == "pi" else None

    post = global_update(prior, counts, row_solver=solver)
    assert seen == {"b_x": ((1, K), (1, K)), "T_x": ((K * S * A, K),) * 2, "pi": ((K * S, A),) * 2}
    assert np.all(post.pi == 7.0)
    np.testing.assert_array_equal(post.T_x, prior.T_x + counts["T_x"])
    with pytest.raises(InvalidConfigError, match=r"^row_solver: returned shape"):
        global_update(prior, counts, row_solver=lambda n, p, c: p[:1])


def test_elbo_is_log_z_minus_kl():
    prior = make_prior(K, S, A)
    post = prior.replace(pi=prior.pi + 1.0)
    assert kl_divergence(prior, prior) == pytest.approx(0.0, abs=1e-12)
    want = -3.0 - float(kl_dirichlet(post.pi, prior.pi).sum())
    assert elbo(np.array([-1.0, -2.0]), post, prior) == pytest.approx(want)
    rng = np.random.default_rng(8)
    prior = make_prior(K, S, A, alpha=0.4, rho=np.linspace(0.5, 2, A), tx_depends_on=("x", "s"))
    post = prior.replace(**{n: lam * rng.uniform(0.2, 30, lam.shape) for n, lam in prior.items()})
    rowwise = sum(kl_dirichlet(lam, getattr(prior, n)).sum() for n, lam in post.items())
    assert kl_divergence(post, prior) == pytest.approx(rowwise, rel=1e-12)


# ----------------------------------------------------------------------------- local step
def _brute_force(data: Trajectories, logs: dict, shapes: dict):
    """Enumerate every latent path of every trace: ln Z total and expected counts."""
    total = 0.0
    counts = {k: np.zeros(v) for k, v in shapes.items()}
    for i in range(data.n_traces):
        tr = data[i]
        n = tr.s.size
        paths, weights = [], []
        for x in itertools.product(range(K), repeat=n):
            x = np.asarray(x)
            if tr.x is not None and np.any((tr.x >= 0) & (tr.x != x)):
                continue
            lp = logs["b_x"][x[0]] + logs["pi"][x, tr.s, tr.a].sum()
            for t in range(n - 1):
                idx = tuple(v if shapes["T_x"][j] > 1 else 0
                            for j, v in enumerate((x[t], tr.s[t], tr.a[t])))
                lp += logs["T_x"][idx + (x[t + 1],)]
                if tr.c is not None and tr.c[t] >= 0:
                    agree = (tr.c[t] == 1) == (x[t + 1] == x[t])
                    lp += np.log(data.p_c if agree else 1 - data.p_c)
            paths.append(x)
            weights.append(lp)
        lz = logsumexp(weights)
        total += lz
        for x, lp in zip(paths, weights):
            w = np.exp(lp - lz)
            counts["b_x"][x[0]] += w
            np.add.at(counts["pi"], (x, tr.s, tr.a), w)
            for t in range(n - 1):
                idx = tuple(v if shapes["T_x"][j] > 1 else 0
                            for j, v in enumerate((x[t], tr.s[t], tr.a[t])))
                counts["T_x"][idx + (x[t + 1],)] += w
    return total, counts


@pytest.mark.parametrize("tied", [("x", "s", "a"), ("x",)])
def test_local_step_matches_brute_force(tied):
    data = Trajectories.from_lists(
        s=[[0, 1, 2, 1], [2, 2, 0], [1, 0, 0, 2, 1]],
        a=[[1, 0, 2, 2], [0, 1, 1], [2, 2, 0, 1, 0]],
        x=[None, [1, 0, 0], [-1, 1, -1, -1, 0]],  # unlabelled, full, partial
        c=[[1, 0, -1], None, [1, -1, 0, 1]],
        p_c=0.8,
    )
    rng = np.random.default_rng(5)
    prior = make_prior(K, S, A, tx_depends_on=tied)
    post = prior.replace(**{n: lam + rng.uniform(0, 3, lam.shape) for n, lam in prior.items()})
    logs = post.expected_log()
    shapes = {n: lam.shape for n, lam in prior.items()}
    plan = LocalStep(data, shapes)
    assert list(plan.labelled) == [1] and list(plan.rest) == [0, 2]
    got = plan(logs)
    want_z, want_counts = _brute_force(data, logs, shapes)
    assert got.log_z == pytest.approx(want_z, rel=1e-10)
    for name in shapes:
        np.testing.assert_allclose(got.counts[name], want_counts[name], atol=1e-10)


# ----------------------------------------------------------------------------- VI
def _elbo_is_monotone(elbos: np.ndarray) -> bool:
    drops = -np.diff(elbos) / np.abs(elbos[:-1])
    return bool(np.all(drops <= ELBO_RTOL))


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("variant", ["plain", "changepoints", "labels", "scattered", "mixed"])
def test_elbo_never_decreases(seed, variant):
    m = toy_model(seed)
    data = m.sample(6, 30, seed=seed)
    scattered = np.where(np.arange(data.n_steps) % 7 == 0, data.x, -1)
    if variant == "changepoints":
        data = data.changepoints_from_labels([0, 2], p_c=0.9, random_state=seed).without_labels()
    elif variant == "labels":
        data = data.keep_labels([1])
    elif variant == "scattered":  # a few labelled steps in every trace
        data = data.with_labels(scattered)
    elif variant == "mixed":  # one labelled trace, change-points, scattered labels
        x = np.where(data.trace_index == 1, data.x, scattered)
        data = data.changepoints_from_labels([0, 3], p_c=0.8, random_state=seed).with_labels(x)
    else:
        data = data.without_labels()
    learner = AMMLearner(K, alpha=0.7, rho=0.9, max_iter=40, tol=0.0, random_state=seed).fit(
        data, m.T_s)
    assert learner.n_iter_ == 40 and not learner.converged_
    assert _elbo_is_monotone(learner.elbo_)
    assert learner.elbo_[-1] > learner.elbo_[0]


def test_elbo_never_decreases_with_gibbs_init_and_tied_transitions():
    m = toy_model(4)
    data = m.sample(6, 30, seed=4).without_labels()
    learner = AMMLearner(K, init="gibbs", gibbs_iter=5, tx_depends_on=("x",), max_iter=30,
                         tol=0.0, random_state=4).fit(data, m.T_s)
    assert learner.posterior_.T_x.shape == (K, 1, 1, K)
    assert _elbo_is_monotone(learner.elbo_)


def test_full_labels_give_exact_closed_form_posterior():
    m = toy_model(0)
    data = m.sample(5, 25, seed=9)
    learner = AMMLearner(K, alpha=0.5, rho=2.0, random_state=0).fit(data, m.T_s)
    b, T, pi = np.zeros(K), np.zeros((K, S, A, K)), np.zeros((K, S, A))
    for tr in data:
        b[tr.x[0]] += 1
        for t in range(tr.s.size):
            pi[tr.x[t], tr.s[t], tr.a[t]] += 1
            if t + 1 < tr.s.size:
                T[tr.x[t], tr.s[t], tr.a[t], tr.x[t + 1]] += 1
    np.testing.assert_array_equal(learner.posterior_.b_x, 0.5 + b)
    np.testing.assert_array_equal(learner.posterior_.T_x, 0.5 + T)
    np.testing.assert_array_equal(learner.posterior_.pi, 2.0 + pi)
    assert learner.n_iter_ == 1 and learner.converged_
    np.testing.assert_array_equal(learner.labels_, data.x)  # labels clamp the decoding


def test_supervised_parameter_error_falls_with_data():
    m = toy_model(2)
    errors = []
    for n_traces in (4, 40, 400):
        data = m.sample(n_traces, 40, seed=n_traces)
        learner = AMMLearner(K, random_state=0).fit(data, m.T_s)
        errors.append(param_error(m, learner.model_))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.05


def test_unsupervised_vi_recovers_well_separated_states():
    m = toy_model(1, stay=0.95)
    data = m.sample(16, 60, seed=3)
    learner = AMMLearner(K, n_init=3, random_state=0).fit(data.without_labels(), m.T_s)
    err, perm = permutation_error(data.x, learner.labels_)
    assert err < 0.1
    assert np.abs(learner.model_.pi[np.argsort(perm)] - m.pi).max() < 0.2
    test = m.sample(4, 60, seed=99)
    assert permutation_error(test.x, learner.predict(test))[0] < 0.15


def test_semi_supervised_labels_fix_the_state_names():
    m = toy_model(1, stay=0.95)
    truth = m.sample(12, 50, seed=5)
    data = truth.keep_labels([0, 1])
    learner = AMMLearner(K, random_state=3).fit(data, m.T_s)
    assert np.mean(learner.labels_ == truth.x) > 0.9  # no relabelling needed
    lab = np.flatnonzero(data.x >= 0)
    np.testing.assert_array_equal(learner.labels_[lab], data.x[lab])


def test_certain_changepoints_keep_x_constant():
    m = toy_model(0)
    data = m.sample(4, 20, seed=1)
    c = np.where(np.arange(data.n_steps) % 20 == 19, -1, 1)  # "x stays" everywhere
    data = data.without_labels().with_changepoints(c, p_c=1.0)
    learner = AMMLearner(K, max_iter=20, random_state=0).fit(data, m.T_s)
    for piece in data.split(learner.labels_):
        assert np.all(piece == piece[0])
    assert _elbo_is_monotone(learner.elbo_)


def test_more_restarts_never_lower_the_final_elbo():
    m = toy_model(3)
    data = m.sample(5, 30, seed=2).without_labels()
    one = AMMLearner(K, n_init=1, max_iter=25, random_state=11).fit(data, m.T_s)
    three = AMMLearner(K, n_init=3, max_iter=25, random_state=11).fit(data, m.T_s)
    assert three.elbo_[-1] >= one.elbo_[-1]


def test_same_random_state_same_fit_and_score_predict_api():
    m = toy_model(0)
    data = m.sample(4, 30, seed=0).without_labels()
    a = AMMLearner(K, max_iter=10, random_state=5).fit(data, m.T_s)
    b = AMMLearner(K, max_iter=10, random_state=5).fit(data, m.T_s)
    np.testing.assert_array_equal(a.posterior_.pi, b.posterior_.pi)
    np.testing.assert_array_equal(a.elbo_, b.elbo_)
    assert a.labels_.shape == (data.n_steps,)
    assert a.predict(data, method="marginal").shape == (data.n_steps,)
    assert a.score(data) == pytest.approx(a.model_.log_likelihood(data))
    assert a.score(data) > -np.inf
    assert a.get_params()["max_iter"] == 10


# ----------------------------------------------------------------------------- bad input
@pytest.fixture(scope="module")
def small():
    m = toy_model(0)
    return m.sample(2, 6, seed=0), m.T_s


@pytest.mark.parametrize("kwargs, cls, name", [
    (dict(n_latent=0), InvalidConfigError, "n_latent"),
    (dict(n_latent=None), InvalidConfigError, "n_latent"),
    (dict(n_latent=2.5), InvalidConfigError, "n_latent"),
    (dict(alpha=0.0), InvalidConfigError, "alpha"),
    (dict(alpha=-1.0), InvalidConfigError, "alpha"),
    (dict(alpha=float("nan")), InvalidConfigError, "alpha"),
    (dict(alpha=np.ones((3, 3, 3))), InvalidConfigError, "alpha"),
    (dict(rho=0.0), InvalidConfigError, "rho"),
    (dict(rho=float("nan")), InvalidConfigError, "rho"),
    (dict(max_iter=0), InvalidConfigError, "max_iter"),
    (dict(tol=-1e-3), InvalidConfigError, "tol"),
    (dict(n_init=0), InvalidConfigError, "n_init"),
    (dict(init="bogus"), InvalidConfigError, "init"),
    (dict(init_iter=0), InvalidConfigError, "init_iter"),
    (dict(gibbs_iter=0), InvalidConfigError, "gibbs_iter"),
    (dict(tx_depends_on=("x", "y")), InvalidConfigError, "tx_depends_on"),
    (dict(constraints=42), InvalidConfigError, "constraints"),
    (dict(truncation=5), InvalidConfigError, "truncation"),
    (dict(random_state=-1), InvalidConfigError, "random_state"),
])
def test_bad_config_names_the_argument(small, kwargs, cls, name):
    data, T_s = small
    kw = dict(n_latent=K, max_iter=2)
    kw.update(kwargs)
    n_latent = kw.pop("n_latent")
    with pytest.raises(cls, match=rf"^{name}: "):
        AMMLearner(n_latent, **kw).fit(data, T_s)


def test_T_s_shape_mismatch(small):
    data, T_s = small
    with pytest.raises(InvalidModelError, match=r"^T_s: expected shape \(S, A, S\)"):
        AMMLearner(K).fit(data, T_s[:, :, :2] / T_s[:, :, :2].sum(-1, keepdims=True))


def test_T_s_unnormalised(small):
    data, T_s = small
    with pytest.raises(InvalidModelError, match=r"^T_s: row \(0, 0\) sums to"):
        AMMLearner(K).fit(data, T_s * 0.9)


def test_state_outside_T_s(small):
    data, T_s = small
    with pytest.raises(InvalidDataError, match=r"^s: state 2 in data is outside T_s's S = 2"):
        AMMLearner(K).fit(data.without_labels(), np.full((2, A, 2), 0.5))


def test_action_outside_T_s(small):
    data, T_s = small
    with pytest.raises(InvalidDataError, match=r"^a: action 2 in data is outside T_s's A = 2"):
        AMMLearner(K).fit(data, np.full((S, 2, S), 1 / S))


def test_label_outside_n_latent(small):
    data, T_s = small
    with pytest.raises(InvalidDataError, match=r"^x: label 1 in data is outside \[0, n_latent = 1\)"):
        AMMLearner(1).fit(data, T_s)


def test_transition_impossible_under_T_s(small):
    data, T_s = small
    T_s = np.zeros((S, A, S))
    T_s[:, :, 0] = 1.0  # every move leads to state 0
    with pytest.raises(InvalidDataError, match=r"^T_s: the observed transition"):
        AMMLearner(K).fit(data, T_s)


def test_empty_or_wrong_data(small):
    _, T_s = small
    with pytest.raises(InvalidDataError, match=r"^data: expected adacorl.amm.Trajectories"):
        AMMLearner(K).fit([], T_s)


def test_predict_before_fit_and_bad_method(small):
    data, T_s = small
    with pytest.raises(InvalidConfigError, match=r"^AMMLearner: call fit"):
        AMMLearner(K).predict(data)
    learner = AMMLearner(K, max_iter=2, random_state=0).fit(data, T_s)
    with pytest.raises(InvalidConfigError, match=r"^method: "):
        learner.predict(data, method="mode")


# ----------------------------------------------------------------------------- ELBO vs evidence
def _log_beta(v: np.ndarray) -> np.ndarray:
    from scipy.special import gammaln

    return gammaln(v).sum(axis=-1) - gammaln(v.sum(axis=-1))


def _log_joint_marginal(prior, counts) -> float:
    """``ln p(x, data | T_s)`` with theta integrated out: Dirichlet-multinomial per row."""
    return float(sum((_log_beta(lam + counts[n]) - _log_beta(lam)).sum() for n, lam in prior.items()))


def _log_T_s(data, T_s) -> float:
    return sum(float(np.log(T_s[tr.s[:-1], tr.a[:-1], tr.s[1:]]).sum()) for tr in data)


def test_supervised_elbo_equals_the_exact_evidence():
    # with every x known, q = exact posterior, so the bound is tight: ELBO = ln p(x, s, a)
    from adacorl.amm.counts import sequence_counts

    m = toy_model(1)
    data = m.sample(3, 10, seed=2)
    learner = AMMLearner(K, alpha=0.8, rho=1.5).fit(data, m.T_s)
    prior = learner.prior_
    counts = sequence_counts(data, data.x, {n: lam.shape for n, lam in prior.items()})
    want = _log_joint_marginal(prior, counts) + _log_T_s(data, m.T_s)
    assert learner.elbo_[-1] == pytest.approx(want, rel=1e-12)


def test_unsupervised_elbo_bounds_the_exact_evidence():
    # ln p(data) = logsumexp over all latent paths of the Dirichlet-multinomial joint
    from adacorl.amm.counts import sequence_counts

    m = toy_model(0)
    data = m.sample(2, 5, seed=1).without_labels()
    learner = AMMLearner(K, alpha=1.0, rho=1.0, n_init=3, tol=1e-10, max_iter=200,
                         tx_depends_on=("x",), random_state=0).fit(data, m.T_s)
    shapes = {n: lam.shape for n, lam in learner.prior_.items()}
    joints = [
        _log_joint_marginal(learner.prior_, sequence_counts(data, np.asarray(x), shapes))
        for x in itertools.product(range(K), repeat=data.n_steps)
    ]
    evidence = logsumexp(joints) + _log_T_s(data, m.T_s)
    assert learner.elbo_[-1] <= evidence
    # not far below either: mean-field misses the K! label-switched modes (ln 2) and the
    # x-theta coupling of so little data (measured gap about 3 nats)
    assert learner.elbo_[-1] > evidence - 4.0
