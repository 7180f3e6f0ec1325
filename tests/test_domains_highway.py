import numpy as np
import pytest

from adacorl import InvalidConfigError
from adacorl.amm import AMMLearner
from adacorl.domains.highway import (
    KEEP, N_DISTANCES, N_POSITIONS, NOMINAL, PURSUIT, STEER_LEFT, STEER_RIGHT, Highway,
)
from adacorl.metrics import hamming_distance

HW = Highway()


def test_exactly_200_states_and_the_coding_round_trips():
    assert (HW.n_states, HW.n_actions, HW.n_latent) == (200, 3, 2)
    assert N_POSITIONS * N_DISTANCES**2 * 2 == 200
    s = np.arange(200)
    assert np.array_equal(HW.encode(*HW.decode(s)), s)
    assert tuple(int(v) for v in HW.decode(HW.encode(3, 2, 4, 1))) == (3, 2, 4, 1)
    p, d1, d2, k = HW.decode(s)
    assert set(zip(p.tolist(), d1.tolist(), d2.tolist(), k.tolist())) == {
        (a, b, c, e) for a in range(4) for b in range(5) for c in range(5) for e in range(2)}


def test_true_model_rows_sum_to_one_and_T_s_is_a_read_only_property():
    m = HW.true_model()  # AgentMarkovModel validates every row on construction
    assert (m.n_latent, m.n_states, m.n_actions) == (2, 200, 3)
    assert HW.T_s.shape == (200, 3, 200) and not HW.T_s.flags.writeable
    for arr in (m.T_s, m.pi, m.T_x, m.b_x, m.b_s):
        assert np.all(arr >= 0)
        np.testing.assert_allclose(arr.sum(axis=-1), 1.0, atol=1e-12)


def test_police_motion_is_deterministic_and_the_cars_close_in():
    T = HW.T_s.reshape(200, 3, 4, 50).sum(axis=3)  # P(p' | s, a)
    for p in range(4):
        s = HW.encode(p, 3, 2, 0)
        for a, p2 in ((STEER_LEFT, max(p - 1, 0)), (KEEP, p), (STEER_RIGHT, min(p + 1, 3))):
            assert T[s, a, p2] == pytest.approx(1.0)
    # cars ahead close in by one with p_close, independently; the keep-pace bit follows
    s = HW.encode(1, 3, 2, 0)
    row = HW.T_s[s, KEEP]
    q = HW.p_close
    assert row[HW.encode(1, 2, 1, 1)] == pytest.approx(q * q)  # both closed in: same pace
    assert row[HW.encode(1, 3, 2, 1)] == pytest.approx((1 - q) ** 2)  # both kept pace
    assert row[HW.encode(1, 2, 2, 0)] == pytest.approx(q * (1 - q))
    # a car level with the police is passed; the next comes into sight at 3 or 4
    row = HW.T_s[HW.encode(2, 0, 4, 1), KEEP]
    assert sum(row[HW.encode(2, d, e, 0)] for d in (3, 4) for e in (3, 4)) == pytest.approx(1.0)


def test_mode_enters_pursuit_on_a_race_and_leaves_on_a_catch():
    T_x = HW.T_x()
    race = HW.encode(1, 3, 3, 1)  # abreast and keeping pace
    for calm in (HW.encode(1, 3, 3, 0), HW.encode(1, 3, 2, 1), HW.encode(1, 0, 0, 1)):
        assert not HW.racing()[calm] and T_x[NOMINAL, calm, KEEP, PURSUIT] == 0.0
    assert HW.racing()[race]
    assert T_x[NOMINAL, race, :, PURSUIT] == pytest.approx([HW.p_pursue] * 3)
    assert T_x[PURSUIT, race, KEEP, PURSUIT] == 1.0  # a race does not end a pursuit
    caught = HW.encode(2, 4, 0, 0)  # the car of lane 2 is level with the police
    assert T_x[PURSUIT, caught, KEEP, NOMINAL] == pytest.approx(HW.p_catch)
    assert T_x[PURSUIT, caught, STEER_LEFT, NOMINAL] == 0.0  # leaves lane 2: no catch
    assert T_x[PURSUIT, HW.encode(1, 4, 0, 0), STEER_RIGHT, NOMINAL] == pytest.approx(HW.p_catch)
    assert T_x[NOMINAL, caught, KEEP, NOMINAL] == 1.0
    mask = HW.no_switch_mask()
    assert not mask[race].any() and not mask[caught, KEEP] and mask[caught, STEER_LEFT]
    assert mask.mean() > 0.8


def test_policies_follow_their_mode():
    pi = HW.policy()
    best = pi.argmax(axis=2)
    assert np.allclose(pi.max(axis=2), HW.p_act)
    s = HW.encode(2, 3, 4, 0)  # lane 2; the nearer car is in lane 1
    assert best[NOMINAL, s] == KEEP and best[PURSUIT, s] == STEER_LEFT
    s = HW.encode(1, 1, 4, 0)  # lane 1, its car close, lane 2 clear: overtake or chase
    assert best[NOMINAL, s] == STEER_RIGHT and best[PURSUIT, s] == KEEP
    s = HW.encode(1, 1, 0, 0)  # both lanes busy: nominal takes the shoulder
    assert best[NOMINAL, s] == STEER_LEFT
    assert best[NOMINAL, HW.encode(0, 4, 4, 0)] == STEER_RIGHT  # back from the shoulder
    assert best[NOMINAL, HW.encode(0, 1, 4, 0)] == KEEP  # ... once the lane is clear


def test_generator_is_deterministic_per_seed_and_every_transition_is_possible():
    a, b, c = HW.generate(6, seed=7), HW.generate(6, seed=7), HW.generate(6, seed=8)
    assert np.array_equal(a.s, b.s) and np.array_equal(a.a, b.a) and np.array_equal(a.x, b.x)
    assert not np.array_equal(a.s, c.s)
    assert a.n_traces == 6 and np.all(a.lengths == 40)
    m = HW.true_model()
    T_x = m.T_x_full()
    big = HW.generate(60, seed=1)
    for tr in big:
        assert m.b_s[tr.s[0]] > 0
        assert np.all(m.T_s[tr.s[:-1], tr.a[:-1], tr.s[1:]] > 0)
        assert np.all(m.pi[tr.x, tr.s, tr.a] > 0)
        assert np.all(T_x[tr.x[:-1], tr.s[:-1], tr.a[:-1], tr.x[1:]] > 0)
    frac = float(np.mean(big.x == PURSUIT))
    assert 0.15 < frac < 0.45  # both modes occur, and each lasts
    switches = np.count_nonzero(np.diff(big.x.reshape(60, 40), axis=1)) / 60
    assert 1.5 < switches < 6


def test_the_mode_is_identifiable_from_the_traces():
    """The mode carries evidence: decoded by the true model, and by a model learned from
    five labelled traces, the unlabelled test traces' modes are far better than chance
    (a collapsed model scores the pursuit fraction, about 0.27)."""
    train, test = HW.generate(5, seed=3), HW.generate(5, seed=4)
    sup = AMMLearner(n_latent=2, random_state=0).fit(train, HW.T_s)
    truth = AMMLearner(n_latent=2, random_state=0).fit(HW.generate(400, seed=5), HW.T_s)
    for learner, bound in ((truth, 0.1), (sup, 0.2)):
        pred = learner.predict(test.without_labels())
        assert np.bincount(pred, minlength=2).min() > 0.1 * pred.size
        assert hamming_distance(test.x, pred) < bound


def test_bad_highway_options_name_the_argument():
    for name, value in (("p_catch", 0.0), ("p_close", 1.0), ("p_act", -1)):
        with pytest.raises(InvalidConfigError, match=name):
            Highway(**{name: value})
    with pytest.raises(InvalidConfigError, match="trace_length"):
        Highway(trace_length=1)
    with pytest.raises(InvalidConfigError, match="n_traces"):
        HW.generate(0)
    with pytest.raises(InvalidConfigError, match="length"):
        HW.generate(2, length=1)
