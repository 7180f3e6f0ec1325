"""The world (adacorl.sim): closed-loop episodes, the safety stop, simulated humans, human
traces and episode records, checked against the hand-written tiny task of
test_robot_compile and the small kitchen."""

from dataclasses import fields

import numpy as np
import pytest

from adacorl.amm import AgentMarkovModel
from adacorl.domains.kitchen import SharedWorkspace
from adacorl.domains.sandwich import WRAP_RED, WRAP_YELLOW
from adacorl.errors import InvalidConfigError, InvalidDataError, InvalidModelError
from adacorl.planning import DespotConfig, ExactBelief, bounds, solve, tiger
from adacorl.robot import compile
from adacorl.sim import (AmmHuman, EpisodeRecord, IntentHuman, SimHuman, human_traces,
                         load_records, run_episode, save_records)
from adacorl.task import TaskBuilder
from test_robot_compile import (AH, GAMMA, H_ACTS, K, NEAR, SH, dense_pomdp, env_rows,
                                human_rows, posterior_by_paths, robot_rows, task_index,
                                task_reward, tiny_amm, tiny_builder, tiny_task)

CFG = DespotConfig(K=50, time_budget=None, max_trials=30)
STATE_FIELDS = ("human", "robot", "env", "latent")
STEP_FIELDS = ("human_action", "robot_action", "robot_executed", "reward", "safety_stop",
               "belief_reset", "trials", "gap", "decision_s", "reused_tree")


@pytest.fixture(scope="module")
def tiny():
    task, amm = tiny_task(), tiny_amm()
    model = compile(task, amm)
    return task, amm, model, bounds(model, verbose=0)


@pytest.fixture(scope="module")
def tiny_dense(tiny):
    return dense_pomdp(tiny[1])


@pytest.fixture(scope="module")
def kitchen():
    k = SharedWorkspace.small(n_cups=1)
    amm = k.hand_crafted()
    model = compile(k.task, amm)
    return k, amm, model, bounds(model, verbose=0)


def episode(setup, human, seed=0, *, planner_seed=0, **kw):
    """One episode with a fresh trial-capped planner."""
    _, _, model, b = setup
    planner = solve(DespotConfig(K=50, time_budget=None, max_trials=30,
                                 random_state=planner_seed), model, bounds=b)
    return run_episode(model, planner, human, random_state=seed, **kw)


def same_record(a: EpisodeRecord, b: EpisodeRecord, skip=("decision_s",)) -> bool:
    for f in fields(EpisodeRecord):
        if f.name in skip:
            continue
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            if x.shape != y.shape or not np.array_equal(x, y, equal_nan=x.dtype.kind == "f"):
                return False
        elif x != y:
            return False
    return True


def policy_amm(amm: AgentMarkovModel, action_of_state) -> AgentMarkovModel:
    """``amm`` with a deterministic policy: ``action_of_state[s]`` in every latent state."""
    pi = np.zeros_like(amm.pi)
    pi[:, np.arange(amm.n_states), np.asarray(action_of_state)] = 1.0
    return AgentMarkovModel(amm.b_x, amm.T_x, amm.T_s, pi)


# ---------------------------------------------------------------------------- determinism
@pytest.mark.parametrize("interleaved", [True, False])
def test_same_seed_gives_the_same_record(tiny, interleaved):
    amm = tiny[1]
    for seed in (0, 1):
        a = episode(tiny, AmmHuman(amm), seed, interleaved=interleaved, max_steps=20)
        b = episode(tiny, AmmHuman(amm), seed, interleaved=interleaved, max_steps=20)
        assert same_record(a, b)
        assert np.all(np.isfinite(a.decision_s)) and np.all(a.decision_s >= 0)
        assert np.all(a.trials <= 30)
        if not interleaved:
            assert not a.reused_tree.any()
    records = [episode(tiny, AmmHuman(amm), s, interleaved=interleaved, max_steps=20)
               for s in range(4)]
    assert not all(same_record(records[0], r) for r in records[1:])  # the seed matters


def test_interleaving_reuses_trees(tiny):
    recs = [episode(tiny, AmmHuman(tiny[1]), s, max_steps=20) for s in range(3)]
    assert any(r.reused_tree[1:].any() for r in recs)
    assert not any(r.reused_tree[0] for r in recs)  # the first decision is a fresh search


# ---------------------------------------------------------------------------- records
def check_shapes(rec: EpisodeRecord, k: int, max_steps: int):
    n = rec.steps
    assert 1 <= n <= max_steps
    for name in STATE_FIELDS:
        assert getattr(rec, name).shape == (n + 1,), name
    for name in STEP_FIELDS:
        assert getattr(rec, name).shape == (n,), name
    assert rec.belief.shape == (n + 1, k)
    np.testing.assert_allclose(rec.belief.sum(axis=1), 1.0, atol=1e-9)
    assert np.all(rec.belief >= 0)
    assert rec.total_reward == pytest.approx(rec.reward.sum())
    assert rec.safety_stops == rec.safety_stop.sum()


def test_record_shapes_and_totals(tiny):
    task = tiny[0]
    for seed in range(4):
        rec = episode(tiny, AmmHuman(tiny[1]), seed, max_steps=25)
        check_shapes(rec, K, 25)
        assert rec.discounted_return == pytest.approx(
            np.sum(rec.reward * GAMMA ** np.arange(rec.steps)))
        assert rec.done == bool(task.terminal[rec.env[-1]])
        assert not task.terminal[rec.env[:-1]].any()  # an episode ends at terminal progress
        if not rec.done:
            assert rec.steps == 25


def test_max_steps_defaults_to_the_horizon(tiny):
    rec = episode(tiny, AmmHuman(tiny[1]), 1)
    assert rec.steps <= tiny[0].horizon == 30
    recs = [episode(tiny, AmmHuman(tiny[1]), s) for s in range(6)]
    assert all(r.steps == 30 for r in recs if not r.done)
    assert any(not r.done for r in recs) and any(r.done for r in recs)


def test_every_step_follows_the_tasks_dynamics_and_reward(tiny):
    """Each recorded step has positive probability under the hand-written task with the
    executed robot action, and its reward is the task's reward of that step."""
    for seed in range(6):
        rec = episode(tiny, AmmHuman(tiny[1]), seed, max_steps=25)
        for t in range(rec.steps):
            h, r, e = int(rec.human[t]), int(rec.robot[t]), int(rec.env[t])
            h2, r2, e2 = int(rec.human[t + 1]), int(rec.robot[t + 1]), int(rec.env[t + 1])
            ah, ar = int(rec.human_action[t]), int(rec.robot_executed[t])
            p = sum(ph * pr * pe
                    for hn, ph, eh in human_rows(h, ah) if hn == h2
                    for rn, pr, er in robot_rows(h, r, ar) if rn == r2
                    for en, pe in env_rows(e, eh, er) if en == e2)
            assert p > 0, (seed, t)
            assert rec.reward[t] == pytest.approx(task_reward(h, r, e, ah, ar, e2))


@pytest.fixture(scope="module")
def tiny_world_stop():
    """The tiny task with ``safety(halt=False)``: the model lets the robot move within the
    radius, only the world's stop holds it."""
    task, amm = tiny_task(halt=False), tiny_amm()
    model = compile(task, amm)
    return task, amm, model, bounds(model, verbose=0)


@pytest.mark.parametrize("halt", [True, False])
def test_the_belief_is_bayes_over_the_executed_actions(tiny, tiny_world_stop, halt):
    """Recorded beliefs equal the posterior over x_H by enumerating latent paths with the
    actions the robot executed (its no-op under the safety stop), and ExactBelief's. Without
    the model's halt a stopped robot differs from what was planned: updating with the planned
    action would make the observation impossible."""
    setup = tiny if halt else tiny_world_stop
    task, amm, model, _ = setup
    T, _ = dense_pomdp(amm, halt=halt)
    differ = 0
    for seed in range(8):
        rec = episode(setup, AmmHuman(amm), seed, max_steps=9)
        assert not rec.belief_reset.any()
        obs = [task_index(int(h), int(r), int(e)) for h, r, e in
               zip(rec.human, rec.robot, rec.env)]
        np.testing.assert_allclose(rec.belief[0], amm.b_x, atol=1e-12)
        b = ExactBelief(model, observed=obs[0], probs=amm.b_x)
        for t in range(rec.steps):
            acts = [int(a) for a in rec.robot_executed[:t + 1]]
            want = posterior_by_paths(T, amm.b_x, obs[:t + 2], acts)
            np.testing.assert_allclose(rec.belief[t + 1], want, atol=1e-9)
            b.update(acts[-1], obs[t + 1])
            np.testing.assert_allclose(rec.belief[t + 1], b.probs, atol=1e-12)
        differ += int((rec.robot_action != rec.robot_executed).sum())
        check_stop(task, rec)
    if not halt:
        assert differ > 0  # stopped steps where the plan was another action


def test_the_simulated_amm_human_acts_as_its_model_allows(kitchen):
    """The hand-crafted kitchen AMM has zeros: every recorded action and latent change must
    have positive probability under it."""
    k, amm, model, _ = kitchen
    pi, Tx = amm.pi, amm.T_x_full()
    for seed in range(3):
        rec = episode(kitchen, AmmHuman(amm), seed, max_steps=40)
        for t in range(rec.steps):
            x, s, a = rec.latent[t], rec.human[t], rec.human_action[t]
            assert pi[x, s, a] > 0
            assert Tx[x, s, a, rec.latent[t + 1]] > 0
        assert rec.latent[0] == 0  # b_x: fetch
    tr = human_traces(k.task, AmmHuman(amm), 4, length=300, seed=0)
    changes = 0
    for i in range(4):
        s = tr.s[tr.offsets[i]:tr.offsets[i + 1]]
        a = tr.a[tr.offsets[i]:tr.offsets[i + 1]]
        x = tr.x[tr.offsets[i]:tr.offsets[i + 1]]
        assert np.all(pi[x, s, a] > 0)
        assert np.all(Tx[x[:-1], s[:-1], a[:-1], x[1:]] > 0)
        changes += int((x[1:] != x[:-1]).sum())
    assert changes > 20


# ---------------------------------------------------------------------------- safety stop
def check_stop(task, rec, safety_stop=True):
    near = task.safety[rec.human[:-1], rec.robot[:-1]]
    if safety_stop:
        np.testing.assert_array_equal(rec.safety_stop, near)
        stop = rec.safety_stop
        assert np.all(rec.robot_executed[stop] == task.robot_wait)
        np.testing.assert_array_equal(rec.robot_executed[~stop], rec.robot_action[~stop])
    else:
        assert not rec.safety_stop.any()
        np.testing.assert_array_equal(rec.robot_executed, rec.robot_action)
    # Within the radius the robot does not move (the world stops it; with halt the task too).
    if safety_stop or task.spec["safety"]["halt"]:
        np.testing.assert_array_equal(rec.robot[1:][near], rec.robot[:-1][near])
    return int(near.sum())


def test_safety_stop_holds_exactly_within_the_radius(tiny):
    task = tiny[0]
    assert {tuple(v) for v in np.argwhere(task.safety)} == NEAR
    stops = sum(check_stop(task, episode(tiny, AmmHuman(tiny[1]), s, max_steps=25))
                for s in range(8))
    assert stops > 0


@pytest.mark.parametrize("halt", [True, False])
def test_without_the_world_stop_the_plan_is_executed(tiny, tiny_world_stop, halt):
    setup = tiny if halt else tiny_world_stop
    task = setup[0]
    recs = [episode(setup, AmmHuman(setup[1]), s, max_steps=25, safety_stop=False)
            for s in range(8)]
    assert sum(check_stop(task, r, safety_stop=False) for r in recs) > 0
    if not halt:  # nothing holds the robot: it moves within the radius
        moved = [np.any((r.robot[1:] != r.robot[:-1]) & task.safety[r.human[:-1], r.robot[:-1]])
                 for r in recs]
        assert any(moved)


def kitchen_policy(k, toward):
    """Per cell of the kitchen's 3 x 4 grid, the action of a human that walks down (away
    from the table) or to the first station and works there."""
    acts = []
    for s in range(k.human.n_states):
        row, col = divmod(s, k.human.width)
        if toward == "away":
            acts.append(H_DOWN)
        else:
            acts.append(H_UP if row > 0 else (H_LEFT if col > 0 else H_INTERACT))
    return acts


H_UP, H_DOWN, H_LEFT, H_RIGHT, H_INTERACT = range(5)


def test_a_human_that_stays_away_causes_no_stop(kitchen):
    k, amm, _, _ = kitchen
    task = k.task
    away = AmmHuman(policy_amm(amm, kitchen_policy(k, "away")))
    over = 0
    for seed in range(3):
        rec = episode(kitchen, away, seed, max_steps=40)
        check_stop(task, rec)
        assert not rec.safety_stop.any()
        assert rec.done  # the robot pours undisturbed
        over += int(task.safety[:, rec.robot].any(axis=0).sum())
    assert over > 0  # the robot did work where a human at the station would have stopped it


def test_a_human_at_the_station_stops_the_robot(kitchen):
    k, amm, _, _ = kitchen
    sitter = AmmHuman(policy_amm(amm, kitchen_policy(k, "station")))
    rec = episode(kitchen, sitter, 0, max_steps=30)
    assert check_stop(k.task, rec) > 0 and rec.safety_stops > 0
    assert not rec.done


def test_belief_resets_when_the_human_does_what_the_model_rules_out():
    """The robot's AMM never stays; a human who stays at c1 raises "help", which the model
    cannot explain: the belief resets to uniform at the observed state."""
    task = tiny_task()
    rng = np.random.default_rng(3)
    pi = rng.dirichlet(np.ones(AH - 1), size=(K, SH))
    pi = np.concatenate([pi, np.zeros((K, SH, 1))], axis=2)  # pi(stay) = 0
    base = tiny_amm()
    model_amm = AgentMarkovModel(base.b_x, base.T_x, base.T_s, pi)
    model = compile(task, model_amm)
    setup = (task, model_amm, model, bounds(model, verbose=0))
    to_c1 = [H_ACTS.index("right"), H_ACTS.index("stay"), H_ACTS.index("left")]
    human = AmmHuman(policy_amm(base, to_c1))
    resets = 0
    for seed in range(4):
        rec = episode(setup, human, seed, max_steps=25)
        check_shapes(rec, K, 25)
        for t in np.flatnonzero(rec.belief_reset):
            np.testing.assert_allclose(rec.belief[t + 1], np.full(K, 1.0 / K))
            resets += 1
    assert resets > 0


# ---------------------------------------------------------------------------- humans, traces
def activity_counts(traces, landmark):
    """(intent, steps at its landmark) for every complete run of one intent."""
    out = []
    for i in range(len(traces.offsets) - 1):
        s = traces.s[traces.offsets[i]:traces.offsets[i + 1]]
        x = traces.x[traces.offsets[i]:traces.offsets[i + 1]]
        cut = np.flatnonzero(np.diff(x) != 0) + 1
        for a, b in zip(np.r_[0, cut][:-1], cut):  # the last run may be cut off
            out.append((int(x[a]), int((s[a:b] == landmark[x[a]]).sum())))
    return out


def test_intent_human_works_within_its_interval(kitchen):
    k = kitchen[0]
    lm = k.human.station_states
    dur = np.array(k.human.durations)
    tr = human_traces(k.task, k.ground_truth(), 20, length=400,
                      finish_after=k.human.n_sandwiches, seed=1)
    runs = activity_counts(tr, lm)
    assert len(runs) > 150
    for x in range(k.human.n_latent):
        c = np.array([n for xi, n in runs if xi == x])
        assert c.size > 10
        assert c.min() >= dur[x, 0] and c.max() <= dur[x, 1], (x, c.min(), c.max())
    # Uniform over [lo, hi], both ends included: the most common interval shows every value.
    groups = {}
    for xi, n in runs:
        groups.setdefault(tuple(dur[xi]), []).append(n)
    (lo, hi), counts = max(groups.items(), key=lambda kv: len(kv[1]))
    assert len(counts) > 15 * (hi - lo + 1)
    assert set(counts) == set(range(lo, hi + 1))
    # finish_after: a trace stops right after the last counted activity (a wrap)
    assert np.all(np.diff(tr.offsets) < 400)
    assert np.all(np.isin(tr.x[tr.offsets[1:] - 1], [WRAP_RED, WRAP_YELLOW]))


def test_amm_human_stays_are_geometric(kitchen):
    k, amm = kitchen[0], kitchen[1]
    lm = k.human.station_states
    dur = np.array(k.human.durations)
    tr = human_traces(k.task, AmmHuman(amm), 30, length=400, seed=2)
    runs = activity_counts(tr, lm)
    c_all = np.array([n for _, n in runs])
    hi = np.array([dur[x, 1] for x, _ in runs])
    lo = np.array([dur[x, 0] for x, _ in runs])
    assert (c_all > hi).sum() > 10 and (c_all < lo).sum() > 10  # Markovian: unbounded stays
    assert (c_all == 1).any()
    for x in range(k.human.n_latent):
        c = np.array([n for xi, n in runs if xi == x])
        mean = dur[x].mean()  # geometric stay with the interval's mean
        sd = np.sqrt(mean * (mean - 1))
        assert abs(c.mean() - mean) < 4 * sd / np.sqrt(c.size), (x, c.mean(), mean)


def test_human_traces_are_reproducible_per_trace(kitchen):
    k = kitchen[0]
    a = human_traces(k.task, k.ground_truth(), 3, length=300, seed=9)
    b = human_traces(k.task, k.ground_truth(), 5, length=300, seed=9)
    c = human_traces(k.task, k.ground_truth(), 3, length=300, seed=10)
    for i in range(3):
        sl_a = slice(a.offsets[i], a.offsets[i + 1])
        sl_b = slice(b.offsets[i], b.offsets[i + 1])
        np.testing.assert_array_equal(a.s[sl_a], b.s[sl_b])
        np.testing.assert_array_equal(a.a[sl_a], b.a[sl_b])
        np.testing.assert_array_equal(a.x[sl_a], b.x[sl_b])
    assert not np.array_equal(a.s, c.s)


def test_human_traces_follow_the_human_factor(kitchen):
    k = kitchen[0]
    tr = human_traces(k.task, AmmHuman(kitchen[1]), 5, length=100, seed=4)
    T_H = k.task.human_T_s()
    for i in range(5):
        s = tr.s[tr.offsets[i]:tr.offsets[i + 1]]
        a = tr.a[tr.offsets[i]:tr.offsets[i + 1]]
        assert np.all(T_H[s[:-1], a[:-1], s[1:]] > 0)


def test_simulated_humans_report_their_sizes(kitchen):
    k, amm = kitchen[0], kitchen[1]
    h = AmmHuman(amm)
    assert isinstance(h, SimHuman) and h.kind == "amm"
    assert h.sizes == (amm.n_latent, amm.n_states, amm.n_actions)
    gt = k.ground_truth()
    assert gt.kind == "intent" and gt.sizes == (5, 12, 5)


def test_world_with_g_maps_the_task_to_the_humans_states():
    """A two-state AMM (away / at c1 or c2) acting through g, planned with the same g."""
    task = tiny_task()
    amm2 = tiny_amm(5, n_states=2)
    g = np.array([0, 1, 1]).reshape(1, SH, 1)
    model = compile(task, amm2, g=g)
    setup = (task, amm2, model, bounds(model, verbose=0))
    rec = episode(setup, AmmHuman(amm2), 0, max_steps=15, g=g)
    check_shapes(rec, K, 15)
    assert not rec.belief_reset.any()
    with pytest.raises(InvalidModelError, match="give g"):
        episode(setup, AmmHuman(amm2), 0, max_steps=5)


# ---------------------------------------------------------------------------- files
def test_save_and_load_round_trip(tiny, tmp_path):
    recs = [episode(tiny, AmmHuman(tiny[1]), s, max_steps=12, meta={"seed": s, "who": "amm"})
            for s in range(3)]
    path = save_records(recs, tmp_path / "episodes.parquet")
    assert path.exists()
    back = load_records(path)
    assert len(back) == 3
    for r, b in zip(recs, back):
        assert same_record(r, b, skip=())
        assert b.meta == r.meta and b.steps == r.steps
    table = recs[0].to_table()
    assert table.num_rows == recs[0].steps + 1


def test_files_that_are_not_episodes(tiny, tmp_path):
    bad = tmp_path / "bad.parquet"
    bad.write_text("not parquet")
    with pytest.raises(InvalidDataError, match="bad.parquet"):
        load_records(bad)
    with pytest.raises(InvalidDataError, match="records"):
        save_records([], tmp_path / "none.parquet")
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table({"x": [1, 2]}), tmp_path / "other.parquet")
    with pytest.raises(InvalidDataError, match="not an adacorl episode file"):
        load_records(tmp_path / "other.parquet")


def test_meta_cannot_overwrite_the_episodes_own_values(tiny, tmp_path):
    rec = episode(tiny, AmmHuman(tiny[1]), 0, max_steps=3, meta={"done": "no"})
    with pytest.raises(InvalidDataError, match="meta: key 'done'"):
        save_records([rec], tmp_path / "x.parquet")


# ---------------------------------------------------------------------------- bad inputs
def test_planner_built_for_another_model(tiny):
    task, amm, model, b = tiny
    other = compile(task, amm)  # equal, but another model
    planner = solve(CFG, other)
    with pytest.raises(InvalidDataError, match="^planner: plans on another model"):
        run_episode(model, planner, AmmHuman(amm), max_steps=3)


def test_human_with_the_wrong_action_count(tiny):
    bad = AmmHuman(tiny_amm(n_actions=AH + 1))
    with pytest.raises(InvalidModelError, match=r"^human: the simulated human has 4 actions"):
        episode(tiny, bad, max_steps=3)
    with pytest.raises(InvalidModelError, match=r"^human: the simulated human has 4 actions"):
        human_traces(tiny[0], bad, 2, length=3)


def test_human_with_the_wrong_state_count(tiny):
    with pytest.raises(InvalidModelError, match=r"^human: .*observes 4 states.*give g"):
        episode(tiny, AmmHuman(tiny_amm(n_states=SH + 1)), max_steps=3)


@pytest.mark.parametrize("steps", [0, -2, 2.5])
def test_bad_max_steps(tiny, steps):
    with pytest.raises(InvalidConfigError, match="^max_steps"):
        episode(tiny, AmmHuman(tiny[1]), max_steps=steps)


def test_max_steps_needed_without_a_horizon(tiny):
    spec = tiny_builder().spec
    spec.pop("horizon")
    model = compile(TaskBuilder.from_spec(spec).build(), tiny[1])
    with pytest.raises(InvalidConfigError, match="^max_steps: the task has no horizon"):
        run_episode(model, solve(CFG, model), AmmHuman(tiny[1]))


def test_wrong_argument_types(tiny):
    task, amm, model, b = tiny
    planner = solve(CFG, model, bounds=b)
    with pytest.raises(InvalidModelError, match="^model: expected a RobotPomdp"):
        run_episode(tiger(), planner, AmmHuman(amm), max_steps=3)
    with pytest.raises(InvalidConfigError, match="^planner: expected a Planner"):
        run_episode(model, planner._inner, AmmHuman(amm), max_steps=3)
    with pytest.raises(InvalidModelError, match="^human: expected a SimHuman"):
        run_episode(model, planner, amm, max_steps=3)
    with pytest.raises(InvalidModelError, match="^model: expected an AgentMarkovModel"):
        AmmHuman(model)
    with pytest.raises(InvalidModelError, match="^task: expected an adacorl.task.Task"):
        human_traces(task.core, AmmHuman(amm), 2, length=3)
    with pytest.raises(InvalidConfigError, match="^n_traces"):
        human_traces(task, AmmHuman(amm), 0, length=3)
    with pytest.raises(InvalidConfigError, match="^length"):
        human_traces(task, AmmHuman(amm), 2, length=0)


@pytest.mark.parametrize("g, match", [
    (np.zeros(3, dtype=int), r"^g: expected shape"),
    (np.full((1, SH, 1), 0.5), r"^g: expected integer"),
    (-np.ones((1, SH, 1), dtype=int), r"^g: entry \(0, 0, 0\) is -1"),
    (np.zeros((2, SH, 1), dtype=int), r"^g: shape"),
    (np.full((1, SH, 1), 3), r"^g: entry 0 maps to observed state 3"),
])
def test_bad_g_in_the_world(tiny, g, match):
    with pytest.raises(InvalidModelError, match=match):
        episode(tiny, AmmHuman(tiny[1]), max_steps=3, g=g)
    with pytest.raises(InvalidModelError, match=match):
        human_traces(tiny[0], AmmHuman(tiny[1]), 2, length=3, g=g)


def test_intent_human_validation(tiny):
    pi = tiny[1].pi
    ok = dict(pi=pi, b_x=[1.0, 0.0], landmark=[0, 2], duration=[[1, 2], [2, 3]],
              next=[[0.0, 1.0], [1.0, 0.0]])
    assert IntentHuman(**ok).sizes == (K, SH, AH)
    for key, value, match in [
        ("landmark", [0, SH], r"^landmark: intent 1's landmark 3 is outside 0..3"),
        ("landmark", [0.0, 2.0], r"^landmark: expected 2 state indices"),
        ("duration", [[2, 1], [1, 2]], r"^duration: "),
        ("duration", [[0, 1], [1, 2]], r"^duration: "),
        ("next", [[0.5, 0.4], [1.0, 0.0]], r"^next: row \(0,\) sums to 0.9"),
        ("b_x", [1.0, 0.0, 0.0], r"^b_x: expected shape \(2\)"),
        ("counts", [True], r"^counts: expected shape \(2,\)"),
    ]:
        with pytest.raises(InvalidModelError, match=match):
            IntentHuman(**{**ok, key: value})


def test_intent_human_in_the_world(kitchen):
    k = kitchen[0]
    rec = episode(kitchen, k.ground_truth(), 3, max_steps=60)
    check_shapes(rec, 5, 60)
    check_stop(k.task, rec)
    assert rec.latent[0] == 0 and set(rec.latent.tolist()) <= set(range(5))
    assert not rec.belief_reset.any()  # the AMM's softmax policy explains every action
