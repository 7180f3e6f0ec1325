"""Communication (thesis Ch. 6): Eq. 6.1, the joint POMDP's rows and rewards against the
spec, compliance, the Bayes update after ask/answer, the hand-crafted rules, bad specs,
and Table 6.1 on a tiny kitchen."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from adacorl import _core
from adacorl.comm import Ask, Command, CommSpec, CostModel, Inform, Responses, message_cost
from adacorl.comm.compile import NONE
from adacorl.domains.kitchen import STATION_NAMES, SharedWorkspace
from adacorl.errors import InvalidConfigError, InvalidModelError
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


def test_compiled_cost_is_eq_6_1_at_the_steps_since_the_previous_message():
    # Through the joint POMDP's rewards: say "ask", wait j - 1 steps, ask again; the second
    # ask costs Eq. 6.1 at t = j (h = 10, the thesis's defaults: one step after, -11.44).
    k = SharedWorkspace.small(joints=(4, 3, 1), n_cups=2, pour_steps=2, refill_steps=1)
    cm = k.compile_comm(k.hand_crafted(), k.comm_spec(cost=CostModel()))
    m, K = cm.pomdp, cm.human.n_latent
    ask, wait = cm.message_action("ask"), cm.task.robot_wait
    s0 = ExactBelief(m, seed=0).observed * K
    assert m.reward(s0, ask) - m.reward(s0, wait) == pytest.approx(-1.0)  # none before
    expected = {1: -15.0 ** 0.9, 2: -15.0 ** 0.8, 5: -15.0 ** 0.5, 9: -15.0 ** 0.1,
                10: -1.0, 14: -1.0}
    assert expected[1] == pytest.approx(-11.44, abs=5e-3)
    for j, cost in expected.items():
        nxt, p = m.transitions(s0, ask)
        s = int(nxt[np.argmax(p)])
        for _ in range(j - 1):
            nxt, p = m.transitions(s, wait)
            s = int(nxt[np.argmax(p)])
        assert _rc(cm, s) == ("ask", min(j, cm.h), NONE)
        got = m.reward(s, ask) - m.reward(s, wait)
        assert got == pytest.approx(cost, abs=1e-9), j


def _state(cm, h, r, e_base, slot, t, x, intent=NONE):
    e = e_base * cm.n_comm + cm.comm_index(slot, t, intent)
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
        slot, t, ri = _rc(cm, s)
        for i, msg in enumerate(cm.spec.messages):
            a = cm.message_action(msg.name)
            nxt, p = m.transitions(s, a)
            ri2 = msg.name if msg.kind == "inform" else ri
            assert {_rc(cm, int(n)) for n in nxt} == {(msg.name, 1, ri2)}
            # The message costs Eq. 6.1 at the steps since the last one (the arm waits);
            # announcing another intent breaks the outstanding one.
            extra = cm.spec.cost.commitment_penalty if ri not in (NONE, ri2) else 0.0
            assert m.reward(s, a) - m.reward(s, wait) == pytest.approx(
                message_cost(cm.spec.cost, msg.kind, t) + extra, abs=1e-9)
        nxt, _ = m.transitions(s, wait)
        for n in nxt:
            # waiting ages the message and keeps the commitment
            assert _rc(cm, int(n)) == (slot, min(t + 1, H), ri)


def test_an_inform_is_kept_or_broken_by_the_pours(tiny):
    k, cm = tiny
    m = cm.pomdp
    task = cm.task
    use = task.robot.action_index["use"]
    last = [r for r, n in enumerate(task.robot.states) if n.startswith("pour_cup1@")][-1]
    other = [r for r, n in enumerate(task.robot.states) if n.startswith("pour_cup2@")][-1]
    e0 = k.task.environment.state_index["-|pitcher=1"]
    far = k.task.human.state_index["r2c3"]
    keep = _state(cm, far, last, e0, "inform_cup1", 1, 0, "inform_cup1")
    nxt, p = m.transitions(keep, use)
    assert {_rc(cm, int(n))[2] for n in nxt} == {NONE}
    cost = cm.spec.cost
    # Kept: the cup's reward and the commitment reward (beside -1 a step).
    assert m.reward(keep, use) == pytest.approx(-1.0 + k.cup_reward + cost.commitment_reward)
    broken = _state(cm, far, other, e0, "inform_cup1", 1, 0, "inform_cup1")
    nxt, _ = m.transitions(broken, use)
    assert {_rc(cm, int(n))[2] for n in nxt} == {NONE}
    assert m.reward(broken, use) == pytest.approx(-1.0 + k.cup_reward + cost.commitment_penalty)
    # A pour from an empty pitcher fills nothing and keeps the commitment outstanding.
    empty = k.task.environment.state_index["-|pitcher=0"]
    dry = _state(cm, far, last, empty, "inform_cup1", 1, 0, "inform_cup1")
    nxt, _ = m.transitions(dry, use)
    assert {_rc(cm, int(n))[2] for n in nxt} == {"inform_cup1"}
    assert m.reward(dry, use) == pytest.approx(-1.0)


def test_the_communication_state_holds_s_ri_and_its_context_oracle(tiny):
    # Sec. 6.6.2: s_RC = (latest, t_RC, s_RI). Its size, and every state's human context
    # against a rule written out here: a command while fresh (t < h), else the outstanding
    # announcement, else none.
    k, cm = tiny
    informs = [m.name for m in cm.spec.messages if m.kind == "inform"]
    assert cm.slots == (NONE,) + tuple(cm.spec.names())
    assert cm.intents_ri == (NONE,) + tuple(informs)
    assert cm.n_comm == (1 + len(cm.spec.messages)) * H * (1 + len(informs))
    assert cm.task.sizes[2] == k.task.sizes[2] * cm.n_comm
    C = cm.n_contexts
    seen = set()
    for e in range(cm.task.sizes[2]):
        latest, t, ri = cm.comm_state(e)
        assert e % cm.n_comm == cm.comm_index(latest, t, ri)
        seen.add((latest, t, ri))
        kind = dict((m.name, m.kind) for m in cm.spec.messages).get(latest)
        if kind == "command" and t < H:
            want = f"command:{latest}"
        elif ri != NONE:
            want = f"inform:{ri}"
        else:
            want = NONE
        assert {int(c) % C for c in cm.g[e, :, 0]} == {cm.contexts.index(want)}
    assert len(seen) == cm.n_comm
    # From the start: nothing said, t at h (a first message costs rho_a), no commitment.
    b = ExactBelief(cm.pomdp, seed=0)
    assert _rc(cm, b.observed * cm.human.n_latent) == (NONE, H, NONE)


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


def _choose(rules, cm, state, probs, last, informed, t, stop=False):
    """The hand-crafted rules' message name at ``state``, through the loop's Rust rules."""
    tables = rules.tables(cm)
    said = [cm.message_action(n) for n in informed]
    a = tables.choose(state, probs, t, None if last < 0 else last, said, stop)
    return None if a is None else cm.message_table()[a][1]


def test_hand_crafted_rules_fire_where_they_should(tiny):
    k, cm = tiny
    rules = k.comm_rules(cm, threshold=0.6)
    task = cm.task
    e_empty = k.task.environment.state_index["-|pitcher=1"]
    e = e_empty * cm.n_comm + cm.comm_index(NONE, cm.h)
    far_cell = k.task.human.state_index["r2c3"]
    pantry = int(k.human.station_states[0])
    home = task.robot.state_index["q2.0.0"]
    at_cup2 = [r for r, n in enumerate(task.robot.states) if n.startswith("pour_cup2@")][0]
    sure = [0.0, 0.0, 0.0, 0.9, 0.1]
    unsure = [0.2, 0.2, 0.2, 0.2, 0.2]
    # Silent within h of the last message, and while the safety stop holds.
    assert _choose(rules, cm, (far_cell, at_cup2, e), unsure, 5, set(), 6) is None
    assert _choose(rules, cm, (far_cell, at_cup2, e), unsure, -99, set(), 6, stop=True) is None
    # Inform when the arm is at an unfilled cup, once.
    assert _choose(rules, cm, (far_cell, at_cup2, e), sure, -99, set(), 6) == \
        "inform_cup2"
    assert _choose(rules, cm, (far_cell, at_cup2, e), sure, -99, {"inform_cup2"},
                   6) is None
    # Ask when no intent is likely enough.
    assert _choose(rules, cm, (far_cell, home, e), unsure, -99, set(), 6) == "ask"
    assert _choose(rules, cm, (far_cell, home, e), sure, -99, set(), 6) is None
    # Command at the pantry when the likely next station blocks the next cup and the
    # command's station does not: cup 2 is blocked by both cooking stations here, so none.
    fetching = [0.9, 0.0, 0.0, 0.05, 0.05]
    assert _choose(rules, cm, (pantry, at_cup2, e), fetching, -99, {"inform_cup2"},
                   6) is None
    assert rules.blocks[STATION_NAMES.index("cook_ketchup")] == [1, 2]
    # With a third cup, which the mustard station blocks and the ketchup one does not, the
    # robot at cup 3 commands the human at the pantry to the ketchup station.
    k3 = SharedWorkspace.small(joints=(4, 3, 1), n_cups=3, pour_steps=2, refill_steps=1)
    cm3 = k3.compile_comm(k3.hand_crafted(), k3.comm_spec(cost=CostModel(h=H)))
    r3 = k3.comm_rules(cm3)
    at_cup3 = [r for r, n in enumerate(cm3.task.robot.states) if n.startswith("pour_cup3@")][0]
    e3 = (k3.task.environment.state_index["-|pitcher=1"] * cm3.n_comm
          + cm3.comm_index(NONE, cm3.h))
    assert _choose(r3, cm3, (pantry, at_cup3, e3), fetching, -99, set(), 6) == \
        "command_cook_ketchup"
    # Not at the pantry: no command (the inform comes first instead).
    assert _choose(r3, cm3, (far_cell, at_cup3, e3), fetching, -99, set(), 6) == \
        "inform_cup3"


def test_rules_know_messages_by_kind_not_name(tiny):
    """A message listed under another kind than its own is refused; a message named like
    an inform but of kind ask is an ask."""
    from dataclasses import replace

    from adacorl.errors import InvalidConfigError

    k, cm = tiny
    rules = k.comm_rules(cm)
    wrong = replace(rules, inform_at={"ask": 1})
    with pytest.raises(InvalidConfigError, match=r"^rules.inform_at: 'ask' is not a message of kind 'inform'"):
        wrong.tables(cm)
    spec = k.comm_spec(cost=CostModel(h=H))
    renamed = replace(spec, messages=tuple(replace(m, name="inform_where") if m.kind == "ask"
                                           else m for m in spec.messages))
    cm2 = k.compile_comm(k.hand_crafted(), renamed)
    t = k.comm_rules(cm2).tables(cm2)
    assert t.asks == (cm2.message_action("inform_where"),)
    assert cm2.message_action("inform_where") not in [a for a, _ in t.informs]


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
    assert set(a.rows["pomdp"]) == {"reward", "time_s", "messages", "safety_stops"}
    # The population is the documented one of the run's seed, recorded in the folder.
    pop = json.loads((tmp_path / "a" / "population.json").read_text())
    assert pop["seed"] == cfg.population_seed
    assert pop["participants"] == [p.to_dict() for p in table_6_1.participants(cfg)]
    for e in a.episodes:   # the thesis's team reward: -1 a step, -10 a step in the radius
        assert e["reward"] == -e["steps"] - 10 * e["safety_stops"]
        assert e["participant_params"] == pop["participants"][e["participant"]]
        if e["condition"] == "pomdp":   # every message said carries the planner's values
            said = {m["t"] for m in e["said_messages"]}
            logged = {d["t"] for d in e["decisions"] if d["said"]}
            assert said == logged
            for d in e["decisions"]:
                # the search tree's own values of the root's actions, l <= u
                assert d["tree"] and all(lo <= up + 1e-9 for k, v in d["tree"].items()
                                         if k != "best_silent" for lo, up in [v])
                assert set(d["messages_q"]) == {"inform_cup1", "inform_cup2", "ask",
                                                "command_cook_ketchup", "command_cook_mustard"}
                for lo, up in list(d["messages_q"].values()) + [d["best_silent_q"]]:
                    assert lo <= up + 1e-9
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
    # The HTML report shows the table's numbers and one reward box per condition.
    from adacorl.viz.report import report_run

    html = report_run(tmp_path / "b", replays=0).read_text()
    for c in ("silent", "hand-crafted", "pomdp"):
        assert html.count(f"series:{c}") >= 1, c
    mean = b.rows["silent"]["time_s"][0]
    assert f"{mean:.1f}" in html or f"{mean:.2f}" in html or f"{mean:.3g}" in html


def test_the_study_task_has_the_thesis_counts():
    # Sec. 6.11.1 (docs/comm.md derives each): 39,936 task states (thesis 39,816), 6 arm
    # actions + 7 messages = 13, s_RC = 8 x 4 x 5 = 160 at h = 3 s / 0.75 s = 4 steps, so
    # 39,936 x 160 x 5 = 31,948,800 joint states (thesis about 31 M).
    from adacorl.domains.kitchen import STUDY_H_RC, STUDY_STEP_SECONDS

    k = SharedWorkspace.study()
    assert k.task.sizes == (12, 104, 32) and k.task.n_states == 39_936
    spec = k.comm_spec(cost=CostModel(h=STUDY_H_RC))
    assert k.task.n_actions[1] + len(spec.messages) == 13
    assert STUDY_H_RC * STUDY_STEP_SECONDS == pytest.approx(3.0)
    informs = sum(m.kind == "inform" for m in spec.messages)
    n_comm = (1 + len(spec.messages)) * STUDY_H_RC * (1 + informs)
    assert n_comm == 160 and k.task.n_states * n_comm * k.human.n_latent == 31_948_800
    # The same formula is what compile_comm builds (checked on the tiny kitchen above).
    with pytest.raises(InvalidConfigError, match="joints"):
        SharedWorkspace.study(joints=(16,))
