"""planning.bounds on robot POMDPs (the structured solver of thesis Sec. 5.5.1): equal to
value iteration on the enumerated POMDP, an upper bound of V* at every iterate, and, on the
small kitchen, consistent with dense value iteration and Monte Carlo policy evaluation."""

import itertools

import numpy as np
import pytest
import scipy.sparse as sp

from adacorl.domains.kitchen import SharedWorkspace
from adacorl.errors import InvalidModelError
from adacorl.planning import bounds, tabular_pomdp, value_iteration
from adacorl.robot import compile
from adacorl.task import TaskBuilder
from test_robot_compile import (AR, GAMMA, K, SE, SH, SR, dense_pomdp, g_table, terminal,
                                tiny_amm, tiny_builder, tiny_task)

S_TASK = SH * SR * SE


def numpy_vi(T, R, gamma, tol=1e-13):
    """Plain Jacobi value iteration on dense arrays: (V*, Q*)."""
    V = np.zeros(T.shape[0])
    while True:
        Q = R + gamma * T @ V
        V2 = Q.max(axis=1)
        if np.abs(V2 - V).max() < tol:
            return V2, R + gamma * T @ V2
        V = V2


def tabular_of(T, R, amm):
    """The enumerated POMDP as a tabular model (observation: the next task state)."""
    S = T.shape[0]
    O = np.zeros((AR, S, S_TASK))
    O[:, np.arange(S), np.arange(S) // K] = 1.0
    term = np.array([terminal((s // K) // (SH * SR)) for s in range(S)])
    b0 = np.zeros(S)
    for h, x in itertools.product(range(SH), range(K)):  # human uniform, home, empty
        b0[(h + SH * (0 + SR * 0)) * K + x] = amm.b_x[x] / SH
    return tabular_pomdp(T, O, R, b0, GAMMA, terminal=term, num_hidden=K)


def reachable_progress(task):
    """Progress states reachable from the initial progress, from the environment factor's
    table."""
    env = task.environment
    seen = task.initial[2] > 0
    stack = list(np.flatnonzero(seen))
    while stack:
        e = stack.pop()
        if task.terminal[e]:
            continue
        for e2 in np.unique(env.next[0, e][env.prob[0, e] > 0]):
            if not seen[e2]:
                seen[e2] = True
                stack.append(int(e2))
    return seen


@pytest.fixture(scope="module")
def tiny():
    amm = tiny_amm()
    model = compile(tiny_task(), amm)
    T, R = dense_pomdp(amm)
    V, Q = numpy_vi(T, R, GAMMA)
    return model, amm, T, R, V, Q


# ---------------------------------------------------------------------------- tiny task
def test_values_equal_value_iteration_on_the_enumerated_pomdp(tiny):
    model, amm, T, R, V, Q = tiny
    b = bounds(model, tolerance=1e-10, verbose=0)
    assert b.one_sided and b.values.shape == (model.num_states,)
    ref = value_iteration(tabular_of(T, R, amm), tolerance=1e-12)
    np.testing.assert_allclose(ref.values, V, atol=1e-9)  # the two oracles agree
    np.testing.assert_allclose(b.values, ref.values, atol=1e-8)
    assert np.all(b.values >= V - 1e-12)
    assert b.error_bound < 1e-7 and b.residual < 1e-9
    np.testing.assert_array_equal(b.upper_bound, b.values)  # one-sided: values bound V*
    # The greedy policy is optimal (ties aside): Q*(s, policy(s)) = V*(s).
    pol = b.policy
    assert pol.shape == (model.num_states,) and pol.min() >= 0 and pol.max() < AR
    np.testing.assert_allclose(Q[np.arange(len(V)), pol], V, atol=1e-8)


def test_terminal_states_have_value_zero(tiny):
    model = tiny[0]
    v = bounds(model, tolerance=1e-6, verbose=0).values
    term = np.array([model.is_terminal(s) for s in range(model.num_states)])
    assert term.any() and np.all(v[term] == 0.0)


@pytest.mark.parametrize("iterations", [1, 2, 3])
def test_a_loose_solve_is_still_an_upper_bound(tiny, iterations):
    model, _, _, _, V, _ = tiny
    b = bounds(model, tolerance=10, max_iterations=iterations, verbose=0)
    assert np.all(b.values >= V - 1e-9)
    assert (b.values - V).max() > 1e-3  # really loose: the check is not vacuous
    # and values - error_bound bounds V* from below (reachable progress everywhere here)
    assert np.all(b.values - b.error_bound <= V + 1e-9)


def test_iterates_decrease_monotonically_towards_v_star(tiny):
    model, _, _, _, V, _ = tiny
    prev = None
    for its in (1, 2, 3, 5, 8, 13, 40, 200):
        v = bounds(model, tolerance=1e-12, max_iterations=its, verbose=0).values
        assert np.all(v >= V - 1e-9), its
        if prev is not None:
            assert np.all(v <= prev + 1e-12), its
        prev = v
    np.testing.assert_allclose(prev, V, atol=1e-8)


def test_solve_is_deterministic(tiny):
    model = tiny[0]
    a = bounds(model, tolerance=1e-4, verbose=0)
    b = bounds(model, tolerance=1e-4, verbose=0)
    np.testing.assert_array_equal(a.values, b.values)
    np.testing.assert_array_equal(a.policy, b.policy)


def test_values_with_an_action_dependent_g():
    """g(s_E, s_H, a_R) makes the human's chain depend on the robot's action."""
    amm2 = tiny_amm(11, n_states=2)
    g = g_table()
    model = compile(tiny_task(), amm2, g=g)
    T, R = dense_pomdp(amm2, g)
    V, _ = numpy_vi(T, R, GAMMA)
    b = bounds(model, tolerance=1e-10, verbose=0)
    np.testing.assert_allclose(b.values, V, atol=1e-8)
    assert np.all(bounds(model, tolerance=10, max_iterations=1, verbose=0).values >= V - 1e-9)


@pytest.mark.parametrize("tolerance", [1e-10, 10.0])
def test_progress_with_a_cycle_is_solved_as_one_level(tolerance):
    """Spilling sends progress back (empty <-> half is one level, swept together)."""
    amm = tiny_amm()
    model = compile(tiny_task(spill=True), amm)
    T, R = dense_pomdp(amm, spill=True)
    V, _ = numpy_vi(T, R, GAMMA)
    b = bounds(model, tolerance=tolerance, verbose=0)
    assert np.all(b.values >= V - 1e-9)
    assert np.all(b.values - b.error_bound <= V + 1e-9)
    if tolerance < 1:
        np.testing.assert_allclose(b.values, V, atol=1e-8)


def test_unreachable_progress_keeps_an_upper_bound():
    """A progress state the initial progress cannot reach is not swept: it keeps the relaxed
    bound, which must still be >= V* (V* from the explicit rows, which the compile tests
    check against brute force)."""
    spec = tiny_builder().spec
    spec["environment"]["states"] = ["empty", "half", "full", "spilled"]  # spilled: no way in
    task = TaskBuilder.from_spec(spec).build()
    model = compile(task, tiny_amm())
    S = model.num_states
    T = np.zeros((S, AR, S))
    R = np.zeros((S, AR))
    for s, a in itertools.product(range(S), range(AR)):
        nxt, p = model.transitions(s, a)
        T[s, a, nxt] = p
        R[s, a] = model.reward(s, a)
    V, _ = numpy_vi(T, R, GAMMA)
    b = bounds(model, tolerance=1e-10, verbose=0)
    e = (np.arange(S) // K) // (SH * SR)
    assert np.all(b.values >= V - 1e-9)
    np.testing.assert_allclose(b.values[e != 3], V[e != 3], atol=1e-8)
    assert (b.values[e == 3] - V[e == 3]).max() > 1.0  # relaxed there, not solved


def test_positive_rewards_without_discount_are_rejected():
    spec = tiny_builder().spec
    spec["discount"] = 1.0
    model = compile(TaskBuilder.from_spec(spec).build(), tiny_amm())
    with pytest.raises(InvalidModelError, match="discount"):
        bounds(model, verbose=0)


def test_bad_options_name_the_option(tiny):
    with pytest.raises(ValueError, match="tolerance"):
        bounds(tiny[0], tolerance=0.0, verbose=0)
    with pytest.raises(ValueError, match="max_iterations"):
        bounds(tiny[0], max_iterations=0, verbose=0)


def test_progress_bar_path_gives_the_same_values(tiny):
    model = tiny[0]
    a = bounds(model, tolerance=1e-6, verbose=1)
    b = bounds(model, tolerance=1e-6, verbose=0)
    np.testing.assert_array_equal(a.values, b.values)


# ---------------------------------------------------------------------------- small kitchen
@pytest.fixture(scope="module")
def kitchen():
    k = SharedWorkspace.small(n_cups=1)
    model = compile(k.task, k.hand_crafted())
    return k, model


@pytest.fixture(scope="module")
def kitchen_v_star(kitchen):
    """V* of the kitchen's MDP by dense (sparse-matrix) Jacobi value iteration over the
    explicit rows."""
    _, m = kitchen
    S, A = m.num_states, m.num_actions
    rows, cols, vals = [], [], []
    R = np.zeros(S * A)
    for s in range(S):
        for a in range(A):
            nxt, p = m.transitions(s, a)
            rows.append(np.full(len(nxt), s * A + a))
            cols.append(nxt.astype(np.int64))
            vals.append(p)
            R[s * A + a] = m.reward(s, a)
    T = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(S * A, S))
    V = np.zeros(S)
    for _ in range(5000):
        V2 = (R + m.discount * (T @ V)).reshape(S, A).max(axis=1)
        if np.abs(V2 - V).max() < 1e-11:
            break
        V = V2
    return V2


@pytest.fixture(scope="module")
def kitchen_bounds(kitchen):
    _, m = kitchen
    return bounds(m, tolerance=1e-2, verbose=0), bounds(m, tolerance=1e-6, verbose=0)


def test_kitchen_looser_tolerance_gives_higher_values(kitchen_bounds):
    loose, tight = kitchen_bounds
    assert loose.one_sided and tight.one_sided
    assert np.all(loose.values >= tight.values)
    assert (loose.values - tight.values).max() > 1e-4
    assert tight.error_bound < loose.error_bound


def test_kitchen_values_bound_v_star_and_are_tight_where_progress_is_reachable(
        kitchen, kitchen_bounds, kitchen_v_star):
    k, m = kitchen
    loose, tight = kitchen_bounds
    V = kitchen_v_star
    assert np.all(tight.values >= V - 1e-9)
    assert np.all(loose.values >= V - 1e-9)
    reach = reachable_progress(k.task)
    assert not reach.all()  # the small kitchen has one: no cup filled and the pitcher empty
    e = (np.arange(m.num_states) // m.num_latent) // (k.task.sizes[0] * k.task.sizes[1])
    on = reach[e]
    assert (on & ~k.task.terminal[e]).sum() == m.num_states // 4
    assert np.all(tight.values[on] - tight.error_bound <= V[on] + 1e-9)
    assert np.all(loose.values[on] - loose.error_bound <= V[on] + 1e-9)


def test_kitchen_bounds_agree_with_monte_carlo_of_their_greedy_policy(kitchen, kitchen_bounds):
    """From initial states: the greedy policy of the tight solution is near-optimal, so its
    Monte Carlo return (the determinised step, as R-DESPOT simulates) must match the tight
    values within noise, and lie below the loose values."""
    k, m = kitchen
    loose, tight = kitchen_bounds
    pol, gamma = tight.policy, m.discount
    rng = np.random.default_rng(2024)
    r0 = int(np.argmax(k.task.initial[1]))
    e0 = int(np.argmax(k.task.initial[2]))
    n, horizon = 1500, 200  # gamma^200 * |r| / (1 - gamma) < 0.03
    # x = 0 (fetch) is b_x's start; a cook at the first cup's station pauses the pour.
    for h, x in ((0, 0), (5, 0), (10, 0), (0, 1), (1, 2)):
        s0 = m.state(h, r0, e0, x)
        ret = np.empty(n)
        for i in range(n):
            s, G, d = s0, 0.0, 1.0
            for _ in range(horizon):
                s, _, r, term = m.step(s, int(pol[s]), float(rng.random()))
                G += d * r
                d *= gamma
                if term:
                    break
            ret[i] = G
        se = ret.std() / np.sqrt(n)
        assert ret.mean() <= tight.values[s0] + 5 * se + 0.05
        assert ret.mean() >= tight.values[s0] - 5 * se - 0.05 - 2 * tight.error_bound / (
            1 - gamma)
        assert ret.mean() <= loose.values[s0] + 5 * se + 0.05
