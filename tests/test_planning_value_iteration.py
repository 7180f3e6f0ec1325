"""Value/policy iteration: closed forms, agreement, and the MDP upper bound."""

import numpy as np
import pytest

from adacorl.errors import InvalidConfigError
from adacorl.planning import (policy_iteration, rock_sample, tabular_pomdp, tag, tiger,
                              value_iteration)


def three_state_chain(gamma):
    """0 -a1-> 1 -a1-> 2 (reward 1 per step spent in 2, absorbing); a0 stays put."""
    S, A = 3, 2
    T = np.zeros((S, A, S))
    for s in range(S):
        T[s, 0, s] = 1.0
        T[s, 1, min(s + 1, 2)] = 1.0
    O = np.ones((A, S, 1))
    R = np.zeros((S, A))
    R[2, :] = 1.0
    return tabular_pomdp(T, O, R, [1.0, 0.0, 0.0], gamma)


@pytest.mark.parametrize("solver", [value_iteration, policy_iteration])
def test_closed_form_values_of_a_chain(solver):
    g = 0.9
    sol = solver(three_state_chain(g), tolerance=1e-10)
    v2 = 1.0 / (1.0 - g)
    np.testing.assert_allclose(sol.values, [g * g * v2, g * v2, v2], atol=1e-7)
    assert sol.policy[0] == 1 and sol.policy[1] == 1
    assert np.all(sol.upper_bound >= sol.values)


def test_value_and_policy_iteration_agree_on_tag():
    m = tag()
    vi, pi = value_iteration(m), policy_iteration(m)
    np.testing.assert_allclose(vi.values, pi.values, atol=1e-5)
    assert vi.values.shape == (870,)


def test_rock_sample_closed_form_bound_equals_value_iteration():
    m = rock_sample(5, 3)
    sol = value_iteration(m)
    closed = np.array([m.mdp_upper_bound(s) for s in range(m.num_states)])
    np.testing.assert_allclose(closed, sol.values, atol=1e-6)


def _rollout(model, policy, state, rng, steps=200):
    total, disc = 0.0, 1.0
    for _ in range(steps):
        state, _, r, term = model.step(int(state), int(policy[state]), float(rng.random()))
        total += disc * r
        disc *= model.discount
        if term:
            break
    return total


@pytest.mark.parametrize("make", [tiger, lambda: rock_sample(5, 3)])
def test_mdp_upper_bound_dominates_every_rollout(make):
    # Rewards here do not depend on the random number (Tiger: at most 10 per episode;
    # RockSample: deterministic moves), so no single rollout may beat the MDP value.
    model = make()
    sol = value_iteration(model)
    rng = np.random.default_rng(0)
    for s in range(model.num_states):
        for _ in range(3):
            assert _rollout(model, sol.policy, s, rng) <= sol.upper_bound[s] + 1e-9


def test_mdp_upper_bound_dominates_mean_rollout_on_tag():
    model = tag()
    sol = value_iteration(model)
    rng = np.random.default_rng(1)
    for s in range(0, model.num_states, 37):
        if model.is_terminal(s):
            continue
        vals = [_rollout(model, sol.policy, s, rng) for _ in range(200)]
        assert np.mean(vals) <= sol.upper_bound[s] + 4 * np.std(vals) / np.sqrt(200) + 1e-9


def test_bad_tolerance_names_argument():
    with pytest.raises(InvalidConfigError, match="tolerance"):
        value_iteration(tiger(), tolerance=-1.0)


@pytest.mark.parametrize("make", [tiger, lambda: rock_sample(7, 8)])
def test_upper_bound_dominates_default_policy_rollouts_at_every_tree_node(make):
    # Each new tree node compares the MDP bound of its scenarios with the mode-MDP
    # default-policy rollout over the same scenarios; rewards here do not depend on the
    # random numbers, so the bound may never fall below a rollout (crossed_nodes == 0).
    from adacorl.planning import DespotConfig, ParticleBelief, solve

    model = make()
    planner = solve(DespotConfig(K=100, time_budget=None, max_trials=20), model)
    for seed in range(3):
        planner.plan(ParticleBelief(model, num_particles=100, seed=seed))
        info = planner.action_info()
        assert info.num_nodes > 1
        assert info.crossed_nodes == 0 and not info.bounds_crossed
