"""The one closed loop (adacorl.sim.Loop / run, issue 28): an external teammate driven from
Python one step at a time (and every bad push refused with an error naming the argument),
a replayed trace reproducing a recorded episode, scripted and external robots, the record's
optional columns, and the new-teammate recipe of docs/architecture.md."""

import numpy as np
import pytest

from adacorl.domains.kitchen import SharedWorkspace
from adacorl.errors import InvalidConfigError, InvalidDataError, InvalidModelError
from adacorl.planning import DespotConfig, bounds, solve, tiger
from adacorl.robot import compile
from adacorl.sim import (AmmHuman, DespotPolicy, EpisodeRecord, ExternalPolicy,
                         ExternalTeammate, Loop, ReplayedTrace, ScriptedPolicy,
                         StepOutcome, load_records, run, save_records)


@pytest.fixture(scope="module")
def kitchen():
    k = SharedWorkspace.small(n_cups=1)
    amm = k.hand_crafted()
    model = compile(k.task, amm)
    return k, amm, model, bounds(model, verbose=0)


def planner(setup, seed=0):
    _, _, model, b = setup
    return solve(DespotConfig(K=50, time_budget=None, max_trials=20, random_state=seed), model,
                 bounds=b)


def test_an_external_teammate_plays_a_whole_episode(kitchen):
    """A person pushes each action; the loop plans first, then executes both."""
    k, _, model, _ = kitchen
    lp = Loop(model, DespotPolicy(planner(kitchen)), ExternalTeammate(), max_steps=40,
              random_state=3)
    stay = k.task.human.actions.index("interact")
    rng = np.random.default_rng(0)
    pushed, said = [], []
    while not lp.done:
        assert lp.pending_action is None
        a_r = lp.plan()
        assert lp.pending_action == a_r and lp.plan() == a_r  # planned once
        assert lp.human_view == lp.state[0]  # the human acts on s_H here (g = identity)
        a_h = int(rng.integers(k.task.n_actions[0])) if lp.t % 3 else stay
        s = int(rng.integers(k.human.n_latent)) if lp.t % 5 == 0 else None
        before = lp.state
        out = lp.step(human_action=a_h, said=s)
        assert isinstance(out, StepOutcome) and out.human_action == a_h and out.said == s
        assert out.executed == (k.task.robot_wait if out.stopped else a_r)
        assert out.message is None  # the silent robot says nothing
        hs, rs, es, p, _ = k.task.core.successors(*before, a_h, out.executed)
        assert tuple(lp.state) in {(int(a), int(b), int(c))
                                   for a, b, c, q in zip(hs, rs, es, p) if q > 0}
        pushed.append(a_h)
        said.append(-1 if s is None else s)
    rec = lp.record()
    assert rec.steps == lp.t == len(pushed)
    assert rec.human_action.tolist() == pushed and rec.said.tolist() == said
    assert (rec.latent == -1).all()  # a person's intent is not known to the loop
    assert np.allclose(rec.belief.sum(axis=1), 1.0)
    # Step after the end: refused, nothing changes.
    with pytest.raises(InvalidDataError, match="^step: the episode is over"):
        lp.step(human_action=0)
    with pytest.raises(InvalidDataError, match="^plan: the episode is over"):
        lp.plan()
    assert lp.record().steps == rec.steps


def test_bad_pushes_are_refused_and_change_nothing(kitchen):
    k, _, model, _ = kitchen
    lp = Loop(model, DespotPolicy(planner(kitchen)), ExternalTeammate(), max_steps=5)
    n_h, K = k.task.n_actions[0], k.human.n_latent
    state = lp.state
    for kw, match in [({}, "^human_action: an external teammate's step needs human_action"),
                      ({"human_action": -1}, "^human_action: must be >= 0, got -1"),
                      ({"human_action": n_h}, f"^human_action: {n_h} is outside 0..{n_h}"),
                      ({"human_action": 1.5}, "^human_action: expected an integer, got 1.5"),
                      ({"human_action": "left"}, "^human_action: expected an integer"),
                      ({"human_action": 0, "said": K}, f"^said: intent {K} is outside 0..{K}"),
                      ({"said": 0}, "^said: comes with human_action"),
                      ({"human_action": 0, "robot_action": 0}, "^robot_action: the robot's "
                       "policy chooses its actions")]:
        with pytest.raises(InvalidDataError, match=match):
            lp.step(**kw)
        assert lp.state == state and lp.t == 0
    lp.step(human_action=0)
    assert lp.t == 1


def test_only_an_external_teammate_takes_actions(kitchen):
    k, amm, model, _ = kitchen
    lp = Loop(model, DespotPolicy(planner(kitchen)), k.ground_truth(), max_steps=3)
    with pytest.raises(InvalidDataError, match="^human_action: the simulated teammate chooses "
                       "its own actions"):
        lp.step(human_action=0)
    assert lp.step().human_action is not None


def test_a_replayed_trace_reproduces_its_episode(kitchen):
    """Replaying the human side of a recorded episode with the same robot (planner seed)
    and world seed gives the same states, actions and rewards: the kitchen's factors are
    deterministic given both actions, so the task's draws do not matter."""
    k, _, model, _ = kitchen
    rec = run(model, DespotPolicy(planner(kitchen, 4)), k.ground_truth(), max_steps=50,
              random_state=9)
    replay = run(model, DespotPolicy(planner(kitchen, 4)), ReplayedTrace.from_record(rec),
                 max_steps=rec.steps, random_state=9)
    for f in ("human", "robot", "env", "latent", "human_action", "robot_action",
              "robot_executed", "reward", "said", "safety_stop"):
        assert np.array_equal(getattr(replay, f), getattr(rec, f)), f
    assert np.allclose(replay.belief, rec.belief)
    # A trace shorter than the episode is refused when it runs out.
    short = ReplayedTrace(rec.human_action[:2])
    with pytest.raises(InvalidDataError, match="^trace: ends after 2 steps"):
        run(model, DespotPolicy(planner(kitchen)), short, max_steps=5, random_state=9)
    for bad, match in [(dict(actions=[]), "^actions: the trace holds no steps"),
                       (dict(actions=[0, -1]), "^actions: entry 1 is -1"),
                       (dict(actions=[0, 1], said=[0]), "^said: has 1 entries"),
                       (dict(actions=[0.5]), "^actions: expected a 1-d array of integers")]:
        with pytest.raises(InvalidDataError, match=match):
            ReplayedTrace(**bad)


def test_scripted_and_external_robots(kitchen):
    k, amm, model, _ = kitchen
    wait = k.task.robot_wait
    rec = run(model, ScriptedPolicy([wait] * 4), AmmHuman(amm), max_steps=4)
    assert rec.robot_action.tolist() == [wait] * 4 and rec.trials.tolist() == [0] * 4
    with pytest.raises(InvalidDataError, match="^actions: the script ends after 2 steps"):
        run(model, ScriptedPolicy([wait] * 2), AmmHuman(amm), max_steps=4)
    # A bare task with both sides given from outside (the PettingZoo environment).
    lp = Loop(k.task, ExternalPolicy(), ExternalTeammate(), max_steps=3)
    with pytest.raises(InvalidDataError, match="^robot_action: an external robot's step"):
        lp.step(human_action=0)
    out = lp.step(human_action=0, robot_action=wait)
    assert out.executed == wait and lp.belief is None
    rec = lp.record()
    assert rec.belief.shape == (2, 0)


def test_wrong_pairings_are_refused(kitchen):
    k, amm, model, _ = kitchen
    with pytest.raises(InvalidModelError, match="^model: a teammate acts in a task"):
        Loop(tiger(), DespotPolicy(planner(kitchen)), AmmHuman(amm))
    with pytest.raises(InvalidModelError, match="^teammate: a task is stepped with a teammate"):
        Loop(k.task, ExternalPolicy(), None)
    with pytest.raises(InvalidModelError, match="^teammate: expected a teammate"):
        Loop(model, DespotPolicy(planner(kitchen)), amm)
    with pytest.raises(InvalidConfigError, match="^policy: expected a policy"):
        Loop(model, "despot", AmmHuman(amm))
    with pytest.raises(InvalidModelError, match="^model: an R-DESPOT robot needs the loop's "
                       "robot POMDP"):
        Loop(k.task, DespotPolicy(planner(kitchen)), AmmHuman(amm))
    with pytest.raises(InvalidConfigError, match="^random_state"):
        Loop(model, DespotPolicy(planner(kitchen)), AmmHuman(amm), random_state=-1)


def test_records_carry_optional_step_columns(kitchen, tmp_path):
    k, amm, model, _ = kitchen
    rec = run(model, DespotPolicy(planner(kitchen)), AmmHuman(amm), max_steps=6, meta={"a": 1})
    value = np.linspace(0, 1, rec.steps)
    rec2 = rec.with_columns(value_ask=value)
    back = load_records(save_records([rec2], tmp_path / "r.parquet"))[0]
    assert np.allclose(back.columns["value_ask"], value) and back.meta == {"a": 1}
    with pytest.raises(InvalidDataError, match=r"^columns\['v'\]: expected 6 values"):
        rec.with_columns(v=np.zeros(3))
    with pytest.raises(InvalidDataError, match="^columns: 'reward' is one of the record's"):
        rec.with_columns(reward=np.zeros(rec.steps))


class KeepsLeft:
    """A toy teammate written in Python, as the "A new teammate" recipe says: it decides
    on the observable state the loop shows it (here: walk left, then work where it is)."""

    def __init__(self, task):
        self.left = task.human.actions.index("left")
        self.work = task.human.actions.index("interact")
        self.column = [int(name.split("c")[1]) for name in task.human.states]

    def act(self, s_a: int) -> int:
        return self.left if self.column[s_a] > 0 else self.work


def test_the_new_teammate_recipe(kitchen):
    """docs/architecture.md, "A new teammate": a Python teammate drives the loop through
    ExternalTeammate with ``loop.human_view``, and its episode is a record like any other."""
    k, _, model, _ = kitchen
    mate = KeepsLeft(k.task)
    lp = Loop(model, DespotPolicy(planner(kitchen)), ExternalTeammate(), max_steps=25,
              random_state=1)
    while not lp.done:
        lp.plan()
        lp.step(human_action=mate.act(lp.human_view))
    rec = lp.record()
    assert isinstance(rec, EpisodeRecord) and rec.steps == lp.t
    assert rec.human_action.tolist() == [mate.act(int(h)) for h in rec.human[:-1]]
    cols = [mate.column[int(h)] for h in rec.human]
    assert all(b <= a for a, b in zip(cols, cols[1:]))  # it only ever moves left
