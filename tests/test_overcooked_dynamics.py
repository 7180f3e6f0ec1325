"""The Rust kitchen against the ``overcooked-ai`` package (1.1.0): the recorded transitions
of a sample of the 2019 games (all of them: benchmarks/bench_overcooked.py) and random joint
actions from states reached by random play, on all five layouts."""

import numpy as np
import pytest

from adacorl.errors import InvalidConfigError, InvalidDataError
from adacorl.overcooked import LAYOUTS, Kitchen
from adacorl.overcooked import reference as ref


@pytest.fixture(scope="module")
def train_frame():
    return ref_frame("train")


def ref_frame(split):
    from adacorl.overcooked.data import read_frame

    return read_frame(split)[1]


@pytest.mark.parametrize("layout", LAYOUTS)
def test_recorded_transitions_match_the_package(layout, train_frame):
    grid, states, actions = ref.data_transitions(train_frame, layout, max_games=1)
    states, actions = states[::3], actions[::3]  # every third step of the first game
    check = ref.check_transitions(layout, states, actions, grid)
    assert check.checked == len(states) > 100
    assert check.mismatches == 0, check.examples


@pytest.mark.parametrize("layout", LAYOUTS)
def test_random_joint_actions_match_the_package(layout, train_frame):
    grid = ref.data_transitions(train_frame, layout, max_games=1)[0]
    k = Kitchen(layout)
    rng = np.random.default_rng(5)
    s, states, acts = k.start(), [], []
    for t in range(600):
        # interact-heavy random play visits pots, counters and the window
        a = rng.choice(6, size=2, p=[0.12, 0.12, 0.12, 0.12, 0.1, 0.42])
        states.append(k.to_data(s))
        acts.append(a)
        s = k.step(s, *a)[0]
    check = ref.check_transitions(layout, states, np.array(acts), grid)
    assert check.checked == 600 and check.mismatches == 0, check.examples
    # the check can fail: the study's older rules (a full pot starts itself) disagree
    if layout == "cramped_room":
        old = ref.check_transitions(layout, states, np.array(acts), grid, auto_cook=True)
        assert old.mismatches > 0
    # the play reached the interesting parts of the rules
    flat = np.stack([k.from_data(d) for d in states])
    assert (flat[:, [2, 5]] > 0).any()


def test_state_round_trip_and_bad_states():
    k = Kitchen("asymmetric_advantages")
    s = k.start()
    assert np.array_equal(k.from_data(k.to_data(s)), s)
    bad = s.copy()
    bad[0] = 999
    with pytest.raises(InvalidDataError, match="state: chef 0"):
        k.step(bad, 0, 0)
    with pytest.raises(InvalidDataError, match="actions"):
        k.step(s, 6, 0)
    with pytest.raises(InvalidDataError, match="not a floor cell"):
        d = k.to_data(s)
        d["players"][0]["position"] = [0, 0]
        k.from_data(d)
    with pytest.raises(InvalidConfigError, match="layout: unknown layout 'kitchen'"):
        Kitchen("kitchen")
