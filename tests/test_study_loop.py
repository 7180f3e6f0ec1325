"""The study's closed loop with a person (the stand-in for sim.Loop): the world steps as
the task says, the safety stop holds the robot, a loop restored from committed steps is the
live loop (state, step, belief), and bad inputs name the argument."""

from __future__ import annotations

import numpy as np
import pytest

from adacorl.errors import InvalidDataError
from adacorl.study import parse_study
from adacorl.study.pool import GameCore
from adacorl.study.robots import robot_for

from _study_helpers import TINY


@pytest.fixture(scope="module")
def study():
    d = {k: (dict(v) if isinstance(v, dict) else list(v)) for k, v in TINY.items()}
    d["conditions"] = d["conditions"] + [{"name": "POMDP-based", "robot": "pomdp"}]
    return parse_study(d)


def _play(core: GameCore, n: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        if core.loop.done:
            break
        core.plan()
        said = int(rng.integers(0, 5)) if rng.random() < 0.3 else None
        out.append(core.step(int(rng.integers(0, 5)), said))
    return out


@pytest.mark.parametrize("cond", ["Silent", "Hand-crafted", "POMDP-based"])
def test_world_steps_as_the_task_and_restore_is_the_live_loop(study, cond):
    from adacorl.study._loop import _step_u

    core = GameCore(study, cond, seed=5, max_steps=12)
    task = robot_for(study, study.condition(cond)).world_task.core
    wait = task.robot_wait
    steps = _play(core, 12, seed=1)
    assert steps and steps[-1]["t"] == len(steps) - 1
    for s in steps:  # the world is the task's own step with the step's random number
        h, r, e = s["before"]
        assert s["stopped"] == bool(task.near(h, r))
        assert s["executed"] == (wait if s["stopped"] else s["planned"])
        nxt = task.step(h, r, e, s["human_action"], s["executed"], _step_u(core.loop._seed,
                                                                          s["t"]))
        assert list(nxt[:3]) == s["state"] and nxt[3] == s["reward"]
        assert abs(sum(s["belief"]) - 1.0) < 1e-9
    fresh = GameCore(study, cond, seed=5, max_steps=12, steps=[
        {"executed": s["executed"], "stopped": s["stopped"], "human_action": s["human_action"],
         "said": s["said"], "reward": s["reward"], "terminal": s["terminal"],
         "next": s["state"]} for s in steps])
    assert fresh.loop.state == core.loop.state and fresh.loop.t == core.loop.t
    assert fresh.loop.done == core.loop.done
    np.testing.assert_allclose(fresh.loop.belief, core.loop.belief, atol=1e-12)


def test_messages_are_named_in_the_communication_conditions(study):
    core = GameCore(study, "POMDP-based", seed=2, max_steps=20)
    cm = robot_for(study, study.condition("POMDP-based")).comm
    for s in _play(core, 20, seed=3):
        assert (s["message"] is not None) == cm.is_message(s["executed"])
        if s["message"]:
            assert cm.actions[s["executed"]] == s["message"]


def test_bad_inputs_name_the_argument(study):
    core = GameCore(study, "Silent", seed=0, max_steps=3)
    core.plan()
    with pytest.raises(InvalidDataError, match="human_action"):
        core.step(9, None)
    with pytest.raises(InvalidDataError, match="human_action"):
        core.step(True, None)
    with pytest.raises(InvalidDataError, match="said"):
        core.step(0, 7)
    for _ in range(3):
        core.step(0, None)
    with pytest.raises(InvalidDataError, match="episode is over"):
        core.step(0, None)


def test_an_ended_episodes_planner_serves_the_next(study):
    a = GameCore(study, "Silent", seed=0, max_steps=3)
    b = GameCore(study, "Silent", seed=1, max_steps=3)
    assert a.loop.policy.planner is not b.loop.policy.planner
    a.close()
    a.close()  # once only
    c = GameCore(study, "Silent", seed=2, max_steps=3)
    assert c.loop.policy.planner is a.loop.policy.planner
    d = GameCore(study, "Silent", seed=3, max_steps=3)
    assert d.loop.policy.planner not in (a.loop.policy.planner, b.loop.policy.planner)
