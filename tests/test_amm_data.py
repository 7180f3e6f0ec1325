"""Trajectories: bad input (one test per case, message names the argument), parquet, splits."""

import numpy as np
import pytest

from adacorl.amm import Trajectories
from adacorl.errors import InvalidConfigError, InvalidDataError


def _data() -> Trajectories:
    return Trajectories.from_lists(
        s=[[0, 1, 2], [2, 1], [0, 0, 1, 1]],
        a=[[1, 0, 1], [0, 0], [1, 1, 0, 0]],
        x=[[0, 0, 1], None, [1, 1, 1, 0]],
        c=[[1, 0], None, [1, -1, 0]],
        p_c=0.9,
    )


def test_shape_mismatch_between_s_and_a():
    with pytest.raises(InvalidDataError, match=r"^a\[1\]: length 3"):
        Trajectories.from_lists(s=[[0, 1], [0, 1]], a=[[0, 1], [0, 1, 1]])


def test_flat_shape_mismatch_against_offsets():
    with pytest.raises(InvalidDataError, match=r"^s/a: flat lengths 3/2"):
        Trajectories(np.array([0, 1, 2]), np.array([0, 1]), np.array([0, 3]))


def test_negative_state_index():
    with pytest.raises(InvalidDataError, match=r"^s: entry 1 is -1"):
        Trajectories.from_lists(s=[[0, -1]], a=[[0, 0]])


def test_negative_action_index():
    with pytest.raises(InvalidDataError, match=r"^a: entry 0 is -3"):
        Trajectories.from_lists(s=[[0, 1]], a=[[-3, 0]])


def test_label_below_minus_one():
    with pytest.raises(InvalidDataError, match=r"^x: entry 1 is -2"):
        Trajectories.from_lists(s=[[0, 1]], a=[[0, 0]], x=[[0, -2]])


def test_labels_length_differs_from_trace():
    with pytest.raises(InvalidDataError, match=r"^x\[0\]: labels have length 3 but trace 0 has 2"):
        Trajectories.from_lists(s=[[0, 1]], a=[[0, 0]], x=[[0, 1, 1]])


def test_changepoints_length_differs_from_transitions():
    with pytest.raises(InvalidDataError, match=r"^c\[0\]: change-points have length 2"):
        Trajectories.from_lists(s=[[0, 1]], a=[[0, 0]], c=[[1, 0]], p_c=0.9)


@pytest.mark.parametrize("p_c", [0.5, 0.2, 1.2, float("nan"), True, "sure", [0.9]])
def test_p_c_outside_half_open_interval(p_c):
    with pytest.raises(InvalidConfigError, match=r"^p_c: "):
        Trajectories.from_lists(s=[[0, 1]], a=[[0, 0]], c=[[1]], p_c=p_c)


def test_changepoints_without_p_c():
    with pytest.raises(InvalidConfigError, match=r"^p_c: change-points are given"):
        Trajectories.from_lists(s=[[0, 1]], a=[[0, 0]], c=[[1]])


def test_empty_dataset():
    with pytest.raises(InvalidDataError, match=r"^data: an empty dataset"):
        Trajectories.from_lists(s=[], a=[])


def test_zero_length_trace():
    with pytest.raises(InvalidDataError, match=r"^s\[1\]: trace 1 has zero length"):
        Trajectories.from_lists(s=[[0, 1], []], a=[[0, 0], []])


def test_parquet_round_trip(tmp_path):
    data = _data()
    back = Trajectories.read_parquet(data.to_parquet(tmp_path / "d.parquet"))
    for name in ("s", "a", "x", "c", "offsets"):
        np.testing.assert_array_equal(getattr(back, name), getattr(data, name))
    assert back.p_c == data.p_c


def test_read_parquet_missing_file_names_path(tmp_path):
    with pytest.raises(InvalidDataError, match=r"^path: no such file"):
        Trajectories.read_parquet(tmp_path / "absent.parquet")


def test_train_test_split_is_deterministic_and_partitions():
    data = Trajectories.from_lists(s=[[i, i] for i in range(10)], a=[[0, 0]] * 10)
    tr1, te1 = data.train_test_split(0.3, random_state=7)
    tr2, te2 = data.train_test_split(0.3, random_state=7)
    np.testing.assert_array_equal(tr1.s, tr2.s)
    np.testing.assert_array_equal(te1.s, te2.s)
    assert (tr1.n_traces, te1.n_traces) == (7, 3)
    firsts = sorted(np.concatenate([tr1.s[tr1.offsets[:-1]], te1.s[te1.offsets[:-1]]]))
    assert firsts == list(range(10))
    _, te3 = data.train_test_split(0.3, random_state=8)
    assert not np.array_equal(te1.s, te3.s)  # another seed, another split (fixed seeds)


def test_train_test_split_bad_size():
    data = Trajectories.from_lists(s=[[0], [1]], a=[[0], [0]])
    with pytest.raises(InvalidConfigError, match=r"^test_size: "):
        data.train_test_split(2)
