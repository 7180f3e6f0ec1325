"""adacorl.metrics: Munkres-matched Hamming distance and weighted KL (Eq. 4.37-4.39)."""

import itertools
import math

import numpy as np
import pytest

from adacorl import InvalidConfigError, InvalidDataError, InvalidModelError
from adacorl.amm import AgentMarkovModel, Trajectories
from adacorl.metrics import (confusion_matrix, hamming_distance, kl_rows, match_latent,
                             weighted_kl)


# ---------------------------------------------------------------- Hamming distance
def test_hamming_hand_computed_fewer_predicted_states():
    # true 0 <-> pred 1, true 1 <-> pred 0; true 2 has no partner: 1 error in 5 steps
    true = [0, 0, 1, 1, 2]
    pred = [1, 1, 0, 0, 0]
    assert hamming_distance(true, pred) == pytest.approx(0.2)
    assert match_latent(true, pred).tolist() == [1, 0, -1]


def test_hamming_hand_computed_more_predicted_states():
    true = [0, 0, 0, 1, 1, 1]
    pred = [0, 0, 1, 2, 2, 2]
    assert match_latent(true, pred).tolist() == [0, 2]
    assert hamming_distance(true, pred) == pytest.approx(1 / 6)


def test_confusion_matrix_counts():
    C = confusion_matrix([0, 0, 1, 2], [1, 1, 1, 0], n_true=3, n_pred=3)
    assert C.tolist() == [[0, 2, 0], [0, 1, 0], [1, 0, 0]]


def test_hamming_permutation_invariant():
    rng = np.random.default_rng(3)
    true = rng.integers(0, 4, 300)
    pred = np.where(rng.random(300) < 0.7, true, rng.integers(0, 4, 300))
    base = hamming_distance(true, pred)
    for perm in itertools.permutations(range(4)):
        assert hamming_distance(true, np.array(perm)[pred]) == pytest.approx(base)
    assert hamming_distance(true, np.array([2, 3, 0, 1])[true]) == 0.0


def test_hamming_matches_brute_force_oracle():
    rng = np.random.default_rng(7)
    for _ in range(20):
        k = 3
        true = rng.integers(0, k, 40)
        pred = rng.integers(0, k, 40)
        brute = min(np.mean(np.array(p)[true] != pred) for p in itertools.permutations(range(k)))
        assert hamming_distance(true, pred, n_latent=k) == pytest.approx(brute)


def test_hamming_with_given_matching():
    # the matching is reused as given (true 1 <-> pred 0), not recomputed on these labels
    assert hamming_distance([1, 0, 1], [0, 1, 1], matching=[1, 0]) == pytest.approx(1 / 3)
    assert hamming_distance([1, 0, 1], [0, 1, 0], matching=[1, 0]) == 0.0


def test_hamming_accepts_labelled_trajectories():
    d = Trajectories.from_lists([[0, 0, 0]], [[0, 0, 0]], [[0, 1, 1]])
    assert hamming_distance(d, [1, 0, 0]) == 0.0


@pytest.mark.parametrize("true, pred, name", [
    ([0, 1], [0], "pred_x"),
    ([0, -1], [0, 1], "true_x"),
    ([0, 1], [0.5, 1], "pred_x"),
    ([], [], "true_x"),
])
def test_hamming_bad_labels(true, pred, name):
    with pytest.raises(InvalidDataError, match=name):
        hamming_distance(true, pred)


def test_labels_too_large_for_a_confusion_matrix_name_the_argument():
    # Found by the fuzz profile: a label of 2^30 asked numpy for a 2^30-column matrix.
    big = 1_073_741_823
    for true, pred, name in (([0, big], [0, big], "true_x"), ([0, 1], [0, big], "pred_x")):
        for fn in (hamming_distance, match_latent, confusion_matrix):
            with pytest.raises(InvalidDataError, match=rf"{name}: labels up to {big}"):
                fn(true, pred)
    # Sparse labels of a truncated nonparametric model are fine.
    assert hamming_distance([0, 49, 49], [3, 7, 7]) == 0.0


def test_hamming_bad_n_latent_and_matching():
    with pytest.raises(InvalidDataError, match="n_latent"):
        hamming_distance([0, 3], [0, 1], n_latent=2)
    with pytest.raises(InvalidConfigError, match="matching"):
        hamming_distance([0, 1], [0, 1], matching=[0, 0])
    with pytest.raises(InvalidConfigError, match="matching"):
        hamming_distance([0, 1], [0, 1], matching=[0])


# ---------------------------------------------------------------- KL
def test_kl_rows_hand_computed_and_zeros():
    assert kl_rows([0.5, 0.5], [0.25, 0.75]) == pytest.approx(0.5 * math.log(2) + 0.5 * math.log(2 / 3))
    assert kl_rows([1.0, 0.0], [0.5, 0.5]) == pytest.approx(math.log(2))  # p = 0 adds 0
    assert kl_rows([0.0, 1.0], [0.0, 1.0]) == 0.0
    assert kl_rows([0.5, 0.5], [1.0, 0.0]) == math.inf  # q = 0 where p > 0


def _tiny_models():
    """K=2, S=1, A=2; the learned model differs in pi[0], T_x[0, 0, 1], T_x[1] and b_x."""
    T_s = np.ones((1, 2, 1))
    pi_t = np.array([[[0.5, 0.5]], [[0.9, 0.1]]])
    pi_l = np.array([[[0.25, 0.75]], [[0.9, 0.1]]])
    T_t = np.array([[[[0.5, 0.5], [1.0, 0.0]]], [[[0.0, 1.0], [0.0, 1.0]]]])
    T_l = np.array([[[[0.5, 0.5], [0.8, 0.2]]], [[[0.1, 0.9], [0.1, 0.9]]]])
    true = AgentMarkovModel(np.array([1.0, 0.0]), T_t, T_s, pi_t)
    learned = AgentMarkovModel(np.array([0.8, 0.2]), T_l, T_s, pi_l)
    data = Trajectories.from_lists([[0, 0, 0, 0]], [[0, 1, 0, 0]], [[0, 0, 0, 1]])
    return true, learned, data


def test_weighted_kl_hand_computed():
    true, learned, data = _tiny_models()
    got = weighted_kl(true, learned, data)
    # eta_xs: x=0 on 3 steps, x=1 on 1 -> pi: 3/4 KL([.5,.5] || [.25,.75])
    assert got["pi"] == pytest.approx(0.75 * (0.5 * math.log(2) + 0.5 * math.log(2 / 3)))
    # eta_xsa over steps with a successor: (0,a0) twice, (0,a1) once; the x=1 row (last step)
    # carries no weight -> T_x: 1/3 KL([1, 0] || [.8, .2])
    assert got["T_x"] == pytest.approx(math.log(1 / 0.8) / 3)
    assert got["b_x"] == pytest.approx(math.log(1 / 0.8))
    assert weighted_kl(true, true, data) == {"T_x": 0.0, "pi": 0.0, "b_x": 0.0}


def _relabel(m: AgentMarkovModel, perm) -> AgentMarkovModel:
    """The same model with latent state k renamed perm[k]."""
    inv = np.argsort(perm)
    return AgentMarkovModel(m.b_x[inv], m.T_x[inv][..., inv], m.T_s, m.pi[inv])


def test_weighted_kl_invariant_under_relabelling():
    true, learned, data = _tiny_models()
    base = weighted_kl(true, learned, data)
    swapped = _relabel(learned, [1, 0])
    assert weighted_kl(true, swapped, data, matching=[1, 0]) == pytest.approx(base)
    assert weighted_kl(true, swapped, data, matching=[0, 1]) != pytest.approx(base)


def test_weighted_kl_broadcast_T_x_and_unmatched_state():
    true, learned, data = _tiny_models()
    # a learned model with 3 states whose state 2 is unused: matching [0, 1] scores like before
    # except the T_x rows lose the mass sent to state 2
    K = 3
    T_l = np.full((K, 1, 1, K), 1.0 / K)  # tied over (s, a): shape (K, 1, 1, K)
    pi_l = np.concatenate([learned.pi, learned.pi[:1]])
    big = AgentMarkovModel(np.array([0.8, 0.2, 0.0]), T_l, true.T_s, pi_l)
    got = weighted_kl(true, big, data, matching=[0, 1])
    exp_T = (2 * (0.5 * math.log(1.5) * 2) + 1 * math.log(3)) / 3
    assert got["T_x"] == pytest.approx(exp_T)
    # true state 1 unmatched: b_x has p = 0 there (fine), but pi's x=1 row has weight -> inf
    got = weighted_kl(true, big, data, matching=[0, -1])
    assert got["b_x"] == pytest.approx(math.log(1 / 0.8))
    assert got["pi"] == math.inf


def test_weighted_kl_bad_inputs():
    true, learned, data = _tiny_models()
    with pytest.raises(InvalidModelError, match="true_model"):
        weighted_kl("model", learned, data)
    with pytest.raises(InvalidModelError, match="learned_model"):
        weighted_kl(true, None, data)
    with pytest.raises(InvalidDataError, match="data"):
        weighted_kl(true, learned, data.without_labels())
    with pytest.raises(InvalidDataError, match="data"):
        weighted_kl(true, learned, data.keep_labels([]))
    with pytest.raises(InvalidConfigError, match="matching"):
        weighted_kl(true, learned, data, matching=[0, 0])
    with pytest.raises(InvalidConfigError, match="matching"):
        weighted_kl(true, learned, data, matching=[0, 5])
    other = AgentMarkovModel(np.array([1.0]), np.ones((1, 1, 1, 1)), np.ones((2, 1, 2)) / 2,
                             np.ones((1, 2, 1)))
    with pytest.raises(InvalidModelError, match="learned_model"):
        weighted_kl(true, other, data)
