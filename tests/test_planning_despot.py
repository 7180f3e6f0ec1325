"""R-DESPOT on Tiger (against the exact optimum), determinism, interleaving, bad input."""

import numpy as np
import pytest

from adacorl.errors import InvalidConfigError
from adacorl.planning import (DespotConfig, ExactBelief, ParticleBelief, rock_sample,
                              solve, tag, tiger)
from adacorl.sim import run_pomdp_episode as run_episode

LISTEN, OPEN_LEFT, OPEN_RIGHT = 0, 1, 2


def tiger_optimum(acc=0.85, gamma=0.95, m=40):
    """Exact optimal value of episodic Tiger from the uniform belief.

    The belief after listening is fixed by n = #hear-left - #hear-right:
    Pr(left) = 1 / (1 + ((1 - acc) / acc)^n). Value iteration over n in [-m, m].
    """
    n = np.arange(-m, m + 1)
    p = 1.0 / (1.0 + ((1 - acc) / acc) ** n)
    open_left = p * -100 + (1 - p) * 10
    open_right = (1 - p) * -100 + p * 10
    v = np.maximum(open_left, open_right)
    for _ in range(2000):
        hear_left = p * acc + (1 - p) * (1 - acc)
        up = np.append(v[1:], v[-1])
        down = np.insert(v[:-1], 0, v[0])
        listen = -1 + gamma * (hear_left * up + (1 - hear_left) * down)
        v = np.maximum(np.maximum(open_left, open_right), listen)
    return v[m]


def config(trials=200, seed=0, K=200, **kw):
    return DespotConfig(K=K, time_budget=None, max_trials=trials, random_state=seed, **kw)


def test_tiger_listens_until_confident():
    model = tiger()
    planner = solve(config(), model)
    b = ExactBelief(model)
    assert planner.plan(b) == LISTEN
    # The exact optimum (tiger_optimum) listens until the count difference reaches 3.
    for _ in range(2):
        b.update(LISTEN, 1)
        assert planner.plan(b) == LISTEN
    b.update(LISTEN, 1)
    assert planner.plan(b) == OPEN_LEFT  # three "hear right": Pr(right) = 0.994
    info = planner.action_info()
    assert info.trials > 0 and info.root_upper >= info.root_lower and not info.bounds_crossed


def test_tiger_return_is_near_optimal_over_1000_episodes():
    opt = tiger_optimum()
    planner = solve(config(trials=100, seed=1, K=100), tiger())
    returns = np.array([
        run_episode(planner, max_steps=30, belief="exact", random_state=i).discounted_return
        for i in range(1000)
    ])
    mean, se = returns.mean(), returns.std(ddof=1) / np.sqrt(len(returns))
    # The exact optimum is about 3.77; a planner can beat it only by luck.
    assert abs(mean - opt) < 4 * se + 0.3, (mean, se, opt)


def test_same_seed_gives_same_actions():
    def actions(seed):
        planner = solve(config(trials=10, seed=seed, K=50), rock_sample(7, 8))
        ep = run_episode(planner, max_steps=10, num_particles=200, random_state=4)
        return ep.actions.tolist()

    assert actions(5) == actions(5)


def test_interleaved_reuses_the_tree_and_matches_plain_on_tiger():
    model = tiger()
    planner = solve(config(trials=300, seed=2), model)
    b = ExactBelief(model)
    planner.plan_during(b, LISTEN)
    b.update(LISTEN, 0)
    assert planner.action_after(0, b) == LISTEN
    assert planner.action_info().reused_tree
    ep = run_episode(planner, max_steps=30, belief="exact", interleaved=True, random_state=0)
    assert ep.terminated and ep.actions[0] == LISTEN


def test_plan_after_keeps_the_subtree_under_the_action_and_observation():
    model = tiger()
    planner = solve(config(trials=300, seed=2, reuse_min=0.1), model)
    b = ExactBelief(model)
    assert planner.plan(b) == LISTEN
    assert not planner.action_info().reused_tree
    b.update(LISTEN, 0)
    # One "hear left" is not enough to open (the exact optimum listens again).
    assert planner.plan_after(LISTEN, 0, b) == LISTEN
    kept = planner.action_info()
    assert kept.reused_tree and kept.root_lower <= kept.root_upper
    # Without reuse_min the same call searches afresh.
    plain = solve(config(trials=300, seed=2), model)
    plain.plan(ExactBelief(model))
    assert plain.plan_after(LISTEN, 0, b) == LISTEN
    assert not plain.action_info().reused_tree


def test_kept_subtrees_stay_near_optimal_on_tiger():
    opt = tiger_optimum()
    planner = solve(config(trials=100, seed=1, K=100, reuse_min=0.2), tiger())
    eps = [run_episode(planner, max_steps=30, belief="exact", random_state=i)
           for i in range(400)]
    returns = np.array([e.discounted_return for e in eps])
    mean, se = returns.mean(), returns.std(ddof=1) / np.sqrt(len(returns))
    assert abs(mean - opt) < 4 * se + 0.3, (mean, se, opt)
    # Most decisions after the first grow the kept subtree.
    later = [s.reused_tree for e in eps for s in e.search[1:]]
    assert np.mean(later) > 0.5


@pytest.mark.parametrize("action, obs, match", [
    (3, 0, "action"), (-1, 0, "action"), (0.5, 0, "action"), (0, 3, "obs"), (0, -1, "obs"),
])
def test_plan_after_names_a_bad_action_or_observation(action, obs, match):
    model = tiger()
    planner = solve(config(trials=20, reuse_min=0.1), model)
    b = ExactBelief(model)
    planner.plan(b)
    with pytest.raises(ValueError, match=match):
        planner.plan_after(action, obs, b)
    # A belief of another model is refused too.
    with pytest.raises(ValueError, match="belief|model"):
        planner.plan_after(0, 0, ExactBelief(tag()))


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.5, float("nan")])
def test_bad_reuse_min_names_the_option(bad):
    with pytest.raises(InvalidConfigError, match="reuse_min"):
        solve(config(reuse_min=bad), tiger())


def test_rock_sample_and_tag_episodes_are_sensible():
    rs = run_episode(solve(config(trials=10, K=50), rock_sample(7, 8)), max_steps=60,
                     num_particles=200, random_state=1)
    assert rs.terminated and rs.discounted_return > 0
    tg = run_episode(solve(config(trials=10, K=50), tag()), max_steps=30, num_particles=200,
                     random_state=1)
    assert len(tg.actions) == len(tg.states) - 1 == len(tg.search)
    assert all(f in ("none", "proposal", "unweighted") for f in tg.fallbacks)


@pytest.mark.parametrize("n, k", [(11, 11), (15, 15)])
def test_larger_rock_samples_plan_and_finish(n, k):
    # Exiting east is worth 10; sampling good rocks first is worth more, so a sensible
    # short search still finishes the episode with a positive return.
    model = rock_sample(n, k)
    ep = run_episode(solve(config(trials=5, K=50), model), max_steps=150,
                     num_particles=100, random_state=2)
    assert ep.terminated and ep.discounted_return > 0
    assert max(s.tree_depth for s in ep.search) >= 1


def test_crossed_bounds_are_flagged():
    # A constant upper bound below what the default policy earns is inconsistent.
    planner = solve(config(trials=5, upper_bound=-1000.0), tiger())
    planner.plan(ExactBelief(tiger()))
    assert planner.action_info().bounds_crossed
    planner = solve(config(trials=5), tiger())
    planner.plan(ExactBelief(tiger()))
    assert not planner.action_info().bounds_crossed


def test_k_zero_is_rejected():
    with pytest.raises(InvalidConfigError, match=r"K: must lie in 1\.\.="):
        solve(DespotConfig(K=0), tiger())


def test_negative_time_budget_is_rejected():
    with pytest.raises(InvalidConfigError, match="time_budget"):
        solve(DespotConfig(time_budget=-0.3), tiger())


@pytest.mark.parametrize("margin, match", [
    # the Rust core's rule (DespotConfig::validate), one message for every bad number
    (-0.01, r"time_margin: must be >= 0 and below time_budget \(0\.3\), got -0\.01"),
    (0.3, "time_margin: must be >= 0 and below time_budget"),
    ("fast", "time_margin: expected 'auto' or a number"),
    (float("nan"), "time_margin: must be >= 0 and below time_budget"),
])
def test_bad_time_margin_is_rejected(margin, match):
    with pytest.raises(InvalidConfigError, match=match):
        solve(DespotConfig(time_budget=0.3, time_margin=margin), tiger())


def test_time_margin_fixed_and_adaptive():
    model = rock_sample(7, 8)
    belief = ParticleBelief(model, num_particles=100, seed=0)
    fixed = solve(DespotConfig(K=100, time_budget=0.02, time_margin=0.004), model)
    fixed.plan(belief)
    info = fixed.action_info()
    assert info.margin_s == 0.004
    # The clock ended the search at budget - margin; the decision's time includes it all.
    assert info.time_s >= 0.016
    auto = solve(DespotConfig(K=100, time_budget=0.02), model)
    margins = []
    for _ in range(6):
        auto.plan(belief)
        margins.append(auto.action_info().margin_s)
    assert margins[0] == pytest.approx(0.01 * 0.02)  # nothing observed yet: 1 % of the budget
    assert all(0.0 <= m <= 0.01 for m in margins)  # at most half the budget
    assert margins[1:] == sorted(margins[1:])  # the window only gains overruns in six decisions


def test_unbounded_search_is_rejected():
    with pytest.raises(InvalidConfigError, match="time_budget"):
        solve(DespotConfig(time_budget=None), tiger())


def test_bad_default_action_is_rejected():
    with pytest.raises(InvalidConfigError, match="default_policy"):
        solve(DespotConfig(default_policy=7), tiger())
    with pytest.raises(InvalidConfigError, match="default_policy.*'clairvoyant'"):
        solve(DespotConfig(default_policy="clairvoyant"), tiger())


def test_particle_and_exact_beliefs_both_plan():
    model = tiger()
    planner = solve(config(), model)
    assert planner.plan(ParticleBelief(model, num_particles=100)) == LISTEN
    assert planner.plan(ExactBelief(model)) == LISTEN


def test_scenario_mdp_rollout_is_clairvoyant_on_rock_sample():
    # RockSample's MDP policy is deterministic and optimal, so following it scenario by
    # scenario earns exactly the MDP upper bound: the root gap is closed before any trial.
    model = rock_sample(7, 8)
    planner = solve(config(trials=5, K=50, default_policy="scenario_mdp"), model)
    planner.plan(ParticleBelief(model, num_particles=50, seed=1))
    info = planner.action_info()
    assert info.gap < 1e-9 and info.trials == 0
    # The belief-level mode-MDP rollout is a real lower bound: a gap remains.
    planner = solve(config(trials=5, K=50), model)
    planner.plan(ParticleBelief(model, num_particles=50, seed=1))
    assert planner.action_info().gap > 1.0


def test_scenario_mdp_default_policy_on_tag_is_deterministic():
    model = tag()
    acts = [solve(config(trials=20, K=100, seed=3, default_policy="scenario_mdp"), model)
            .plan(ParticleBelief(model, num_particles=100, seed=2)) for _ in range(2)]
    assert acts[0] == acts[1] and 0 <= acts[0] < model.num_actions


def test_per_state_tables_match_the_mdp_bounds_they_come_from():
    # Tag has no closed form, so "mdp" runs value iteration; handing the planner the same
    # tables must give the same search, node for node.
    from adacorl.planning import value_iteration

    model = tag()
    sol = value_iteration(model)
    given = solve(config(trials=30, K=100, upper_bound=sol.upper_bound,
                         default_policy=list(sol.policy)), model)
    built = solve(config(trials=30, K=100), model)
    belief = ParticleBelief(model, num_particles=100, seed=4)
    assert given.plan(belief) == built.plan(belief)
    a, b = given.action_info(), built.action_info()
    assert (a.num_nodes, a.root_upper, a.root_lower) == (b.num_nodes, b.root_upper, b.root_lower)


@pytest.mark.parametrize("kw, match", [
    (dict(upper_bound=np.zeros(3)), "upper_bound: has 3 entries, the model has"),
    # the binding reads the tables, the core checks them (one rule, one message each)
    (dict(upper_bound=np.zeros((2, 2))), "upper_bound: expected a 1-D sequence"),
    (dict(default_policy=[0, 1]), "default_policy: has 2 entries, the model has"),
    (dict(default_policy=[-1, 0]), r"default_policy\[0\]: must be >= 0"),
    (dict(default_policy=[0.5, 1.0]), r"default_policy\[0\]: expected an integer"),
])
def test_bad_per_state_tables_are_rejected(kw, match):
    with pytest.raises(InvalidConfigError, match=match):
        solve(config(**kw), tag())


@pytest.mark.parametrize("kw, match", [
    (dict(upper_bound=[0.0, float("inf"), 0.0]), "upper_bound: value of state 1 is inf, not finite"),
    (dict(upper_bound=float("inf")), "upper_bound: a constant bound must be finite"),
    # one spec type per bound: an option of one bound is not the other's
    (dict(upper_bound="mode_mdp"), "upper_bound: expected 'mdp', 'reward_range'"),
    (dict(default_policy="mdp"), "default_policy: expected 'mode_mdp', 'scenario_mdp'"),
    (dict(default_policy="reward_range"), "default_policy: expected 'mode_mdp'"),
    (dict(upper_bound="scenario_mdp"), "upper_bound: expected 'mdp'"),
])
def test_each_bound_accepts_only_its_own_options(kw, match):
    with pytest.raises(InvalidConfigError, match=match):
        solve(config(**kw), tiger())


def test_per_state_policy_with_an_unknown_action_is_rejected():
    # (A model without explicit states is refused in the core's tests: every built-in has them.)
    from adacorl.planning import value_iteration

    n = len(value_iteration(tag()).policy)
    with pytest.raises(InvalidConfigError, match="default_policy: action 99 of state 0"):
        solve(config(default_policy=np.full(n, 99)), tag())


@pytest.mark.parametrize("make", [tiger, tag, lambda: rock_sample(7, 8)])
def test_parallel_search_is_reproducible_and_bounds_stay_ordered(make):
    model = make()

    def decisions(threads):
        planner = solve(config(trials=40, seed=3, K=100, D=30, threads=threads), model)
        out = []
        for i in range(3):
            planner_belief = ParticleBelief(model, num_particles=100, seed=i)
            a = planner.plan(planner_belief)
            info = planner.action_info()
            assert 0 < info.trials <= 40
            assert info.root_lower <= info.root_upper + 1e-9
            out.append((a, info.num_nodes, info.root_lower, info.root_upper))
        return out

    assert decisions(2) == decisions(2)
    assert decisions(1) == decisions(1)


def test_parallel_search_solves_tiger():
    model = tiger()
    planner = solve(config(threads=2), model)
    b = ExactBelief(model)
    assert planner.plan(b) == LISTEN
    for _ in range(3):
        b.update(LISTEN, 1)
    assert planner.plan(b) == OPEN_LEFT


@pytest.mark.parametrize("threads", [-1, 1.5, True, "2", 10**6])
def test_bad_thread_counts_are_rejected(threads):
    with pytest.raises(InvalidConfigError, match="threads"):
        solve(config(threads=threads), tiger())


@pytest.mark.parametrize("default_policy", ["mode_mdp", 1])
def test_closed_form_rollouts_keep_rock_sample_bounds_ordered(default_policy):
    # RockSample's default-policy values come from its closed form (no per-scenario
    # simulation); the lower bound must stay below the MDP upper bound at every decision.
    model = rock_sample(7, 8)
    planner = solve(config(trials=30, seed=2, K=200, default_policy=default_policy), model)
    e = run_episode(planner, max_steps=12, random_state=4)
    for info in e.search:
        assert info.root_lower <= info.root_upper + 1e-9
        assert not info.bounds_crossed and info.crossed_nodes == 0
