"""adacorl.domains.sandwich: the single-agent kitchen of thesis Sec. 4.9.3."""

import numpy as np
import pytest

from adacorl import InvalidConfigError
from adacorl.domains.sandwich import (COOK_KETCHUP, COOK_MUSTARD, FETCH, INTERACT, WRAP_RED,
                                      WRAP_YELLOW, SandwichTask, generate, sandwich_amm)

TASK = SandwichTask()
DATA = TASK.generate(16, seed=0)


def _segments(x):
    """Run-length encoding of one trace's intents: list of (intent, start, end)."""
    cuts = np.flatnonzero(np.diff(x)) + 1
    starts = np.concatenate([[0], cuts])
    ends = np.concatenate([cuts, [len(x)]])
    return [(int(x[a]), int(a), int(b)) for a, b in zip(starts, ends)]


def test_T_s_rows_sum_to_one_and_deterministic():
    T = TASK.T_s
    assert T.shape == (28, 5, 28)
    np.testing.assert_allclose(T.sum(axis=2), 1.0)
    assert set(np.unique(T)) == {0.0, 1.0}
    corner = TASK.cell(0, 0)
    assert T[corner, 0, corner] == 1.0  # up into the wall stays put
    assert T[corner, 3, TASK.cell(0, 1)] == 1.0  # right moves one column


def test_true_model_rows_sum_to_one_and_encode_recipe():
    m = sandwich_amm()
    np.testing.assert_allclose(m.T_x.sum(axis=3), 1.0)
    np.testing.assert_allclose(m.pi.sum(axis=2), 1.0)
    assert m.T_x.shape == (5, 28, 1, 5) and m.b_x[FETCH] == 1.0
    st = TASK.station_states
    lo, hi = TASK.durations[COOK_KETCHUP]
    row = m.T_x[COOK_KETCHUP, st[COOK_KETCHUP], 0]
    assert row[COOK_KETCHUP] == pytest.approx(1 - 2 / (lo + hi))  # geometric, interval's mean
    assert row[WRAP_RED] == pytest.approx(2 / (lo + hi)) and row[WRAP_YELLOW] == 0.0
    assert m.T_x[COOK_MUSTARD, st[COOK_MUSTARD], 0, WRAP_YELLOW] > 0
    away = TASK.cell(2, 1)
    assert np.all(m.T_x[:, away, 0, :] == np.eye(5))  # intent changes only at its station


def test_policy_is_bounded_rational_towards_the_station():
    pi = TASK.pi
    for x, s in enumerate(TASK.station_states):
        assert np.argmax(pi[x, s]) == INTERACT
        assert 0.5 < pi[x, s, INTERACT] < 1.0  # rational but not deterministic
    # far from the ketchup station the moves that get closer (up, left) are the likeliest
    p = pi[COOK_KETCHUP, TASK.cell(3, 6)]
    assert p[0] + p[2] > 0.6 and p[1] < p[0]


def test_traces_about_200_steps_with_labels():
    assert DATA.n_traces == 16 and DATA.x is not None and np.all(DATA.x >= 0)
    assert 170 <= DATA.lengths.mean() <= 240
    assert DATA.lengths.min() > 100


def test_intents_follow_the_recipe_and_durations():
    st = TASK.station_states
    for tr in DATA:
        segs = _segments(tr.x)
        kinds = [k for k, _, _ in segs]
        assert len(kinds) == 3 * TASK.n_sandwiches
        for i in range(TASK.n_sandwiches):
            fetch, cook, wrap = kinds[3 * i:3 * i + 3]
            assert fetch == FETCH and cook in (COOK_KETCHUP, COOK_MUSTARD)
            assert wrap == (WRAP_RED if cook == COOK_KETCHUP else WRAP_YELLOW)  # ketchup -> red
        for k, a, b in segs:  # non-Markovian: each activity lasts within its interval
            lo, hi = TASK.durations[k]
            assert lo <= int(np.sum(tr.s[a:b] == st[k])) <= hi
        # known-state dynamics respected
        assert np.all(TASK.successor[tr.s[:-1], tr.a[:-1]] == tr.s[1:])


def test_generator_deterministic_per_seed():
    again = generate(16, seed=0)
    assert np.array_equal(again.s, DATA.s) and np.array_equal(again.a, DATA.a)
    assert np.array_equal(again.x, DATA.x) and np.array_equal(again.offsets, DATA.offsets)
    other = generate(16, seed=1)
    assert not (other.n_steps == DATA.n_steps and np.array_equal(other.s, DATA.s))


def test_both_sauces_occur():
    cooks = set(np.unique(DATA.x)) & {COOK_KETCHUP, COOK_MUSTARD}
    assert cooks == {COOK_KETCHUP, COOK_MUSTARD}


@pytest.mark.parametrize("kwargs, name", [
    ({"durations": ((6, 12), (10, 6), (10, 16), (6, 12), (6, 12))}, "durations"),
    ({"durations": ((6, 12),)}, "durations"),
    ({"stations": ((3, 3), (0, 0), (0, 2), (0, 4), (0, 9))}, "stations"),
    ({"stations": ((3, 3), (0, 0), (0, 0), (0, 4), (0, 6))}, "stations"),
    ({"discount": 1.0}, "discount"),
    ({"p_ketchup": 1.5}, "p_ketchup"),
    ({"rationality": 0}, "rationality"),
    ({"n_sandwiches": 0}, "n_sandwiches"),
])
def test_bad_config(kwargs, name):
    with pytest.raises(InvalidConfigError, match=name):
        SandwichTask(**kwargs)


def test_bad_generate_args():
    with pytest.raises(InvalidConfigError, match="n_traces"):
        TASK.generate(0, seed=0)
    with pytest.raises(InvalidConfigError, match="seed"):
        TASK.generate(2, seed=-1)
