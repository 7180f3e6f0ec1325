"""The Overcooked replay page: every state, both chefs and the robot's belief are in it."""

import json

import numpy as np
import pytest

from adacorl.errors import InvalidDataError
from adacorl.overcooked import GreedyAgent, HumanModel, Kitchen, PlannerAgent, play
from adacorl.planning.despot import DespotConfig
from adacorl.viz.overcooked_replay import game_doc, replay_html

GRID = ["XXPXX", "O  2O", "X1  X", "XDXSX"]


def test_a_planner_game_replays():
    k = Kitchen("cramped_room")
    S = 16 * len(k.cells)
    h = HumanModel(np.ones(5) / 5, np.full((5, S, 6, 5), 0.2), np.full((5, S, 6), 1 / 6), "u")
    robot = PlannerAgent(h, DespotConfig(K=8, D=10, time_budget=None, max_trials=5,
                                         upper_bound="reward_range"))
    log = play(k, [robot, GreedyAgent()], horizon=12, keep_states=True, seed=0)
    doc = game_doc(k, GRID, log, title="t", robot=0)
    assert len(doc["states"]) == 13 and len(doc["beliefs"]) == 12
    assert doc["subtasks"][0] == "get_onion"
    page = replay_html([doc])
    data = page[page.index("const GAMES = ") + 14:page.index(";\nconst OBJ")]
    assert json.loads(data)[0]["states"] == doc["states"]
    short = play(k, [GreedyAgent(), GreedyAgent()], horizon=5, seed=0)  # final state only
    with pytest.raises(InvalidDataError, match="keep_states"):
        game_doc(k, GRID, short, title="t", robot=0)
