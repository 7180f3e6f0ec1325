"""Communication (thesis Ch. 6): Eq. 6.1, the joint POMDP's rows and rewards against the
spec, compliance, the Bayes update after ask/answer, the hand-crafted rules, bad specs,
and Table 6.1 on a tiny kitchen."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from adacorl import _core
from adacorl.comm import Ask, Command, CommSpec, CostModel, Inform, Responses, message_cost
from adacorl.comm.compile import BROKEN, NONE
from adacorl.comm.policies import _choose
from adacorl.domains.kitchen import STATION_NAMES, SharedWorkspace
from adacorl.errors import InvalidModelError
from adacorl.planning import ExactBelief, bounds

H = 3  # a short interruption interval keeps the tiny model small


@pytest.fixture(scope="module")
def tiny():
    k = SharedWorkspace.small(joints=(4, 3, 1), n_cups=2, pour_steps=2, refill_steps=1)
    spec = k.comm_spec(p_command=0.7, p_inform=0.6, cost=CostModel(h=H))
    return k, k.compile_comm(k.hand_crafted(), spec)


def test_eq_6_1_by_hand():
    c = CostModel(rho_a=1.0, rho_b=15.0, h=10, per_type={"ask": (2.0, 4.0)})
    assert message_cost(c, "inform", 0) == pytest.approx(-15.0)
    assert message_cost(c, "inform", 5) == pytest.approx(-math.sqrt(15.0))
    assert message_cost(c, "command", 10) == pytest.approx(-1.0)
    assert message_cost(c, "command", 40) == pytest.approx(-1.0)
    assert message_cost(c, "ask", 0) == pytest.approx(-8.0)
    assert message_cost(c, "ask", 5) == pytest.approx(-2.0 * 2.0)


def _state(cm, h, r, e_base, slot, t, x):
    e = e_base * cm.n_comm + cm.slots.index(slot) * (cm.h + 1) + t
    return cm.task.core.join(h, r, e) * cm.human.n_latent + x


def _rc(cm, state):
    obs = state // cm.human.n_latent
    return cm.comm_state(cm.task.split(obs)[2])


def test_rows_sum_to_one_and_messages_follow_the_spec(tiny):
    k, cm = tiny
    m = cm.pomdp
    rng = np.random.default_rng(0)
    wait = cm.task.robot_wait
    for _ in range(200):
        s = int(rng.integers(m.num_states))
        if m.is_terminal(s):
            continue
        for a in range(m.num_actions):
            nxt, p = m.transitions(s, a)
            assert p.sum() == pytest.approx(1.0, abs=1e-12)
        slot, t = _rc(cm, s)
        for i, msg in enumerate(cm.spec.messages):
            a = cm.message_action(msg.name)
            nxt, p = m.transitions(s, a)
            assert {_rc(cm, int(n)) for n in nxt} == {(msg.name, 0)}
            # The message costs Eq. 6.1 at the time since the last one (the arm waits).
            assert m.reward(s, a) - m.reward(s, wait) == pytest.approx(
                message_cost(cm.spec.cost, msg.kind, t), abs=1e-9)
        nxt, _ = m.transitions(s, wait)
        for n in nxt:
            slot2, t2 = _rc(cm, int(n))
            assert t2 == min(t + 1, H) and slot2 == slot  # waiting ages the message


def test_an_inform_is_kept_or_broken_by_the_pours(tiny):
    k, cm = tiny
    m = cm.pomdp
    task = cm.task
    use = task.robot.action_index["use"]
    last = [r for r, n in enumerate(task.robot.states) if n.startswith("pour_cup1@")][-1]
    other = [r for r, n in enumerate(task.robot.states) if n.startswith("pour_cup2@")][-1]
    e0 = k.task.environment.state_index["-|pitcher=1"]
    far = k.task.human.state_index["r2c3"]
    keep = _state(cm, far, last, e0, "inform_cup1", 1, 0)
    nxt, p = m.transitions(keep, use)
    assert {_rc(cm, int(n))[0] for n in nxt} == {NONE}
    cost = cm.spec.cost
    # Kept: the cup's reward and the commitment reward (beside -1 a step).
    assert m.reward(keep, use) == pytest.approx(-1.0 + k.cup_reward + cost.commitment_reward)
    broken = _state(cm, far, other, e0, "inform_cup1", 1, 0)
    nxt, _ = m.transitions(broken, use)
    assert {_rc(cm, int(n))[0] for n in nxt} == {BROKEN}
    assert m.reward(broken, use) == pytest.approx(-1.0 + k.cup_reward + cost.commitment_penalty)


def test_compliance_changes_the_next_intent_as_specified(tiny):
    k, cm = tiny
    T0 = cm.interim.T_x_full()
    T = cm.human.T_x_full()
    C = cm.n_contexts
    pantry = int(k.human.station_states[0])
    fetch, ketchup, mustard = 0, 1, 2
    ctx = cm.contexts.index("command:command_cook_mustard")
    a = 4  # interact
    base = T0[fetch, pantry, a]
    row = T[fetch, pantry * C + ctx, a]
    leave = 1.0 - base[fetch]
    assert row[fetch] == pytest.approx(base[fetch])
    assert row[mustard] == pytest.approx(0.3 * base[mustard] + 0.7 * leave)
    assert row[ketchup] == pytest.approx(0.3 * base[ketchup])
    # Away from the pantry the command changes nothing.
    cell = int(k.human.station_states[3])
    assert np.allclose(T[fetch, cell * C + ctx], T0[fetch, cell])
    # An inform whose avoided stations leave the human no other choice changes nothing.
    ictx = cm.contexts.index("inform:inform_cup1")
    assert np.allclose(T[fetch, pantry * C + ictx], T0[fetch, pantry])
    # Cup 3 is blocked by the mustard station, not the ketchup one: after "I am going to
    # pour at cup 3" the human heads for ketchup with the compliance's extra mass.
    k3 = SharedWorkspace.small(joints=(4, 3, 1), n_cups=3, pour_steps=2, refill_steps=1)
    cm3 = k3.compile_comm(k3.hand_crafted(), k3.comm_spec(p_inform=0.6, cost=CostModel(h=H)))
    T3, T30, C3 = cm3.human.T_x_full(), cm3.interim.T_x_full(), cm3.n_contexts
    ictx = cm3.contexts.index("inform:inform_cup3")
    row, base = T3[fetch, pantry * C3 + ictx, a], T30[fetch, pantry, a]
    assert "cook_mustard" in k3.cup_blockers(3) and "cook_ketchup" not in k3.cup_blockers(3)
    assert row[mustard] == pytest.approx(0.4 * base[mustard])
    assert row[ketchup] == pytest.approx(base[ketchup] + 0.6 * base[mustard])
    assert row.sum() == pytest.approx(1.0)
    # No message: the interim model.
    assert np.allclose(T[:, pantry * C + 0], T0[:, pantry])


def test_belief_after_ask_and_answer_is_bayes(tiny):
    k, cm = tiny
    m = cm.pomdp
    K = cm.human.n_latent
    b = ExactBelief(m, seed=0)
    probs = np.asarray(b.probs)
    observed = b.observed
    ask = cm.message_action("ask")
    # Reach some next task state, and hear the human say "stove 2 (cook_mustard)".
    nxt, p = m.transitions(observed * K, ask)
    target_obs = int(nxt[np.argmax(p)]) // K
    said = 2
    post = np.zeros(K)
    resp = cm.spec.responses
    for x in range(K):
        if probs[x] == 0:
            continue
        n2, p2 = m.transitions(observed * K + x, ask)
        for s2, q in zip(n2, p2):
            if int(s2) // K == target_obs:
                x2 = int(s2) % K
                like = resp.p_r * (resp.p_t if x2 == said else (1 - resp.p_t) / (K - 1))
                post[x2] += probs[x] * q * like
    post /= post.sum()
    b.update(ask, m.observation(target_obs, said))
    assert np.allclose(b.probs, post, atol=1e-12)
    # Unasked, saying nothing is the likely thing and moves the belief only through motion.
    assert m.observation(target_obs) == target_obs * (K + 1)


def test_structured_bounds_equal_table_value_iteration_on_the_joint_pomdp(tiny):
    _, cm = tiny
    b = bounds(cm.pomdp, tolerance=1e-9, lower=False, verbose=0)
    tv = _core.value_iteration_table(cm.pomdp, 1e-9, 100_000)
    reach = np.repeat(np.array(cm.task.core.reachable_progress()),
                      cm.pomdp.num_states // cm.task.sizes[2])
    assert np.all(b.values >= tv.values - 1e-6)
    assert np.max(np.abs(b.values - tv.values)[reach]) < 1e-6


class _Belief:
    def __init__(self, probs):
        self.probs = probs


def _world(state, stop=False):
    return SimpleNamespace(state=state, stop_engaged=stop)


def test_hand_crafted_rules_fire_where_they_should(tiny):
    k, cm = tiny
    rules = k.comm_rules(cm, threshold=0.6)
    task = cm.task
    e_empty = k.task.environment.state_index["-|pitcher=1"]
    e = e_empty * cm.n_comm + cm.slots.index(NONE) * (cm.h + 1) + cm.h
    far_cell = k.task.human.state_index["r2c3"]
    pantry = int(k.human.station_states[0])
    home = task.robot.state_index["q2.0.0"]
    at_cup2 = [r for r, n in enumerate(task.robot.states) if n.startswith("pour_cup2@")][0]
    sure = _Belief([0.0, 0.0, 0.0, 0.9, 0.1])
    unsure = _Belief([0.2, 0.2, 0.2, 0.2, 0.2])
    # Silent within h of the last message, and while the safety stop holds.
    assert _choose(rules, cm, _world((far_cell, at_cup2, e)), unsure, 5, set(), 6) is None
    assert _choose(rules, cm, _world((far_cell, at_cup2, e), stop=True), unsure, -99, set(),
                   6) is None
    # Inform when the arm is at an unfilled cup, once.
    assert _choose(rules, cm, _world((far_cell, at_cup2, e)), sure, -99, set(), 6) == \
        "inform_cup2"
    assert _choose(rules, cm, _world((far_cell, at_cup2, e)), sure, -99, {"inform_cup2"},
                   6) is None
    # Ask when no intent is likely enough.
    assert _choose(rules, cm, _world((far_cell, home, e)), unsure, -99, set(), 6) == "ask"
    assert _choose(rules, cm, _world((far_cell, home, e)), sure, -99, set(), 6) is None
    # Command at the pantry when the likely next station blocks the next cup and the
    # command's station does not: cup 2 is blocked by both cooking stations here, so none.
    fetching = _Belief([0.9, 0.0, 0.0, 0.05, 0.05])
    assert _choose(rules, cm, _world((pantry, at_cup2, e)), fetching, -99, {"inform_cup2"},
                   6) is None
    assert rules.blocks[STATION_NAMES.index("cook_ketchup")] == [1, 2]
    # With a third cup, which the mustard station blocks and the ketchup one does not, the
    # robot at cup 3 commands the human at the pantry to the ketchup station.
    k3 = SharedWorkspace.small(joints=(4, 3, 1), n_cups=3, pour_steps=2, refill_steps=1)
    cm3 = k3.compile_comm(k3.hand_crafted(), k3.comm_spec(cost=CostModel(h=H)))
    r3 = k3.comm_rules(cm3)
    at_cup3 = [r for r, n in enumerate(cm3.task.robot.states) if n.startswith("pour_cup3@")][0]
    e3 = (k3.task.environment.state_index["-|pitcher=1"] * cm3.n_comm
          + cm3.slots.index(NONE) * (cm3.h + 1) + cm3.h)
    assert _choose(r3, cm3, _world((pantry, at_cup3, e3)), fetching, -99, set(), 6) == \
        "command_cook_ketchup"
    # Not at the pantry: no command (the inform comes first instead).
    assert _choose(r3, cm3, _world((far_cell, at_cup3, e3)), fetching, -99, set(), 6) == \
        "inform_cup3"


def test_bad_specifications_name_the_part(tiny):
    k, _ = tiny
    cases = [
        (lambda: Command("c", target="oven"), None, "target"),
        (lambda: Inform("i", event="poured_cup9"), None, "event"),
        (lambda: Inform("i", event="poured_cup1", compliance=1.5), "compliance", None),
        (lambda: Responses(p_r=2.0), "p_r", None),
        (lambda: CostModel(rho_a=15.0, rho_b=1.0), "rho_b", None),
        (lambda: CostModel(h=0), "cost.h", None),
        (lambda: CommSpec(messages=()), "messages", None),
        (lambda: CommSpec(messages=(Ask("a"), Ask("a"))), "twice", None),
    ]
    for make, at_build, at_compile in cases:
        if at_build is not None:
            with pytest.raises(InvalidModelError, match=at_build):
                make()
            continue
        spec = CommSpec(messages=(make(),))
        with pytest.raises(InvalidModelError, match=at_compile):
            k.compile_comm(k.hand_crafted(), spec)


def test_table_6_1_tiny_resumes_and_reports(tmp_path):
    from adacorl.experiments import table_6_1

    cfg = table_6_1.Config(participants=2, repetitions=1, budget=None, max_trials=10, K=30,
                           size="tiny", workers=1)
    a = table_6_1.run(cfg, out=tmp_path / "a", verbose=0)
    assert set(a.rows) == {"silent", "hand-crafted", "pomdp"}
    assert a.rows["silent"]["messages"] == (0.0, 0.0)
    assert len(a.episodes) == 2 * 3
    # Counterbalanced: the two participants see the conditions in different orders.
    orders = [[e["condition"] for e in a.episodes if e["participant"] == p] for p in (0, 1)]
    assert orders[0] != orders[1] and sorted(orders[0]) == sorted(orders[1])
    # A run that lost one episode resumes to the same table.
    (tmp_path / "b").mkdir()
    for f in (tmp_path / "a").rglob("*.json"):
        dst = tmp_path / "b" / f.relative_to(tmp_path / "a")
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.write_text(f.read_text())
    next((tmp_path / "b" / "episodes").glob("*pomdp*.json")).unlink()
    b = table_6_1.run(cfg, out=tmp_path / "b", verbose=0)
    assert b.rows == a.rows
    saved = json.loads((tmp_path / "b" / "table-6.1.json").read_text())
    assert saved["thesis"]["pomdp"]["reward"] == [-236.4, 11.2]
