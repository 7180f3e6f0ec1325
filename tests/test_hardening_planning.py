"""Issue 12 (hardening), the planning side and the Rust bindings: every bad input to the
models, beliefs, bounds, planner, robot POMDP, task and world bindings is an adacorl error
(a ``ValueError``) naming the argument and the bad value; never an abort, a Rust panic, an
``OverflowError``, a bare ``TypeError`` or a silent truncation. Valid inputs still work,
numpy scalars included."""

import numpy as np
import pytest

from adacorl import _core
from adacorl.errors import AdacorlError, InvalidConfigError, InvalidDataError, InvalidModelError
from adacorl.planning import (DespotConfig, ExactBelief, ParticleBelief, bounds,
                              rock_sample, solve, tabular_pomdp, tag, tiger,
                              value_iteration)
from adacorl.sim import ExternalPolicy, Loop
from adacorl.sim import run_pomdp_episode as run_episode
from adacorl.robot import compile
from adacorl.sim import AmmHuman, IntentHuman, human_traces
from test_robot_compile import tiny_amm, tiny_task

HUGE = 2**70
FAST = dict(K=20, D=5, time_budget=None, max_trials=5)


def planner(model, **kw):
    return solve(DespotConfig(**{**FAST, **kw}), model)


def check(exc, name, fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` raises ``exc`` whose message starts with ``name:``."""
    with pytest.raises(exc, match=rf"^{name}(\[\d+\])?:") as info:
        fn(*args, **kwargs)
    assert isinstance(info.value, AdacorlError) and isinstance(info.value, ValueError)
    return str(info.value)


def tiny_tabular(**kw):
    T = np.array([[[0.9, 0.1]], [[0.0, 1.0]]])
    O = np.array([[[0.8, 0.2], [0.3, 0.7]]])
    return tabular_pomdp(T, O, np.array([[0.0], [1.0]]), np.array([0.5, 0.5]), 0.9, **kw)


@pytest.fixture(scope="module")
def robot():
    task = tiny_task()
    amm = tiny_amm()
    return task, amm, compile(task, amm)


# --- sizes are checked before allocating (these aborted the process) -------------------

@pytest.mark.parametrize("kw, name", [
    (dict(D=2**40), "D"), (dict(D=HUGE), "D"), (dict(K=2**40), "K"), (dict(K=HUGE), "K"),
    (dict(K=2**20, D=2**10), "D"),  # K * (D + 1) random numbers over the cap
    (dict(max_trials=HUGE), "max_trials"),
])
def test_huge_search_sizes_are_refused(kw, name):
    msg = check(InvalidConfigError, name, solve, DespotConfig(**{**FAST, **kw}), tiger())
    assert "must" in msg or "exceed" in msg or "too large" in msg


@pytest.mark.parametrize("n", [2**40, 2**24 + 1, HUGE, -1, 0])
def test_particle_counts_are_capped(n):
    msg = check(InvalidConfigError, "num_particles", ParticleBelief, rock_sample(7, 8),
                num_particles=n)
    assert str(n) in msg


def test_initial_particles_and_episodes_are_capped():
    check(InvalidConfigError, "n", tag().initial_particles, 2**40, 0)
    check(InvalidConfigError, "seed", tag().initial_particles, 3, -1)
    check(InvalidConfigError, "num_particles", run_episode, planner(tiger()),
          num_particles=2**40)
    check(InvalidConfigError, "max_steps", run_episode, planner(tiger()), max_steps=-1)


# --- budgets: a float seconds that Duration cannot hold was a Rust panic ---------------

@pytest.mark.parametrize("kw, name", [
    (dict(time_budget=1e300), "time_budget"), (dict(time_budget=1e7), "time_budget"),
    (dict(time_budget=float("inf")), "time_budget"), (dict(time_budget=float("nan")),
                                                      "time_budget"),
    (dict(time_budget="0.3"), "time_budget"),
    (dict(time_margin=1e300), "time_margin"), (dict(time_margin=-0.1), "time_margin"),
])
def test_budgets_are_capped(kw, name):
    cfg = {**FAST, "time_budget": 0.01, "max_trials": None, **kw}
    if kw.get("time_margin") == 1e300:
        cfg.update(time_budget=None, max_trials=5)
    msg = check(InvalidConfigError, name, solve, DespotConfig(**cfg), tiger())
    if kw.get("time_budget") == 1e300:
        assert "1e300" in msg and "1e6" in msg


def test_the_largest_budget_still_plans():
    p = planner(tiger(), time_budget=1e6, max_trials=3)
    assert p.plan(ExactBelief(tiger())) in range(3)


# --- silently accepted before: floats, bools, other models, observations out of range --

@pytest.mark.parametrize("args, name", [
    ((2.5, 0, 0.5), "state"), ((True, 0, 0.5), "state"), ((np.float64(1.0), 0, 0.5), "state"),
    (("0", 0, 0.5), "state"), ((np.array([0]), 0, 0.5), "state"), ((None, 0, 0.5), "state"),
    ((0, 2.5, 0.5), "action"), ((0, False, 0.5), "action"), ((0, np.bool_(True), 0.5),
                                                            "action"),
    ((0, 0, True), "u"), ((0, 0, "0.5"), "u"), ((0, 0, 1.0), "u"), ((0, 0, float("nan")), "u"),
    ((10**6, 0, 0.5), "state"), ((870, 0, 0.5), "state"), ((0, 5, 0.5), "action"),
    ((-1, 0, 0.5), "state"), ((HUGE, 0, 0.5), "state"), ((0, -1, 0.5), "action"),
    ((0, HUGE, 0.5), "action"),
])
def test_step_arguments(args, name):
    msg = check(InvalidDataError, name, tag().step, *args)
    assert "(" in msg or "outside" in msg or "must" in msg  # shows the value


@pytest.mark.parametrize("n, k, name", [
    (2.5, 3, "n"), (7, 3.0, "k"), (True, 3, "n"), (7, False, "k"), (-1, 2, "n"), (7, -1, "k"),
    (HUGE, 2, "n"), ("7", 8, "n"), (33, 2, "n"), (7, 17, "k"),
])
def test_rock_sample_sizes(n, k, name):
    check(InvalidModelError, name, rock_sample, n, k)
    check(InvalidModelError, name, _core.rock_sample, n, k)


def test_tiger_parameters():
    check(InvalidModelError, "accuracy", tiger, accuracy="0.9")
    check(InvalidModelError, "discount", tiger, discount=True)
    check(InvalidModelError, "accuracy", _core.tiger, accuracy=[0.9])
    check(InvalidModelError, "discount", tiger, discount=1.5)


def test_a_belief_of_another_model_is_refused():
    rs_belief = ParticleBelief(rock_sample(7, 8), num_particles=10)
    msg = check(InvalidDataError, "belief", planner(tag()).plan, rs_belief)
    assert "RockSample(7, 8)" in msg and "Tag" in msg
    # Tag's states are all states of RockSample(11, 11): only the identity tells them apart.
    tag_belief = ParticleBelief(tag(), num_particles=10)
    big = planner(rock_sample(11, 11))
    check(InvalidDataError, "belief", big.plan, tag_belief)
    check(InvalidDataError, "belief", big.plan, ExactBelief(tag()))
    check(InvalidDataError, "belief", big.plan_during, tag_belief, 0)
    check(InvalidDataError, "belief", big.action_after, 0, tag_belief)
    # Tabular models with the same sizes but other tables are other models.
    other = tabular_pomdp(np.array([[[0.5, 0.5]], [[0.0, 1.0]]]),
                          np.array([[[0.8, 0.2], [0.3, 0.7]]]), np.array([[0.0], [1.0]]),
                          np.array([0.5, 0.5]), 0.9)
    check(InvalidDataError, "belief", planner(other).plan,
          ParticleBelief(tiny_tabular(), num_particles=5))


def test_models_built_alike_share_their_beliefs():
    assert planner(tiger()).plan(ExactBelief(tiger())) in range(3)
    assert planner(rock_sample(7, 8)).plan(ParticleBelief(rock_sample(7, 8),
                                                          num_particles=20)) in range(13)


def test_bounds_of_another_model_are_refused():
    b = bounds(tiger(accuracy=0.7), verbose=0)
    msg = check(InvalidConfigError, "upper_bound", planner, tiger(), upper_bound=b)
    assert "Tiger" in msg
    check(InvalidConfigError, "default_policy", planner, tiger(), upper_bound="mdp",
          default_policy=b)
    assert planner(tiger(accuracy=0.7), upper_bound=b, default_policy=b).plan(
        ExactBelief(tiger(accuracy=0.7))) in range(3)


@pytest.mark.parametrize("make, obs", [
    (tag, 100), (tag, 58), (tag, 10**9), (lambda: rock_sample(7, 8), 3),
    (lambda: rock_sample(7, 8), 10**9), (tiger, 3), (tiny_tabular, 2),
])
def test_observations_out_of_range_are_refused(make, obs):
    m = make()
    b = ParticleBelief(m, num_particles=20, seed=1)
    before = b.particles.copy()
    msg = check(InvalidDataError, "obs", b.update, 0, obs)
    assert str(obs) in msg and str(m.num_observations) in msg
    np.testing.assert_array_equal(b.particles, before)  # untouched
    assert planner(m).plan(b) in range(m.num_actions)  # and still plannable (Tag panicked)


def test_exact_updates_refuse_observations_out_of_range():
    b = ExactBelief(tiger())
    check(InvalidDataError, "obs", b.update, 0, 3)
    check(InvalidDataError, "obs", ExactBelief(tag(), seed=2).update, 0, 100)


def test_an_impossible_observation_in_range_falls_back_as_documented():
    b = ParticleBelief(rock_sample(7, 8), num_particles=20)
    assert b.update(0, 1) == "unweighted"  # "good" after a move: nothing explains it
    assert b.update(5, 1) == "none"


@pytest.mark.parametrize("make, observed, probs", [
    (tiger, 5, [0.5, 0.5, 0.0]), (tag, 29, [1 / 30] * 30), (tag, HUGE, [1 / 30] * 30),
    (lambda: rock_sample(7, 8), 50, [1 / 256] * 256),
    (lambda: tiny_tabular(num_hidden=1), 2, [1.0]),
])
def test_exact_belief_observed_part_out_of_range(make, observed, probs):
    check(InvalidDataError, "observed", ExactBelief, make(), observed=observed, probs=probs)


def test_rock_sample_exit_cell_holds_only_the_exit_state():
    m = rock_sample(7, 8)
    p = np.zeros(256)
    p[0] = 1.0
    assert ExactBelief(m, observed=49, probs=p).observed == 49  # the exit
    p = np.full(256, 1 / 256)
    check(InvalidDataError, "observed", ExactBelief, m, observed=49, probs=p)


# --- OverflowError / TypeError before: negative, huge, wrong types ---------------------

@pytest.mark.parametrize("args, name", [
    ((-1, 0), "action"), ((0, -1), "obs"), ((HUGE, 0), "action"), ((0, HUGE), "obs"),
    ((2.5, 0), "action"), ((0, 1.0), "obs"), ((True, 0), "action"), ((0, "1"), "obs"),
    ((5, 0), "action"),
])
def test_belief_update_arguments(args, name):
    check(InvalidDataError, name, ParticleBelief(tag(), num_particles=5).update, *args)
    check(InvalidDataError, name, ExactBelief(tag()).update, *args)


@pytest.mark.parametrize("value", [-1, 2.5, HUGE, True, "2"])
def test_num_hidden(value):
    check(InvalidModelError, "num_hidden", tiny_tabular, num_hidden=value)


def test_tabular_inputs_that_would_be_cast():
    T = np.array([[[0.9, 0.1]], [[0.0, 1.0]]])
    O = np.array([[[0.8, 0.2], [0.3, 0.7]]])
    R, b0 = np.array([[0.0], [1.0]]), np.array([0.5, 0.5])
    check(InvalidModelError, "terminal", tabular_pomdp, T, O, R, b0, 0.9, terminal=[0.5, 2])
    check(InvalidModelError, "R", tabular_pomdp, T, O, [["a"], ["b"]], b0, 0.9)
    check(InvalidModelError, "T", tabular_pomdp, [[["x"]]], O, R, b0, 0.9)
    check(InvalidModelError, "discount", tabular_pomdp, T, O, R, b0, "0.9")
    check(InvalidModelError, "discount", tabular_pomdp, T, O, R, b0, np.bool_(True))
    assert tabular_pomdp(T, O, R, b0, np.float32(0.9), terminal=[0, 1]).num_states == 2


@pytest.mark.parametrize("particles, name", [
    ([0, -1], r"particles\[1\]"), ([0, 2.5], r"particles\[1\]"), ([True], r"particles\[0\]"),
    ([870], "particles"), ([HUGE], r"particles\[0\]"), ("01", "particles"), (7, "particles"),
    ([], "particles"),
])
def test_explicit_particles(particles, name):
    with pytest.raises(InvalidDataError, match=rf"^{name}"):
        ParticleBelief(tag(), particles=particles)


def test_belief_constructor_arguments():
    check(InvalidConfigError, "num_particles", ParticleBelief, tag(), num_particles=5,
          particles=[0])
    check(InvalidConfigError, "num_particles", ParticleBelief, tag())
    check(InvalidConfigError, "num_particles", ParticleBelief, tag(), num_particles=2.0)
    check(InvalidConfigError, "seed", ParticleBelief, tag(), num_particles=5, seed=-1)
    check(InvalidConfigError, "seed", ExactBelief, tag(), seed=2.5)
    check(InvalidDataError, r"probs\[1\]", ExactBelief, tiger(), observed=0,
          probs=[0.5, "x", 0.0])
    check(InvalidDataError, "probs", ExactBelief, tiger(), observed=0, probs="abc")
    check(InvalidDataError, "observed", ExactBelief, tiger(), observed=-1, probs=[1, 0, 0])
    check(InvalidModelError, "model", ParticleBelief, "tag", num_particles=5)
    check(InvalidModelError, "model", ExactBelief, None)


def test_model_queries():
    m = tag()
    check(InvalidDataError, "state", m.is_terminal, -1)
    check(InvalidDataError, "state", m.is_terminal, 870)
    check(InvalidDataError, "state", rock_sample(7, 8).mdp_upper_bound, 10**9)
    check(InvalidDataError, "action", m.transitions, 0, 99)
    check(InvalidDataError, "state", m.reward, 2.0, 0)
    check(InvalidDataError, "obs", m.obs_prob, 58, 0, 0)
    check(InvalidDataError, "next", m.obs_prob, 0, 870, 0)
    check(InvalidDataError, "action", m.obs_prob, 0, 0, -1)


def test_mdp_bounds_at():
    b = bounds(tiger(), verbose=0)
    for bad in (HUGE, -1, 2.5, 3, True):
        check(InvalidDataError, "state", b.at, bad)
    assert b.at(np.int64(0))[2] in range(3)


def test_interleaved_arguments():
    p = planner(tiger())
    b = ExactBelief(tiger())
    check(InvalidDataError, "action", p.plan_during, b, HUGE)
    check(InvalidDataError, "action", p.plan_during, b, 1.5)
    check(InvalidDataError, "action", p.plan_during, b, 3)
    check(InvalidDataError, "obs", p.action_after, -1, b)
    check(InvalidDataError, "obs", p.action_after, 2.5, b)  # was int(2.5) == 2
    check(InvalidDataError, "obs", p.action_after, 3, b)
    check(InvalidDataError, "belief", p.plan, "belief")


@pytest.mark.parametrize("kw, name", [
    (dict(default_policy=[2**33, 0, 0]), "default_policy"),
    (dict(default_policy=np.array([1.5, 0, 0])), "default_policy"),
    (dict(default_policy=[0, 0, 7]), "default_policy"),
    (dict(default_policy=HUGE), "default_policy"), (dict(default_policy=True), "default_policy"),
    (dict(upper_bound=np.array([1j, 0, 0])), "upper_bound"),
    (dict(upper_bound=float("nan")), "upper_bound"),
    (dict(upper_bound=np.float64("inf")), "upper_bound"),
    (dict(upper_bound=[0.0, 1.0]), "upper_bound"),
    (dict(K=2.0), "K"), (dict(D=True), "D"), (dict(xi=2.0), "xi"),
    (dict(random_state=-1), "random_state"), (dict(random_state=2.5), "random_state"),
])
def test_despot_options(kw, name):
    check(InvalidConfigError, name, planner, tiger(), **kw)


def test_the_rust_planner_checks_what_python_would(robot):
    m = tiger()
    good = dict(k=10, depth=3, lambda_=0.0, epsilon_0=0.0, xi=0.9, time_budget=None,
                max_trials=3, upper_bound="mdp", default_policy="mode_mdp", seed=0)
    for key, bad in [("k", -1), ("depth", 2.5), ("lambda_", "x"), ("xi", True),
                     ("seed", HUGE), ("max_trials", -3), ("time_budget", 1e300),
                     ("default_policy", [True, 0, 0])]:
        with pytest.raises(InvalidConfigError):
            _core.Despot(m, **{**good, key: bad})
    check(InvalidModelError, "model", _core.Despot, "tiger", **good)
    check(InvalidModelError, "model", solve, DespotConfig(**FAST), "tiger")


def test_value_iteration_arguments():
    check(InvalidConfigError, "max_iterations", value_iteration, tiger(), max_iterations=HUGE)
    check(InvalidConfigError, "tolerance", _core.value_iteration, tiger(), "x", 10, False)
    check(InvalidModelError, "model", _core.value_iteration, 3, 1e-3, 10, False)


# --- robot POMDP, task, world, simulated humans ----------------------------------------

def test_robot_pomdp_queries(robot):
    task, amm, model = robot
    n = task.core.num_states
    check(InvalidDataError, "observed", model.observation, n)
    check(InvalidDataError, "observed", model.observation, -1)
    check(InvalidDataError, "said", model.observation, 0, 2.5)
    check(InvalidDataError, "human_state", model.observed_human, HUGE, 0, 0)
    check(InvalidDataError, "robot_action", model.observed_human, 0, 0, True)
    check(InvalidModelError, "x", model.state, 0, 0, 0, 1.5)
    check(InvalidDataError, "obs", ExactBelief(model).update, 0, n)


def test_factored_task_queries(robot):
    core = robot[0].core
    check(InvalidDataError, "human_state", core.join, -1, 0, 0)
    check(InvalidDataError, "env_state", core.join, 0, 0, 2.5)
    check(InvalidDataError, "state", core.split, HUGE)
    check(InvalidDataError, "state", core.is_terminal, core.num_states)
    check(InvalidDataError, "robot_state", core.near, 0, True)
    check(InvalidDataError, "human_action", core.reward, 0, 0, 0, -1, 0)
    check(InvalidDataError, "u", core.step, 0, 0, 0, 0, 0, "0.5")
    check(InvalidDataError, "robot_action", core.successors, 0, 0, 0, 0, HUGE)


def test_world_and_traces(robot):
    task, amm, model = robot
    human = AmmHuman(amm)
    world = Loop(task, ExternalPolicy(), human, max_steps=3)
    check(InvalidDataError, "robot_action", world.step, robot_action=2.5)
    check(InvalidDataError, "robot_action", world.step, robot_action=-1)
    check(InvalidDataError, "robot_action", world.step, robot_action=2**70)
    check(InvalidDataError, "robot_action", world.step, robot_action=task.n_actions[1])
    check(InvalidConfigError, "random_state", Loop, task, ExternalPolicy(), human,
          max_steps=3, random_state=-5)
    check(InvalidConfigError, "n_traces", human_traces, task, human, 2**40, length=2**40)
    check(InvalidConfigError, "n_traces", _core.human_traces, task.core, human, 2**30,
          2**30, 0)
    check(InvalidConfigError, "seed", _core.human_traces, task.core, human, 1, 1, -1)
    check(InvalidModelError, "talk.p_r", AmmHuman, amm, talk=("x", 0.5, 0.5))
    check(InvalidModelError, "talk.p_t", AmmHuman, amm, talk=(0.5, 2.0, 0.5))


def test_intent_human_effects_are_not_truncated():
    K, S, A = 2, 3, 2
    base = dict(pi=np.full((K, S, A), 1 / A), b_x=[0.5, 0.5], landmark=[0, 1],
                duration=[[1, 2], [1, 2]], next=[[0, 1], [1, 0]])
    when = [True, False, False]
    check(InvalidModelError, r"effects\[0\]\.target", IntentHuman, **base,
          effects=[("redirect", 1.5, when, 0.5)])
    check(InvalidModelError, r"effects\[0\]\.target", IntentHuman, **base,
          effects=[("redirect", 5, when, 0.5)])
    check(InvalidModelError, r"effects\[0\]\.p", IntentHuman, **base,
          effects=[("avoid", [True, False], 1.5)])
    check(InvalidModelError, "landmark", IntentHuman, **{**base, "landmark": [0, 2**33]})
    assert IntentHuman(**base, effects=[("redirect", np.int64(1), when, 0.5)]).kind == "intent"


def test_sample_sizes_are_capped():
    k, s, a = 1, 2, 1
    args = (np.ones(k), np.ones((k, s, a, k)), np.full((s, a, s), 0.5), np.ones((k, s, a)),
            np.full(s, 0.5))
    check(InvalidConfigError, "n_traces", _core.amm_sample, *args, 2**40, 2**40, 0)
    check(InvalidConfigError, "length", _core.amm_sample, *args, 1, -1, 0)
    check(InvalidConfigError, "seed", _core.amm_sample, *args, 1, 1, 2.5)


# --- the valid side of the contract ----------------------------------------------------

def test_numpy_scalars_are_accepted_everywhere():
    m = tag()
    nxt, obs, r, done = m.step(np.int64(31), np.int32(0), np.float32(0.25))
    assert 0 <= obs < m.num_observations and r == -1.0 and not done
    b = ParticleBelief(m, num_particles=np.uint16(30), seed=np.int64(3))
    assert b.update(np.int8(0), np.uint64(obs)) in ("none", "proposal", "unweighted")
    b = ParticleBelief(m, particles=np.array([31, 32], dtype=np.uint64))
    p = planner(m)
    assert p.plan(b) in range(5)
    p.plan_during(b, np.int64(1))
    assert p.action_after(np.uint8(obs), b) in range(5)
    e = ExactBelief(tiger(), observed=np.int64(0), probs=np.array([0.25, 0.75, 0.0]))
    assert e.update(np.int64(0), np.int64(1)) == "none"
    assert rock_sample(np.int64(5), np.int32(3)).num_actions == 8
    ep = run_episode(planner(tiger()), max_steps=np.int64(3), num_particles=np.int64(20))
    assert 1 <= len(ep.actions) <= 3
