"""Every AMM learning domain satisfies the ``Domain`` protocol (adacorl.domains.base)."""

import numpy as np
import pytest

from adacorl.amm import AgentMarkovModel, Trajectories
from adacorl.domains.base import Domain
from adacorl.domains.highway import Highway
from adacorl.domains.line_world import LineWorld
from adacorl.domains.sandwich import SandwichTask

DOMAINS = [LineWorld(), Highway(), SandwichTask()]


@pytest.mark.parametrize("domain", DOMAINS, ids=lambda d: type(d).__name__)
def test_domain_satisfies_the_protocol(domain):
    assert isinstance(domain, Domain)
    S, A, K = domain.n_states, domain.n_actions, domain.n_latent
    assert all(isinstance(v, (int, np.integer)) and v >= 1 for v in (S, A, K))
    T_s = np.asarray(domain.T_s)
    assert T_s.shape == (S, A, S)
    np.testing.assert_allclose(T_s.sum(axis=2), 1.0, atol=1e-9)
    model = domain.true_model()
    assert isinstance(model, AgentMarkovModel)
    assert (model.n_latent, model.n_states, model.n_actions) == (K, S, A)
    np.testing.assert_allclose(model.T_s, T_s)
    data = domain.generate(2, seed=3)
    assert isinstance(data, Trajectories) and data.n_traces == 2
    assert data.x is not None and data.x.max() < K and data.s.max() < S and data.a.max() < A
    again = domain.generate(2, length=None, seed=3)
    np.testing.assert_array_equal(data.s, again.s)
    np.testing.assert_array_equal(data.x, again.x)


def test_a_class_without_the_members_is_not_a_domain():
    class Half:
        n_states = n_actions = n_latent = 1

    assert not isinstance(Half(), Domain)


def test_line_world_traces_take_the_length_asked_for():
    assert set(LineWorld().generate(3, length=7, seed=0).lengths) == {7}
