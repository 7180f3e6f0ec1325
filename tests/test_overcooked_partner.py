"""The planning robot (R-DESPOT over the partner POMDP) in short games: it cooks beside the
greedy chef, its subtask belief stays a distribution, the same seed plays the same game,
and bad arguments are named."""

import numpy as np
import pytest

from adacorl import _core
from adacorl.errors import InvalidConfigError, InvalidModelError
from adacorl.overcooked import GreedyAgent, HumanModel, Kitchen, PlannerAgent, play
from adacorl.planning.despot import DespotConfig


def _human(k: Kitchen, K=3, seed=0):
    rng = np.random.default_rng(seed)
    S = 16 * len(k.cells)
    pi = rng.dirichlet(np.ones(6), size=(K, S))
    T = rng.dirichlet(np.ones(K) * 5, size=(K, S, 6))
    return HumanModel(np.ones(K) / K, T, pi, "random")


CFG = DespotConfig(K=16, D=20, time_budget=None, max_trials=30, upper_bound="reward_range")


def test_the_planner_cooks_beside_the_greedy_chef_and_tracks_a_belief():
    k = Kitchen("cramped_room")
    robot = PlannerAgent(_human(k), CFG)
    log = play(k, [robot, GreedyAgent()], horizon=120, seed=1)
    assert log.reward >= 20  # at least one soup in 120 steps
    assert log.beliefs.shape == (120, 3)
    assert np.allclose(log.beliefs.sum(axis=1), 1) and (log.beliefs >= 0).all()
    again = play(k, [PlannerAgent(_human(k), CFG), GreedyAgent()], horizon=120, seed=1)
    assert np.array_equal(again.actions, log.actions)


def test_a_bc_table_is_a_one_subtask_model_in_either_seat():
    k = Kitchen("forced_coordination")
    S = 16 * len(k.cells)
    table = HumanModel.from_bc_table(np.full((S, 6), 1 / 6))
    log = play(k, [GreedyAgent(), PlannerAgent(table, CFG)], horizon=40, seed=0)
    assert log.beliefs.shape == (40, 1) and np.all(log.beliefs == 1)


def test_bad_arguments_are_named():
    k = Kitchen("cramped_room")
    h = _human(k)
    with pytest.raises(InvalidConfigError, match="position"):
        _core.OvercookedPartner("cramped_room", h.b_x, h.T_x, h.pi, 2, 0.97, 1.0)
    with pytest.raises(InvalidConfigError, match="discount"):
        _core.OvercookedPartner("cramped_room", h.b_x, h.T_x, h.pi, 0, 1.5, 1.0)
    with pytest.raises(InvalidModelError, match="human: expects an AMM over S = 16 x 6"):
        _core.OvercookedPartner("cramped_room", h.b_x, h.T_x[:, :10], h.pi[:, :10], 0, 0.9, 1.0)
    with pytest.raises(InvalidConfigError, match="layout: unknown layout 'kitchen'"):
        _core.OvercookedPartner("kitchen", h.b_x, h.T_x, h.pi, 0, 0.9, 1.0)
    m = _core.OvercookedPartner("cramped_room", h.b_x, h.T_x, h.pi, 0, 0.9, 1.0)
    with pytest.raises(Exception, match="probs"):
        m.filter([1.0], k.start(), 0)
