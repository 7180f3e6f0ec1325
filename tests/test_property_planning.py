"""Property-based hardening of the planning surface (issue 12): any argument -- ints of any
size and sign, floats with NaN and infinities, bools, strings, None, numpy scalars, numpy
arrays of odd dtypes and shapes -- given to the models, beliefs, bounds, DespotConfig /
solve / plan and tabular_pomdp gives either a correct result or an adacorl error (a
subclass of both AdacorlError and ValueError): never a PanicException, an OverflowError, a
TypeError, an abort or a hang. Profiles: "ci" (make test) is bounded, "fuzz" (make fuzz)
runs many more examples."""

import numpy as np
import hypothesis.extra.numpy as hnp
from hypothesis import given
from hypothesis import strategies as st

from adacorl.errors import AdacorlError
from adacorl.planning import (DespotConfig, ExactBelief, ParticleBelief, bounds,
                              rock_sample, solve, tabular_pomdp, tag, tiger)

ERROR = object()
MODELS = {"tiger": tiger(), "tag": tag(), "rock": rock_sample(5, 3)}
BOUNDS = bounds(MODELS["tiger"], verbose=0)

small_ints = st.integers(-3, 40)
any_ints = st.one_of(small_ints, st.integers(-2**80, 2**80),
                     st.sampled_from([2**31, 2**32, 2**63, 2**64, 2**70, -2**63, -1]))
np_scalars = st.one_of(
    st.integers(-2**63, 2**63 - 1).map(np.int64), st.integers(0, 255).map(np.uint8),
    st.integers(0, 2**64 - 1).map(np.uint64), st.floats(width=32).map(np.float32),
    st.floats().map(np.float64), st.booleans().map(np.bool_))
scalars = st.one_of(any_ints, st.floats(), st.booleans(), st.text(max_size=3), st.none(),
                    np_scalars)
arrays = hnp.arrays(
    dtype=st.sampled_from([np.float64, np.int64, np.bool_, np.complex128, np.uint32,
                           np.float16, np.int8]),
    shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4))
junk = st.one_of(scalars, arrays, st.lists(any_ints, max_size=4), st.lists(st.floats(),
                                                                            max_size=4))


def outcome(fn, *args, **kwargs):
    """``fn``'s result, or ERROR when it raised an adacorl ValueError; anything else (a
    panic, OverflowError, TypeError, RuntimeError) fails the property."""
    try:
        return fn(*args, **kwargs)
    except KeyboardInterrupt:
        raise
    except BaseException as e:  # PanicException is a BaseException
        assert isinstance(e, AdacorlError) and isinstance(e, ValueError), \
            f"{type(e).__module__}.{type(e).__name__}: {e}"
        assert ":" in str(e), f"the message names no argument: {e}"
        return ERROR


model_names = st.sampled_from(sorted(MODELS))


@given(model_names, st.one_of(small_ints, scalars), st.one_of(small_ints, scalars),
       st.one_of(st.floats(0, 1, exclude_max=True), scalars))
def test_step(name, state, action, u):
    m = MODELS[name]
    r = outcome(m.step, state, action, u)
    if r is not ERROR:
        nxt, obs, reward, done = r
        assert 0 <= nxt < m.num_states and 0 <= obs < m.num_observations
        assert np.isfinite(reward) and isinstance(done, bool)


@given(model_names, junk, junk, junk)
def test_model_queries(name, a, b, c):
    m = MODELS[name]
    for fn, args in ((m.obs_prob, (a, b, c)), (m.transitions, (a, b)), (m.reward, (a, b)),
                     (m.is_terminal, (a,)), (m.mdp_upper_bound, (a,)),
                     (m.initial_particles, (a, b))):
        r = outcome(fn, *args)
        if fn is m.initial_particles and r is not ERROR:
            assert len(r) == a
            for s in r[:3]:  # every drawn particle is a state the model steps from
                nxt, obs, reward, done = m.step(int(s), 0, 0.5)
                assert 0 <= s < m.num_states and 0 <= nxt < m.num_states
                assert 0 <= obs < m.num_observations and np.isfinite(reward)


@given(model_names, st.one_of(st.integers(1, 30), junk), st.one_of(st.integers(0, 9), junk),
       st.lists(st.tuples(st.one_of(small_ints, scalars), st.one_of(small_ints, scalars)),
                max_size=3))
def test_particle_belief_then_plan(name, n, seed, updates):
    m = MODELS[name]
    b = outcome(ParticleBelief, m, num_particles=n, seed=seed)
    if b is ERROR:
        return
    assert len(b.particles) == int(n)
    for action, obs in updates:
        before = b.particles.copy()
        if outcome(b.update, action, obs) is ERROR:
            np.testing.assert_array_equal(b.particles, before)
    assert all(0 <= s < m.num_states for s in b.particles)
    p = solve(DespotConfig(K=10, D=4, time_budget=None, max_trials=3), m)
    assert p.plan(b) in range(m.num_actions)


@given(model_names, st.one_of(st.lists(small_ints, max_size=4), junk))
def test_explicit_particles(name, particles):
    m = MODELS[name]
    b = outcome(ParticleBelief, m, particles=particles)
    if b is not ERROR:
        assert all(0 <= s < m.num_states for s in b.particles)


@given(model_names, st.one_of(small_ints, junk), st.one_of(arrays, junk),
       st.one_of(small_ints, scalars), st.one_of(small_ints, scalars))
def test_exact_belief(name, observed, probs, action, obs):
    m = MODELS[name]
    b = outcome(ExactBelief, m, observed=observed, probs=probs)
    if b is ERROR:
        b = ExactBelief(m, seed=1)
    outcome(b.update, action, obs)
    assert abs(float(np.sum(b.probs)) - 1.0) < 1e-6


options = dict(
    K=st.one_of(st.integers(1, 12), any_ints, scalars),
    D=st.one_of(st.integers(1, 6), any_ints, scalars),
    lambda_=st.one_of(st.floats(0, 1), scalars),
    epsilon_0=st.one_of(st.floats(0, 1), scalars),
    xi=st.one_of(st.floats(0.01, 1), scalars),
    time_budget=st.one_of(st.none(), st.floats(1e-4, 5e-3), scalars),
    max_trials=st.one_of(st.integers(1, 4), any_ints, scalars),
    time_margin=st.one_of(st.just("auto"), st.floats(0, 1e-3), scalars),
    upper_bound=st.one_of(st.sampled_from(["mdp", "reward_range", BOUNDS]), junk),
    default_policy=st.one_of(st.sampled_from(["mode_mdp", "scenario_mdp", BOUNDS, 0]), junk),
    random_state=st.one_of(st.integers(0, 2**64), scalars),
)


@given(st.fixed_dictionaries(options), model_names)
def test_despot_config_solve_plan(kw, name):
    m = MODELS[name]
    if kw["time_budget"] is None and not isinstance(kw["max_trials"], (int, np.integer)):
        kw["max_trials"] = 3  # keep an accepted search bounded
    if isinstance(kw["max_trials"], (int, np.integer)) and kw["max_trials"] > 4:
        kw["max_trials"] = 4
    if isinstance(kw["K"], (int, np.integer)) and not isinstance(kw["K"], bool) and \
            0 < kw["K"] < 2**24 and isinstance(kw["D"], (int, np.integer)) and 0 < kw["D"]:
        kw["K"], kw["D"] = min(int(kw["K"]), 12), min(int(kw["D"]), 6)
    p = outcome(solve, DespotConfig(**kw), m)
    if p is ERROR:
        return
    b = ParticleBelief(m, num_particles=10)
    assert outcome(p.plan, b) in range(m.num_actions)


@given(st.one_of(any_ints, scalars), st.one_of(any_ints, scalars))
def test_rock_sample_sizes(n, k):
    # Only sizes small enough to build quickly are tried as valid.
    if isinstance(n, (int, np.integer)) and 2 <= n <= 32 and isinstance(k, (int, np.integer)) \
            and 1 <= k <= 16:
        n, k = min(int(n), 8), min(int(k), 6)
    m = outcome(rock_sample, n, k)
    if m is not ERROR:
        assert m.num_actions == 5 + k


@given(junk)
def test_bounds_at(state):
    r = outcome(BOUNDS.at, state)
    if r is not ERROR:
        assert r[2] in range(3)


tables = hnp.arrays(dtype=st.sampled_from([np.float64, np.int64, np.bool_, np.complex128,
                                           np.float32]),
                    shape=hnp.array_shapes(min_dims=1, max_dims=3, min_side=0, max_side=3),
                    elements=None)


@given(tables, tables, tables, tables, st.one_of(st.floats(0.1, 1), scalars),
       st.one_of(st.none(), tables, junk), st.one_of(st.none(), small_ints, scalars))
def test_tabular_pomdp(T, O, R, b0, discount, terminal, num_hidden):
    m = outcome(tabular_pomdp, T, O, R, b0, discount, terminal=terminal,
                num_hidden=num_hidden)
    if m is not ERROR:
        assert m.num_states == T.shape[0] and m.num_actions == T.shape[1]


def _normalised(shape):
    def norm(a):
        a = np.abs(a) + 1e-3
        return a / a.sum(axis=-1, keepdims=True)
    return hnp.arrays(np.float64, shape, elements=st.floats(0, 1)).map(norm)


@given(st.integers(1, 3), st.integers(1, 2), st.integers(1, 3), st.data())
def test_valid_tabular_models_step_in_range(S, A, nO, data):
    T = data.draw(_normalised((S, A, S)))
    O = data.draw(_normalised((A, S, nO)))
    b0 = data.draw(_normalised((S,)))
    R = data.draw(hnp.arrays(np.float64, (S, A), elements=st.floats(-5, 5)))
    m = tabular_pomdp(T, O, R, b0, 0.9, num_hidden=data.draw(st.sampled_from([None, 1])))
    s = data.draw(st.one_of(st.integers(0, S - 1), any_ints))
    a = data.draw(st.one_of(st.integers(0, A - 1), any_ints))
    o = data.draw(st.one_of(st.integers(0, nO - 1), any_ints))
    r = outcome(m.step, s, a, 0.5)
    if r is not ERROR:
        assert 0 <= r[0] < S and 0 <= r[1] < nO
    b = ParticleBelief(m, num_particles=5)
    outcome(b.update, a, o)
    assert all(0 <= x < S for x in b.particles)
    assert solve(DespotConfig(K=5, D=3, time_budget=None, max_trials=2), m).plan(b) in range(A)
