import numpy as np
import pytest

from adacorl import InvalidConfigError
from adacorl.domains.line_world import LEFT, RIGHT, WAIT, LineWorld


@pytest.mark.parametrize("domain", [LineWorld()], ids=["line_world"])
def test_true_model_rows_sum_to_one_and_sizes(domain):
    m = domain.true_model()  # AgentMarkovModel validates every row on construction
    assert (m.n_latent, m.n_states, m.n_actions) == (2, domain.n_states, 3)
    for arr in (m.T_s, m.pi, m.T_x, m.b_x, m.b_s):
        assert np.all(arr >= 0)
        np.testing.assert_allclose(arr.sum(axis=-1), 1.0, atol=1e-12)


@pytest.mark.parametrize("domain", [LineWorld()], ids=["line_world"])
def test_generator_is_deterministic_and_labelled(domain):
    a = domain.generate(6, seed=7)
    b = domain.generate(6, seed=7)
    c = domain.generate(6, seed=8)
    assert np.array_equal(a.s, b.s) and np.array_equal(a.a, b.a) and np.array_equal(a.x, b.x)
    assert not np.array_equal(a.s, c.s)
    assert a.n_traces == 6 and np.all(a.lengths == domain.trace_length)
    assert np.all(a.x >= 0) and np.all(a.x < 2)
    # every transition the generator made has positive probability under the true model
    m = domain.true_model()
    T_x = m.T_x_full()
    for tr in a:
        assert np.all(m.T_s[tr.s[:-1], tr.a[:-1], tr.s[1:]] > 0)
        assert np.all(m.pi[tr.x, tr.s, tr.a] > 0)
        assert np.all(T_x[tr.x[:-1], tr.s[:-1], tr.a[:-1], tr.x[1:]] > 0)


def test_line_world_sizes_and_deterministic_dynamics():
    lw = LineWorld()
    T = lw.T_s
    assert T.shape == (5, 3, 5)
    assert set(np.unique(T)) == {0.0, 1.0}
    assert T[0, LEFT, 0] == 1 and T[4, RIGHT, 4] == 1 and T[2, WAIT, 2] == 1 and T[2, LEFT, 1] == 1


def test_line_world_switches_goal_only_on_arrival():
    lw = LineWorld()
    T_x = lw.T_x()
    assert T_x[0, 1, LEFT, 1] == pytest.approx(lw.p_switch)   # left goal, stepping onto cell 0
    assert T_x[1, 3, RIGHT, 0] == pytest.approx(lw.p_switch)  # right goal, stepping onto cell 4
    assert T_x[0, 2, LEFT, 0] == 1.0 and T_x[1, 2, RIGHT, 1] == 1.0
    data = lw.generate(40, seed=3)
    for tr in data:
        changed = np.flatnonzero(tr.x[1:] != tr.x[:-1])
        ends = np.where(tr.x[changed] == 0, 0, 4)
        nxt = lw.next_cell()[tr.s[changed], tr.a[changed]]
        assert np.array_equal(nxt, ends)


def test_line_world_no_switch_region_covers_only_non_switching_rows():
    lw = LineWorld()
    T_x = lw.T_x()
    for seed in range(20):
        region = lw.random_no_switch_region(seed)
        assert 1 <= region.size <= 3 and region.min() >= 1 and region.max() <= 3
        mask = lw.no_switch_mask(region)
        assert mask.any()
        for x in range(2):
            assert np.all(T_x[x][mask][:, x] == 1.0)
    with pytest.raises(InvalidConfigError, match="region"):
        lw.no_switch_mask(np.array([0]))


def test_bad_line_world_options_name_the_argument():
    with pytest.raises(InvalidConfigError, match="p_switch"):
        LineWorld(p_switch=1.5)
    with pytest.raises(InvalidConfigError, match="size"):
        LineWorld(size=2)
