"""Property-based hardening of the learning surface (issue 12): AgentMarkovModel, the
learners' options and fit, the specs and the metrics, given any argument -- ints of any
size and sign, floats with NaN and infinities, bools, strings, None, numpy arrays of odd
dtypes and shapes -- give either a correct result or an adacorl error (AdacorlError and
ValueError) whose message names the argument: never an OverflowError, a TypeError, an
IndexError, a NaN result or a crash."""

import hypothesis.extra.numpy as hnp
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from adacorl.amm import PS1, PS2, PS3, PS4, AgentMarkovModel, AMMLearner, Trajectories
from adacorl.errors import AdacorlError
from adacorl.metrics import hamming_distance, match_latent, weighted_kl

ERROR = object()
K, S, A = 2, 3, 2
RNG = np.random.default_rng(0)


def _rows(shape):
    return RNG.dirichlet(np.ones(shape[-1]), size=shape[:-1])


TRUE = AgentMarkovModel(_rows((K,)), _rows((K, S, A, K)), _rows((S, A, S)), _rows((K, S, A)))
DATA = TRUE.sample(4, 12, seed=0)

any_ints = st.one_of(st.integers(-3, 12), st.integers(-2**80, 2**80),
                     st.sampled_from([2**31, 2**63, 2**64, -2**63]))
scalars = st.one_of(any_ints, st.floats(), st.booleans(), st.text(max_size=3), st.none())
arrays = hnp.arrays(dtype=st.sampled_from([np.float64, np.int64, np.bool_, np.complex128,
                                           np.float16, np.uint64]),
                    shape=hnp.array_shapes(min_dims=0, max_dims=4, min_side=0, max_side=3),
                    elements=None)
junk = st.one_of(scalars, arrays, st.lists(any_ints, max_size=4),
                 st.lists(st.floats(), max_size=4))


def outcome(fn, *args, **kwargs):
    """``fn``'s result, or ERROR when it raised an adacorl ValueError naming an argument."""
    try:
        return fn(*args, **kwargs)
    except KeyboardInterrupt:
        raise
    except BaseException as e:  # noqa: BLE001 - the property is about every exception
        assert isinstance(e, AdacorlError) and isinstance(e, ValueError), \
            f"{type(e).__module__}.{type(e).__name__}: {e}"
        assert ":" in str(e), f"the message names no argument: {e}"
        return ERROR


@given(st.sampled_from(["b_x", "T_x", "T_s", "pi"]), junk)
def test_model_parameters(which, value):
    params = {"b_x": TRUE.b_x, "T_x": TRUE.T_x, "T_s": TRUE.T_s, "pi": TRUE.pi, which: value}
    m = outcome(AgentMarkovModel, **params)
    if m is not ERROR:  # accepted: then it really is a model (rows are distributions)
        for arr in (m.b_x, m.T_x, m.T_s, m.pi):
            assert np.all(np.isfinite(arr)) and np.allclose(arr.sum(axis=-1), 1.0, atol=1e-5)


@given(any_ints | st.floats() | st.booleans(), any_ints | st.floats() | st.none())
def test_model_sampling(n, length):
    d = outcome(TRUE.sample, n, length if length is not None else 5, seed=0)
    if d is not ERROR:
        assert d.n_traces == n and np.all((d.s >= 0) & (d.s < S))


@given(st.sampled_from(["n_latent", "alpha", "rho", "max_iter", "tol", "n_init", "init",
                        "tx_depends_on", "init_iter", "gibbs_iter", "random_state",
                        "unlabelled_tail", "verbose", "callback"]), junk)
def test_learner_options(name, value):
    kw = {"max_iter": 3, name: value}
    if name != "n_latent":
        kw["n_latent"] = K
    lr = outcome(AMMLearner, **kw)
    if lr is ERROR:
        return
    fitted = outcome(lr.fit, DATA, TRUE.T_s)
    if fitted is not ERROR:
        m = fitted.model_
        assert np.all(np.isfinite(fitted.elbo_)) and np.allclose(m.pi.sum(-1), 1.0)


@given(st.sampled_from(["s", "a", "x"]), st.lists(junk, min_size=1, max_size=3))
def test_trajectories_from_lists(field, values):
    base = {"s": [[0, 1, 2], [1, 0]], "a": [[0, 1, 0], [1, 1]], "x": [[0, 0, 1], [1, -1]]}
    base[field] = values
    d = outcome(Trajectories.from_lists, base["s"], base["a"], base["x"])
    if d is not ERROR:
        assert d.s.dtype.kind == "i" and d.n_steps == len(d.s) == len(d.a)
        fit = outcome(AMMLearner(K, max_iter=2).fit, d, TRUE.T_s)
        assert fit is ERROR or np.all(np.isfinite(fit.elbo_))


@given(st.sampled_from(["PS1", "PS2", "PS3", "PS4"]), junk, junk)
def test_specs(kind, a, b):
    make = {"PS1": lambda: PS1(a, b), "PS2": lambda: PS2(a, b, 0), "PS3": lambda: PS3(a, b),
            "PS4": lambda: PS4(a)}[kind]
    spec = outcome(make)
    if spec is not ERROR:
        fit = outcome(AMMLearner(K, max_iter=2, constraints=[spec]).fit, DATA, TRUE.T_s)
        assert fit is ERROR or np.all(np.isfinite(fit.elbo_))


@given(junk, junk)
def test_metrics(true_x, pred_x):
    h = outcome(hamming_distance, true_x, pred_x)
    assert h is ERROR or 0.0 <= h <= 1.0
    m = outcome(match_latent, true_x, pred_x)
    assert m is ERROR or np.asarray(m).ndim == 1


@given(junk)
def test_weighted_kl_matching(matching):
    r = outcome(weighted_kl, TRUE, TRUE, DATA, matching)
    if r is not ERROR:
        assert all(v >= -1e-12 for v in r.values())


def test_extreme_concentrations_and_tx_names_name_the_argument():
    import pytest

    from adacorl.errors import InvalidConfigError

    for name, value in (("alpha", 5e-324), ("alpha", 1e305), ("rho", 1e-13)):
        with pytest.raises(InvalidConfigError, match=rf"{name}: every entry must lie in"):
            AMMLearner(K, max_iter=2, **{name: value}).fit(DATA, TRUE.T_s)
    with pytest.raises(InvalidConfigError, match="tx_depends_on"):
        AMMLearner(K, max_iter=2, tx_depends_on=np.zeros((1, 0))).fit(DATA, TRUE.T_s)
    with pytest.raises(AdacorlError, match="b_x"):
        AgentMarkovModel(np.array([8.9e307, 8.9e307]), TRUE.T_x, TRUE.T_s, TRUE.pi)
