"""adacorl.task: TaskBuilder and the compiled factored MMDP (thesis Eq. 3.1).

The oracle is a tiny task written twice: once through the builder, once as plain Python
functions below (``human_rows``, ``robot_rows``, ``env_rows``) from which the joint
transition is enumerated by brute force, T_H x T_R(context) x T_E(events).
"""

import copy

import numpy as np
import pytest

from adacorl.errors import InvalidDataError, InvalidTaskError
from adacorl.task import Task, TaskBuilder, compile_spec

# --------------------------------------------------------------------------- the tiny task
H = ("c0", "c1", "c2")
AH = ("stay", "left", "right")
R = ("home", "cup", "pouring")
AR = ("wait", "move", "pour")
E = ("empty", "full")
SLIP, POUR = 0.1, 0.8
NEAR = {("c1", "cup"), ("c1", "pouring")}
STEP, NEAR_R, MOVE_R, FILL_R = -1.0, -5.0, -0.1, 2.0


def tiny_builder(halt=True, robot_extra=()):
    """Human on cells c0-c1-c2 (moves slip), robot home/cup/pouring (a pour completes with
    0.8, raising "poured", and waits while the human is at c0), cup empty -> full."""
    b = (TaskBuilder("tiny", discount=0.9, horizon=20)
         .human(list(H), list(AH), events=["working"], initial="c0")
         .human_transition("c0", "stay", "c0")
         .human_transition("c1", "stay", "c1")
         .human_transition("c2", "stay", "c2", event="working")
         .human_transition("c0", "left", "c0")
         .human_transition("c1", "left", {"c0": 0.9, "c1": 0.1})
         .human_transition("c2", "left", {"c1": 0.9, "c2": 0.1})
         .human_transition("c0", "right", {"c1": 0.9, "c0": 0.1})
         .human_transition("c1", "right", [{"to": "c2", "p": 0.9}, {"to": "c1", "p": 0.1}])
         .human_transition("c2", "right", "c2")
         .robot(list(R), list(AR), wait="wait", default="stay", initial="home",
                groups={"at_cup": ["cup", "pouring"]})
         .robot_transition("home", "move", "cup")
         .robot_transition(["cup", "pouring"], "move", "home")
         .robot_transition("cup", "pour", "pouring")
         .robot_transition("pouring", "pour", [{"to": "cup", "p": 0.8, "event": "poured"},
                                               {"to": "pouring", "p": 0.2}])
         .robot_transition("pouring", "pour", "pouring", when_human_in=["c0"]))
    for row in robot_extra:
        b.robot_transition(*row[:3], when_human_in=row[3])
    return (b.environment(list(E), terminal=["full"], initial="empty")
            .environment_transition("empty", "poured", "full")
            .safety([(["c1"], "at_cup")], halt=halt)
            .reward(step=STEP, near=NEAR_R, robot_action={"move": MOVE_R},
                    progress=[{"from": "empty", "to": "full", "reward": FILL_R}]))


def human_rows(h, a):
    """{(h', event): p} of the human, written from the task's description."""
    if AH[a] == "stay":
        return {(h, "working" if H[h] == "c2" else None): 1.0}
    t = h - 1 if AH[a] == "left" else h + 1
    if not 0 <= t < len(H):
        return {(h, None): 1.0}
    return {(t, None): 1 - SLIP, (h, None): SLIP}


def robot_rows(h, r, a, halt):
    """{(r', event): p} of the robot beside the human at h."""
    if halt and (H[h], R[r]) in NEAR:
        return {(r, None): 1.0}  # the safety stop holds it
    if AR[a] == "move":
        return {(R.index("cup") if R[r] == "home" else R.index("home"), None): 1.0}
    if AR[a] == "pour" and R[r] == "cup":
        return {(R.index("pouring"), None): 1.0}
    if AR[a] == "pour" and R[r] == "pouring":
        if H[h] == "c0":
            return {(r, None): 1.0}  # waits while the human is at c0
        return {(R.index("cup"), "poured"): POUR, (r, None): 1 - POUR}
    return {(r, None): 1.0}


def env_rows(e, events):
    if E[e] == "empty" and "poured" in events:
        return {E.index("full"): 1.0}
    return {e: 1.0}


def joint(h, r, e, ah, ar, halt):
    """Eq. 3.1 by brute force; terminal progress is absorbing."""
    if E[e] == "full":
        return {(h, r, e): 1.0}
    out = {}
    for (h2, eh), ph in human_rows(h, ah).items():
        for (r2, er), pr in robot_rows(h, r, ar, halt).items():
            for e2, pe in env_rows(e, {eh, er}).items():
                out[(h2, r2, e2)] = out.get((h2, r2, e2), 0.0) + ph * pr * pe
    return out


def expected_reward(h, r, e, ah, ar, halt):
    if E[e] == "full":
        return 0.0
    rew = STEP + NEAR_R * ((H[h], R[r]) in NEAR) + MOVE_R * (AR[ar] == "move")
    return rew + FILL_R * sum(p for (_, _, e2), p in joint(h, r, e, ah, ar, halt).items()
                              if E[e2] == "full")


def merged(task, h, r, e, ah, ar):
    hs, rs, es, ps, rps = task.core.successors(h, r, e, ah, ar)
    out = {}
    for k, p, rp in zip(zip(hs.tolist(), rs.tolist(), es.tolist()), ps, rps):
        assert p > 0
        assert rp == (FILL_R if (E[e], E[k[2]]) == ("empty", "full") else 0.0)
        out[k] = out.get(k, 0.0) + p
    return out


ALL = [(h, r, e, ah, ar) for h in range(3) for r in range(3) for e in range(2)
       for ah in range(3) for ar in range(3)]


@pytest.fixture(scope="module", params=[True, False], ids=["halt", "no_halt"])
def tiny(request):
    return request.param, tiny_builder(halt=request.param).build()


# --------------------------------------------------------------------------- oracles
def test_successors_match_brute_force_joint(tiny):
    halt, task = tiny
    assert task.sizes == (3, 3, 2) and task.n_actions == (3, 3)
    for h, r, e, ah, ar in ALL:
        got, want = merged(task, h, r, e, ah, ar), joint(h, r, e, ah, ar, halt)
        assert got.keys() == want.keys(), (h, r, e, ah, ar)
        for k in want:
            assert got[k] == pytest.approx(want[k], abs=1e-12), (h, r, e, ah, ar, k)
        assert sum(got.values()) == pytest.approx(1.0, abs=1e-12)


def test_reward_matches_oracle(tiny):
    halt, task = tiny
    for h, r, e, ah, ar in ALL:
        assert task.core.reward(h, r, e, ah, ar) == pytest.approx(
            expected_reward(h, r, e, ah, ar, halt), abs=1e-12), (h, r, e, ah, ar)


@pytest.mark.parametrize("where", [("c1", "pouring", "right", "pour"),
                                   ("c2", "pouring", "stay", "pour"),
                                   ("c0", "home", "right", "move")])
def test_step_frequencies_match_successors(tiny, where):
    halt, task = tiny
    h, r, ah, ar = H.index(where[0]), R.index(where[1]), AH.index(where[2]), AR.index(where[3])
    want = joint(h, r, 0, ah, ar, halt)
    n, rng = 20_000, np.random.default_rng(0)
    counts = {}
    base = STEP + NEAR_R * ((H[h], R[r]) in NEAR) + MOVE_R * (AR[ar] == "move")
    for u in rng.random(n):
        h2, r2, e2, rew, term = task.core.step(h, r, 0, ah, ar, float(u))
        counts[(h2, r2, e2)] = counts.get((h2, r2, e2), 0) + 1
        assert term == (E[e2] == "full")
        assert rew == pytest.approx(base + FILL_R * term)
    assert counts.keys() <= want.keys()
    for k, p in want.items():
        assert abs(counts.get(k, 0) / n - p) < 5 * np.sqrt(p * (1 - p) / n) + 1e-3, k


def test_terminal_progress_is_absorbing(tiny):
    _, task = tiny
    h, r, e = 1, 2, E.index("full")
    hs, rs, es, ps, rps = task.core.successors(h, r, e, 2, 2)
    assert (hs.tolist(), rs.tolist(), es.tolist(), ps.tolist(), rps.tolist()) == \
        ([h], [r], [e], [1.0], [0.0])
    assert task.core.step(h, r, e, 2, 2, 0.3) == (h, r, e, 0.0, True)
    assert task.core.is_terminal(task.join("c1", "pouring", "full"))


def test_join_split_round_trip(tiny):
    _, task = tiny
    seen = set()
    for h in range(3):
        for r in range(3):
            for e in range(2):
                s = task.core.join(h, r, e)
                assert s == h + 3 * (r + 3 * e)  # the documented order: human fastest
                assert task.split(s) == (h, r, e)
                assert task.join(H[h], R[r], E[e]) == s
                assert task.describe(s) == f"({H[h]}, {R[r]}, {E[e]})"
                seen.add(s)
    assert seen == set(range(task.n_states))
    with pytest.raises(InvalidDataError, match="state"):
        task.split(task.n_states)
    with pytest.raises(InvalidTaskError, match="robot: unknown name 'attic'"):
        task.join("c0", "attic", "empty")


def test_contexts_group_human_states_by_their_effect_on_the_robot():
    halted = tiny_builder(halt=True).build()
    free = tiny_builder(halt=False).build()
    c = halted.robot_context
    # c0 (the pour waits), c1 (the safety stop) and c2 (neither) change the robot differently.
    assert halted.robot.n_contexts == 3 and len(set(c.tolist())) == 3
    c = free.robot_context
    assert free.robot.n_contexts == 2 and c[1] == c[2] != c[0]
    for task in (halted, free):
        near = np.zeros((3, 3), dtype=bool)
        for hn, rn in NEAR:
            near[H.index(hn), R.index(rn)] = True
        np.testing.assert_array_equal(task.safety, near)  # near with or without the stop
        for h in range(3):
            T = task.robot.dense(int(task.robot_context[h]))
            for r in range(3):
                for a in range(3):
                    want = np.zeros(3)
                    for (r2, _), p in robot_rows(h, r, a, task is halted).items():
                        want[r2] += p
                    np.testing.assert_allclose(T[r, a], want, atol=1e-12)
    # While near, the halted model holds every action; the other one moves.
    T = halted.robot.dense(int(halted.robot_context[1]))
    for r in (R.index("cup"), R.index("pouring")):
        np.testing.assert_array_equal(T[r], np.eye(3)[[r, r, r]])
    assert free.robot.dense(int(free.robot_context[1]))[R.index("cup"), 1, 0] == 1.0


def test_later_conditions_win_safety_over_when_human_in():
    slow = [("cup", "move", {"home": 0.5, "cup": 0.5}, ["c1", "c2"])]
    halted = tiny_builder(True, slow).build()
    free = tiny_builder(False, slow).build()
    cup, move = R.index("cup"), AR.index("move")
    for task, h, want in ((halted, 1, [0, 1, 0]), (free, 1, [0.5, 0.5, 0]),
                          (halted, 2, [0.5, 0.5, 0]), (halted, 0, [1, 0, 0])):
        T = task.robot.dense(int(task.robot_context[h]))
        np.testing.assert_allclose(T[cup, move], want)
    assert halted.robot.n_contexts == 3  # c0: the pour waits; c1: slow + stop; c2: slow


def test_human_event_applies_before_the_robot_event():
    # x0 --a--> x1 --b--> {x2: 0.5, x1: 0.5}; b does nothing at x0. Human-first ordering
    # gives x0 -> x1 -> {x2, x1}; robot-first would give x0 -> x0 -> x1.
    task = (TaskBuilder("order")
            .human(["h"], ["go"], events=["a"]).human_transition("h", "go", "h", event="a")
            .robot(["r"], ["go", "idle"], events=["b"])
            .robot_transition("r", "go", "r", event="b").robot_transition("r", "idle", "r")
            .environment(["x0", "x1", "x2"], terminal=["x2"])
            .environment_transition("x0", "a", "x1")
            .environment_transition("x1", "b", {"x2": 0.5, "x1": 0.5})
            .build())
    assert task.environment.actions == ("(none, none)", "(none, b)", "(a, none)", "(a, b)")
    _, _, es, ps, _ = task.core.successors(0, 0, 0, 0, 0)
    got = {}
    for e2, p in zip(es.tolist(), ps.tolist()):
        got[e2] = got.get(e2, 0.0) + p
    assert got == pytest.approx({1: 0.5, 2: 0.5})
    _, _, es, ps, _ = task.core.successors(0, 0, 0, 0, 1)  # human event alone
    assert es.tolist() == [1] and ps.tolist() == [1.0]
    np.testing.assert_array_equal(task.initial[2], [1, 0, 0])  # first progress by default


def test_metadata_and_initial(tiny):
    halt, task = tiny
    assert (task.discount, task.horizon, task.robot_wait) == (0.9, 20, AR.index("wait"))
    for b, one in zip(task.initial, (0, 0, 0)):
        np.testing.assert_array_equal(b, np.eye(len(b))[one])
    T = task.human_T_s()
    for h in range(3):
        for a in range(3):
            want = np.zeros(3)
            for (h2, _), p in human_rows(h, a).items():
                want[h2] += p
            np.testing.assert_allclose(T[h, a], want, atol=1e-12)
    assert task.human.events == ("none", "working") and task.robot.events == ("none", "poured")
    assert task.spec["safety"]["halt"] is halt


def test_equals_sign_is_the_rows_own_state():
    # The builder's documented shorthand: "=" in ``next`` (plain, map or list form).
    short = (TaskBuilder("eq")
             .human(["a", "b", "c"], ["stay", "slip", "hop"])
             .human_transition("*", "stay", "=")
             .human_transition(["a", "b"], "slip", {"c": 0.25, "=": 0.75})
             .human_transition("c", "slip", "a")
             .human_transition("*", "hop", [{"to": "=", "p": 0.5}, {"to": "b", "p": 0.5}])
             .robot(["r"], ["w"], default="stay", events=["done"])
             .environment(["x0", "x1"])
             .environment_transition("*", "done", {"=": 0.5, "x1": 0.5})
             .build())
    T = np.zeros((3, 3, 3))
    for s in range(3):
        T[s, 0, s] = 1.0
        T[s, 2, s] += 0.5
        T[s, 2, 1] += 0.5
    T[0, 1, [0, 2]] = T[1, 1, [1, 2]] = (0.75, 0.25)
    T[2, 1, 0] = 1.0
    np.testing.assert_allclose(short.human_T_s(), T)
    np.testing.assert_allclose(short.environment.dense()[:, 1], [[0.5, 0.5], [0, 1]])


def test_rebuilding_from_the_spec_gives_the_same_tables(tiny):
    _, task = tiny
    spec = task.spec
    before = copy.deepcopy(spec)
    again = TaskBuilder.from_spec(spec).build()
    assert spec == before  # compiling does not touch its input
    for f in ("human", "robot", "environment"):
        for arr in ("next", "prob", "event"):
            np.testing.assert_array_equal(getattr(getattr(task, f), arr),
                                          getattr(getattr(again, f), arr))
    for k in task.rewards:
        np.testing.assert_array_equal(task.rewards[k], again.rewards[k])
    np.testing.assert_array_equal(task.robot_context, again.robot_context)


# --------------------------------------------------------------------------- bad input
def spec_with(**change):
    spec = tiny_builder().spec
    for path, value in change.items():
        *head, last = path.split("__")
        d = spec
        for k in head:
            d = d[k]
        d[last] = value
    return spec


def raises(spec_or_builder, *parts):
    """Compile and expect an InvalidTaskError whose message names every part."""
    with pytest.raises(InvalidTaskError) as info:
        if isinstance(spec_or_builder, TaskBuilder):
            spec_or_builder.build()
        else:
            compile_spec(spec_or_builder)
    msg = str(info.value)
    for p in parts:
        assert p in msg, f"{p!r} not in {msg!r}"
    return msg


def test_invalid_task_error_is_a_value_error():
    assert issubclass(InvalidTaskError, ValueError)


def test_unknown_top_level_key():
    spec = tiny_builder().spec
    spec["rewards"] = {"step": -1}
    raises(spec, "task", "unknown key 'rewards'")


def test_unknown_state_in_transition():
    raises(tiny_builder().human_transition("c9", "left", "c0"),
           "human.transitions[9].state", "'c9'")


def test_unknown_next_state_in_transition():
    raises(tiny_builder().human_transition("c0", "left", {"c7": 1.0}),
           "human.transitions[9].next", "'c7'")


def test_unknown_action_in_transition():
    raises(tiny_builder().robot_transition("home", "jump", "cup"),
           "robot.transitions[5].action", "'jump'")


def test_probabilities_not_summing_to_one():
    raises(tiny_builder().human_transition("c1", "left", {"c0": 0.8, "c1": 0.1}),
           "human.transitions[9]", "'c1'", "'left'", "sum to 0.9")


def test_negative_probability():
    raises(tiny_builder().robot_transition("cup", "pour", {"pouring": 1.25, "cup": -0.25}),
           "robot.transitions[5]", "'cup'", "'pour'", "-0.25")


def test_nan_reward():
    spec = spec_with(reward__robot_action={"move": float("nan")})
    raises(spec, "reward.robot_action.move", "finite")


def test_missing_transition_without_default_stay():
    spec = tiny_builder().spec
    del spec["robot"]["default"]
    raises(spec, "robot", "no transition", "state 'home'", "action 'wait'")


def test_event_raised_by_both_factors():
    raises(spec_with(human__events=["working", "poured"]), "environment", "'poured'",
           "both the human and the robot")


def test_environment_rule_on_unknown_event():
    raises(tiny_builder().environment_transition("empty", "spilled", "full"),
           "environment.transitions[1].on", "'spilled'")


def test_unknown_group_in_safety():
    raises(tiny_builder().safety([(["c1"], "over_the_sink")]), "safety.near[0].robot_in",
           "'over_the_sink'")


def test_horizon_zero():
    raises(spec_with(horizon=0), "horizon", "0")


def test_discount_above_one():
    raises(spec_with(discount=1.5), "discount", "1.5")


def test_initial_distribution_not_summing_to_one():
    raises(spec_with(human__initial=[0.5, 0.2, 0.2]), "human.initial", "0.9")


@pytest.mark.parametrize("call", [
    lambda b: b.human_transition("c0", "stay", "c0"),
    lambda b: b.robot_transition("home", "wait", "home"),
    lambda b: b.environment_transition("empty", "poured", "full"),
], ids=["human", "robot", "environment"])
def test_builder_rows_before_their_factor(call):
    with pytest.raises(InvalidTaskError, match=r"_transition: define the \w+ factor first"):
        call(TaskBuilder("early"))


def test_rows_for_a_template_factor_are_not_ignored():
    b = tiny_builder().spec
    b["human"] = {"grid": {"rows": 1, "cols": 3}}
    builder = TaskBuilder.from_spec(b).human_transition("*", "stay", "r0c0")
    raises(builder, "human", "'transitions'", "grid")


def test_only_terminal_initial_progress_is_an_invalid_task():
    # A check only the Rust core makes; it must surface as InvalidTaskError too.
    raises(spec_with(environment__initial="full"), "initial.environment", "terminal")


def test_nothing_half_built_escapes():
    b = tiny_builder().human_transition("c1", "left", {"c0": 0.5})
    before = b.spec
    result = None
    with pytest.raises(InvalidTaskError):
        result = b.build()
    assert result is None and b.spec == before  # a failed build changes nothing
    fixed = TaskBuilder.from_spec({**before, "human": tiny_builder().spec["human"]}).build()
    assert isinstance(fixed, Task) and fixed.sizes == (3, 3, 2)
