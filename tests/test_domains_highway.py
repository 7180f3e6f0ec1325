import numpy as np
import pytest

from adacorl import InvalidConfigError
from adacorl.domains.highway import KEEP, NOMINAL, PURSUIT, STEER_LEFT, Highway


@pytest.mark.parametrize("domain", [Highway()], ids=["highway"])
def test_true_model_rows_sum_to_one_and_sizes(domain):
    m = domain.true_model()  # AgentMarkovModel validates every row on construction
    assert (m.n_latent, m.n_states, m.n_actions) == (2, domain.n_states, 3)
    for arr in (m.T_s, m.pi, m.T_x, m.b_x, m.b_s):
        assert np.all(arr >= 0)
        np.testing.assert_allclose(arr.sum(axis=-1), 1.0, atol=1e-12)


@pytest.mark.parametrize("domain", [Highway()], ids=["highway"])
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


def test_highway_sizes_and_state_coding():
    hw = Highway()
    assert hw.n_states == 196 and hw.T_s().shape == (196, 3, 196)
    s = np.arange(196)
    assert np.array_equal(hw.encode(*hw.decode(s)), s)
    p, d1, d2 = hw.decode(hw.encode(0, 3, 5))
    assert (int(p), int(d1), int(d2)) == (0, 3, 5)
    # the police position moves deterministically
    T = hw.T_s().reshape(196, 3, 4, 49).sum(axis=3)
    assert T[hw.encode(0, 3, 3), STEER_LEFT, 0] == pytest.approx(1.0)
    assert T[hw.encode(1, 3, 3), KEEP, 1] == pytest.approx(1.0)


def test_highway_mode_switching_semantics():
    hw = Highway()
    T_x = hw.T_x()
    race = hw.encode(1, 4, 4)
    calm = hw.encode(1, 4, 6)
    assert T_x[NOMINAL, race, KEEP, PURSUIT] == pytest.approx(hw.p_pursue)
    assert T_x[NOMINAL, calm, KEEP, PURSUIT] == 0.0
    caught = hw.encode(1, 0, 5)
    assert T_x[PURSUIT, caught, KEEP, NOMINAL] == pytest.approx(hw.p_catch)
    assert T_x[PURSUIT, calm, KEEP, NOMINAL] == 0.0
    mask = hw.no_switch_mask()
    assert not mask[race].any() and not mask[caught, KEEP] and mask[calm, KEEP]
    data = hw.generate(50, seed=1)
    frac = float(np.mean(data.x == PURSUIT))
    assert 0.1 < frac < 0.6  # both modes occur


def test_bad_highway_options_name_the_argument():
    with pytest.raises(InvalidConfigError, match="p_catch"):
        Highway(p_catch=0.0)
    with pytest.raises(InvalidConfigError, match="n_traces"):
        Highway().generate(0)
