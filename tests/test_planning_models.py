"""Models: validation of tabular inputs, step semantics, beliefs."""

import numpy as np
import pytest

from adacorl.errors import InvalidModelError
from adacorl.planning import ExactBelief, ParticleBelief, rock_sample, tabular_pomdp, tag, tiger


def tiny(T=None, O=None):
    T = np.array([[[0.9, 0.1]], [[0.0, 1.0]]]) if T is None else T
    O = np.array([[[0.8, 0.2], [0.3, 0.7]]]) if O is None else O
    return T, O, np.array([[0.0], [1.0]]), np.array([0.5, 0.5])


def test_empty_action_set_is_rejected():
    T = np.zeros((2, 0, 2))
    with pytest.raises(InvalidModelError, match="num_actions"):
        tabular_pomdp(T, np.zeros((0, 2, 1)), np.zeros((2, 0)), [0.5, 0.5], 0.9)


def test_unnormalised_transition_row_is_rejected():
    T, O, R, b0 = tiny()
    T = T.copy()
    T[0, 0, 0] = 0.8
    with pytest.raises(InvalidModelError, match=r"T: row \(0, 0\) sums to 0.9"):
        tabular_pomdp(T, O, R, b0, 0.9)


def test_negative_observation_is_rejected():
    T, O, R, b0 = tiny()
    O = O.copy()
    O[0, 0] = [1.2, -0.2]
    with pytest.raises(InvalidModelError, match="O: entry"):
        tabular_pomdp(T, O, R, b0, 0.9)


def test_bad_discount_is_rejected():
    T, O, R, b0 = tiny()
    with pytest.raises(InvalidModelError, match="discount"):
        tabular_pomdp(T, O, R, b0, 1.5)


def test_tabular_step_frequencies_match_tables():
    model = tabular_pomdp(*tiny(), 0.9)
    u = (np.arange(20000) + 0.5) / 20000
    out = np.array([model.step(0, 0, float(x))[:2] for x in u])
    # Pr(s2 = 0) = 0.9; Pr(o = 0 | s2 = 0) = 0.8, Pr(o = 0 | s2 = 1) = 0.3.
    assert abs(np.mean(out[:, 0] == 0) - 0.9) < 1e-3
    assert abs(np.mean(out[:, 1] == 0) - (0.9 * 0.8 + 0.1 * 0.3)) < 1e-3


def test_exact_belief_matches_brute_force_bayes():
    # Observed factor has one value, hidden factor = state: exact belief = forward filter.
    T, O, R, b0 = tiny()
    model = tabular_pomdp(T, O, R, b0, 0.9, num_hidden=2)
    b = ExactBelief(model)
    want = b0.copy()
    for obs in [0, 1, 1, 0]:
        b.update(0, obs)
        want = (want @ T[:, 0, :]) * O[0, :, obs]
        want /= want.sum()
        np.testing.assert_allclose(b.probs, want, atol=1e-12)


def test_particle_belief_tracks_tiger_and_never_empties():
    m = tiger()
    b = ParticleBelief(m, num_particles=2000, seed=3)
    for _ in range(3):
        assert b.update(0, 1) == "none"
    assert np.mean(b.particles == 1) > 0.95
    # Observation 2 cannot follow listening: the belief keeps its particles and says so.
    assert b.update(0, 2) == "unweighted"
    assert b.particles.shape == (2000,)


def test_tag_particle_belief_repairs_an_impossible_sighting():
    m = tag()
    b = ParticleBelief(m, particles=[0 * 30 + 20] * 10, seed=0)  # robot 0, opponent at 20
    # The robot (cell 0) stays put by moving south into the wall and sees the opponent.
    assert b.update(1, 0 * 2 + 1) == "proposal"
    assert set(b.particles.tolist()) == {0 * 30 + 0}


def test_rock_sample_sizes_and_actions():
    m = rock_sample(7, 8)
    assert m.num_actions == 13 and m.num_states == 49 * 256 + 1
    with pytest.raises(InvalidModelError, match="k"):
        rock_sample(7, 0)


def _random_tabular(rng, S=6, A=3, O=4):
    T = rng.dirichlet(np.full(S, 0.3), size=(S, A))
    T[T < 0.05] = 0.0
    T /= T.sum(-1, keepdims=True)
    Ob = rng.dirichlet(np.full(O, 0.5), size=(A, S))
    return T, Ob, rng.normal(size=(S, A)), rng.dirichlet(np.ones(S))


def test_sparse_tables_give_the_same_model_as_dense():
    import scipy.sparse as sp

    from adacorl.planning import value_iteration

    rng = np.random.default_rng(3)
    T, O, R, b0 = _random_tabular(rng)
    S, A, _ = T.shape
    dense = tabular_pomdp(T, O, R, b0, 0.9)
    both = tabular_pomdp(sp.csr_array(T.reshape(S * A, S)), sp.coo_array(O.reshape(A * S, -1)),
                         R, b0, 0.9)
    t_only = tabular_pomdp(sp.csr_array(T.reshape(S * A, S)), O, R, b0, 0.9)
    for model in (both, t_only):
        assert model.num_states == S and model.num_actions == A
        for s in range(S):
            for a in range(A):
                for u in np.linspace(0, 0.999, 37):
                    assert model.step(s, a, float(u)) == dense.step(s, a, float(u))
        np.testing.assert_allclose(value_iteration(model).values, value_iteration(dense).values,
                                   rtol=0, atol=1e-12)


def test_sparse_model_too_big_for_dense_tables():
    # A corridor of 200,000 cells (dense T would take 640 GB): left / right move with
    # probability 0.9, reward at the right end, which is terminal.
    import scipy.sparse as sp

    from adacorl.planning import value_iteration

    S = 200_000
    s = np.arange(S)
    rows, cols, vals = [], [], []
    for a, step in enumerate((-1, 1)):
        to = np.clip(s + step, 0, S - 1)
        rows += [s * 2 + a, s * 2 + a]
        cols += [to, s]
        vals += [np.full(S, 0.9), np.full(S, 0.1)]
    T = sp.csr_array((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                     shape=(2 * S, S))  # duplicates (clipped ends) are summed
    O = sp.csr_array((np.ones(2 * S), (np.arange(2 * S), np.zeros(2 * S, int))), shape=(2 * S, 1))
    R = np.zeros((S, 2))
    R[S - 2, 1] = 1.0
    terminal = np.zeros(S, bool)
    terminal[S - 1] = True
    b0 = np.zeros(S)
    b0[S - 10] = 1.0
    model = tabular_pomdp(T, O, R, b0, 0.95, terminal=terminal)
    sol = value_iteration(model, tolerance=1e-10)
    assert sol.policy[S - 10] == 1  # head right
    # Next to the end: reward 1 now, and staying (0.1) repeats it: V = 1 / (1 - 0.095).
    assert abs(sol.values[S - 2] - 1 / (1 - 0.95 * 0.1)) < 1e-8
    assert np.all(np.diff(sol.values[S - 10:S - 1]) > 0)


@pytest.mark.parametrize("change, match", [
    (lambda T, O: (T * 0.9, O), r"T: row 0 sums to 0\.9"),
    (lambda T, O: (T, -O), r"O: row 0, column 0 is -"),
    (lambda T, O: (T[:-1], O), r"T: expected sparse shape \(18, 6\)"),
])
def test_bad_sparse_tables_are_rejected(change, match):
    import scipy.sparse as sp

    T, O, R, b0 = _random_tabular(np.random.default_rng(0))
    S, A, _ = T.shape
    Ts, Os = change(sp.csr_array(T.reshape(S * A, S)), sp.csr_array(O.reshape(A * S, -1)))
    with pytest.raises(InvalidModelError, match=match):
        tabular_pomdp(Ts, Os, R, b0, 0.9)
