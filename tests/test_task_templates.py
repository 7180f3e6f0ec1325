"""adacorl.task.templates: grid, joint_grid and flags against independent re-implementations,
and the kitchen built from them."""

import itertools

import numpy as np
import pytest

from adacorl.domains.kitchen import SharedWorkspace
from adacorl.domains.sandwich import SandwichTask
from adacorl.errors import InvalidTaskError
from adacorl.task import compile_spec
from adacorl.task.templates import flags, grid, joint_grid


def rows_of(f, c=0):
    """{(s, a): {(next, event): p}} of a factor's table (context c)."""
    out = {}
    for s in range(f.n_states):
        for a in range(f.n_actions):
            d = {}
            for n, p, e in zip(f.next[c, s, a], f.prob[c, s, a], f.event[c, s, a]):
                if p > 0:
                    d[(int(n), f.events[e])] = d.get((int(n), f.events[e]), 0.0) + float(p)
            out[(s, a)] = d
    return out


def approx_rows(got, want):
    assert got.keys() == want.keys()
    for k in want:
        assert got[k] == pytest.approx(want[k], abs=1e-12), k


# --------------------------------------------------------------------------- grid
ROWS, COLS, BLOCKED = 3, 4, {(1, 1), (1, 2)}
ACTIONS = ("up", "down", "left", "right", "stay", "work")
LANDMARKS = {"sink": [0, 3], "door": [2, 0]}
EVENTS = [{"at": "sink", "action": "work", "event": "washing"},
          {"at": "r2c3", "action": "stay", "event": "resting"},
          {"at": "row2", "action": "down", "event": "bump"},
          {"at": "door", "action": "right", "event": "leaving"}]


def grid_oracle(slip):
    cells = [(r, c) for r in range(ROWS) for c in range(COLS) if (r, c) not in BLOCKED]
    step = {"up": (-1, 0), "down": (1, 0), "left": (0, -1), "right": (0, 1)}
    want = {}
    for s, (r, c) in enumerate(cells):
        for a, name in enumerate(ACTIONS):
            ev = "none"
            if name == "work" and (r, c) == (0, 3):
                ev = "washing"
            if name == "stay" and (r, c) == (2, 3):
                ev = "resting"
            if name == "down" and r == 2:
                ev = "bump"
            if name == "right" and (r, c) == (2, 0):
                ev = "leaving"  # on both outcomes of a move that may slip
            dr, dc = step.get(name, (0, 0))
            t = (r + dr, c + dc) if (r + dr, c + dc) in cells else (r, c)
            t = cells.index(t)
            want[(s, a)] = ({(t, ev): 1 - slip, (s, ev): slip} if t != s and slip
                            else {(t, ev): 1.0})
    return cells, want


@pytest.mark.parametrize("slip", [0.0, 0.25])
def test_grid_moves_walls_blocked_slip_and_events(slip):
    f = grid("human", rows=ROWS, cols=COLS, blocked=[list(b) for b in BLOCKED], slip=slip,
             actions=ACTIONS, landmarks=LANDMARKS, events=EVENTS)
    cells, want = grid_oracle(slip)
    assert f.states == tuple(f"r{r}c{c}" for r, c in cells)  # row-major, blocked left out
    assert f.actions == ACTIONS
    assert set(f.events) == {"none", "washing", "resting", "bump", "leaving"} and f.events[0] == "none"
    approx_rows(rows_of(f), want)
    np.testing.assert_allclose(f.dense().sum(axis=2), 1.0)
    assert f.prob.shape[3] == (2 if slip else 1)


def test_grid_groups_are_rows_columns_and_landmarks():
    f = grid("human", rows=ROWS, cols=COLS, blocked=[list(b) for b in BLOCKED],
             landmarks=LANDMARKS)
    names = f.states
    for r in range(ROWS):
        assert [names[i] for i in f.groups[f"row{r}"]] == [
            f"r{r}c{c}" for c in range(COLS) if (r, c) not in BLOCKED]
    for c in range(COLS):
        assert [names[i] for i in f.groups[f"col{c}"]] == [
            f"r{r}c{c}" for r in range(ROWS) if (r, c) not in BLOCKED]
    assert [names[i] for i in f.groups["sink"]] == ["r0c3"]
    assert [names[i] for i in f.groups["door"]] == ["r2c0"]


def test_grid_in_a_task_with_extra_groups_and_initial():
    spec = {"human": {"grid": {"rows": 2, "cols": 2, "landmarks": {"desk": [1, 1]}},
                      "groups": {"left": ["col0"], "corner": ["desk", "r0c1"]},
                      "initial": "left"},
            "robot": {"states": ["r"], "actions": ["w"], "default": "stay"},
            "environment": {"states": ["go", "done"], "terminal": ["done"]}}
    task = compile_spec(spec)
    g = task.human.groups
    assert g["left"].tolist() == [0, 2] and g["corner"].tolist() == [1, 3]
    np.testing.assert_allclose(task.initial[0], [0.5, 0, 0.5, 0])


def test_grid_landmark_on_a_blocked_cell():
    with pytest.raises(InvalidTaskError, match=r"human.landmarks.sink: \[1, 1\] is not a free"):
        grid("human", rows=3, cols=3, blocked=[[1, 1]], landmarks={"sink": [1, 1]})


# --------------------------------------------------------------------------- joint grid
JOINTS = (3, 2, 2)
POSES = {"tap": [0, 0, 0], "cup": [2, 1, 0], "top": [1, 1, 1]}
MACROS = [{"name": "pour", "pose": "cup", "steps": 3, "event": "poured"},
          {"name": "tap_it", "pose": "tap", "steps": 1, "event": "tapped"}]
REGIONS = {"near_cup": {"box": [[1, 2], [1, 1], [0, 1]]},
           "low_left": {"box": [[0, 0], [0, 1], [0, 0]]}}
CFGS = list(itertools.product(*map(range, JOINTS)))
JNAMES = ["q%d.%d.%d" % q for q in CFGS] + ["pour@1", "pour@2"]
JACTIONS = ["j1+", "j1-", "j2+", "j2-", "j3+", "j3-", "wait", "use"]


def joint_oracle(name, action):
    """(next state name, event) of the arm, from the template's description."""
    if "@" in name:
        k = int(name.split("@")[1])
        if action == "wait":
            return name, "none"
        if action == "use":
            return ("q2.1.0", "poured") if k == 2 else (f"pour@{k + 1}", "none")
        name = "q2.1.0"  # a move aborts: as from the pose
    q = [int(v) for v in name[1:].split(".")]
    if action in ("wait", "use"):
        if action == "use" and q == POSES["cup"]:
            return "pour@1", "none"
        return name, ("tapped" if action == "use" and q == POSES["tap"] else "none")
    j, d = int(action[1]) - 1, (1 if action[2] == "+" else -1)
    q[j] = min(max(q[j] + d, 0), JOINTS[j] - 1)  # clamped at the limits
    return "q%d.%d.%d" % tuple(q), "none"


def make_joint_grid(**kw):
    return joint_grid("robot", joints=JOINTS, poses=POSES, macros=MACROS, regions=REGIONS, **kw)


def test_joint_grid_moves_and_macros():
    jg = make_joint_grid()
    f = jg.factor
    assert list(f.states) == JNAMES and list(f.actions) == JACTIONS
    assert (jg.wait_action, jg.use_action) == (6, 7)
    want = {}
    for s, name in enumerate(JNAMES):
        for a, act in enumerate(JACTIONS):
            n2, ev = joint_oracle(name, act)
            want[(s, a)] = {(JNAMES.index(n2), ev): 1.0}
    approx_rows(rows_of(f), want)


def test_joint_grid_groups_poses_macros_and_regions():
    jg = make_joint_grid()
    g = {k: sorted(JNAMES[i] for i in v) for k, v in jg.factor.groups.items()}
    assert g["tap"] == ["q0.0.0"] and g["cup"] == ["q2.1.0"] and g["top"] == ["q1.1.1"]
    assert g["pour"] == ["pour@1", "pour@2", "q2.1.0"] and g["tap_it"] == ["q0.0.0"]
    inside = [n for n, q in zip(JNAMES, CFGS) if 1 <= q[0] <= 2 and q[1] == 1]
    assert g["near_cup"] == sorted(inside + ["pour@1", "pour@2"])  # the cup pose is inside
    assert g["low_left"] == ["q0.0.0", "q0.1.0"]  # tap_it has no progress states
    assert sorted(JNAMES[i] for i in jg.macro_states["pour"]) == g["pour"]


def test_paused_macro_holds_use_while_the_human_is_beside_it():
    macros = [dict(MACROS[0], paused_when_human_in=["r0c0"]), MACROS[1]]
    task = compile_spec({
        "human": {"grid": {"rows": 1, "cols": 3}},
        "robot": {"joint_grid": {"joints": list(JOINTS), "poses": POSES, "macros": macros}},
        "environment": {"states": ["todo", "done"], "terminal": ["done"],
                        "transitions": [{"state": "todo", "on": "poured", "next": "done"}]}})
    ctx = task.robot_context
    assert task.robot.n_contexts == 2 and ctx[1] == ctx[2] != ctx[0]
    free, paused = rows_of(task.robot, int(ctx[1])), rows_of(task.robot, int(ctx[0]))
    approx_rows(free, rows_of(make_joint_grid().factor))
    use = JACTIONS.index("use")
    for (s, a), row in free.items():
        if a == use and JNAMES[s] in ("q2.1.0", "pour@1", "pour@2"):
            assert paused[(s, a)] == {(s, "none"): 1.0}
        else:
            assert paused[(s, a)] == row


# --------------------------------------------------------------------------- flags
RULES = [
    {"on": "fill", "if": {"a": False, "n": ">=1"}, "then": {"a": True, "n": "-1"}},
    {"on": "fill", "if": {"b": False, "n": ">=1"}, "then": {"b": True, "n": "-1"}},
    {"on": "refill", "then": {"n": 2}},
    {"on": "spill", "if": {"n": [1, 2]}, "then": {"n": "-1"}},
    {"on": "boost", "if": {"n": "<2"}, "then": {"n": "+1"}},
    {"on": "reset", "if": {"a": True}, "then": {"a": False, "b": False}},
]


def flags_oracle(ev, a, b, n):
    if ev == "fill" and not a and n >= 1:
        return 1, b, n - 1
    if ev == "fill" and not b and n >= 1:  # only when the first rule did not apply
        return a, 1, n - 1
    if ev == "refill":
        return a, b, 2
    if ev == "spill" and 1 <= n <= 2:
        return a, b, n - 1
    if ev == "boost" and n < 2:
        return a, b, n + 1
    if ev == "reset" and a:
        return 0, 0, n
    return a, b, n


def make_flags(**kw):
    return flags("environment", flags=["a", "b"], counters={"n": 2}, initial={"n": 2},
                 rules=RULES, **kw)


@pytest.mark.parametrize("mode", ["all", "any"])
def test_flags_rules_first_match_and_terminal(mode):
    fe = make_flags(terminal={mode: ["a", "b"]})
    vals = [tuple(int(x) for x in v) for v in fe.values]
    assert fe.columns == ("a", "b", "n")
    assert sorted(vals) == sorted(itertools.product((0, 1), (0, 1), range(3)))
    assert vals[fe.initial] == (0, 0, 2) and fe.state(a=0, b=0, n=2) == fe.initial
    assert sorted(fe.effects) == ["boost", "fill", "refill", "reset", "spill"]
    for ev, out in fe.effects.items():
        for s, v in enumerate(vals):
            assert vals[out[s]] == flags_oracle(ev, *v), (ev, v)
    join = all if mode == "all" else any
    np.testing.assert_array_equal(fe.terminal, [join((a, b)) for a, b, _ in vals])


def test_counter_with_min_and_default_initial():
    fe = flags("environment", counters={"m": [1, 3]}, rules=[{"on": "up", "if": {"m": "<3"},
                                                            "then": {"m": "+1"}}])
    assert [int(v[0]) for v in fe.values] == [1, 2, 3] and fe.initial == 0
    assert fe.effects["up"].tolist() == [1, 2, 2]
    assert not fe.terminal.any()


def test_flags_in_a_task_drive_progress_and_flag_rewards():
    task = compile_spec({
        "human": {"states": ["h"], "actions": ["idle"], "default": "stay"},
        "robot": {"states": ["r"], "actions": list(sorted(make_flags().effects)) + ["idle"],
                  "default": "stay",
                  "transitions": [{"state": "r", "action": ev, "next": "r", "event": ev}
                                  for ev in sorted(make_flags().effects)]},
        "environment": {"flags": {"flags": ["a", "b"], "counters": {"n": 2},
                                  "initial": {"n": 2}, "rules": RULES,
                                  "terminal": {"all": ["a", "b"]}}},
        "reward": {"flag_set": {"a": 3.0}}})
    fe = make_flags(terminal={"all": ["a", "b"]})
    vals = [tuple(int(x) for x in v) for v in fe.values]
    np.testing.assert_array_equal(task.terminal, fe.terminal)
    np.testing.assert_array_equal(task.initial[2], np.eye(len(vals))[fe.initial])
    assert [vals[i] for i in task.environment.groups["a"]] == [v for v in vals if v[0]]
    for ar, ev in enumerate(task.robot.actions):
        for e, v in enumerate(vals):
            if fe.terminal[e]:
                continue
            (_, _, es, ps, rps), = [task.core.successors(0, 0, e, 0, ar)]
            want = flags_oracle(ev, *v) if ev != "idle" else v
            assert [vals[i] for i in es] == [want] and ps.tolist() == [1.0]
            assert rps.tolist() == [3.0 if (v[0], want[0]) == (0, 1) else 0.0]


# --------------------------------------------------------------------------- kitchen
@pytest.fixture(scope="module")
def kitchen():
    return SharedWorkspace().task


def test_kitchen_human_is_the_sandwich_maker(kitchen):
    ref = SandwichTask(width=4, height=3, stations=((2, 1), (0, 0), (0, 1), (0, 2), (0, 3)))
    np.testing.assert_array_equal(kitchen.human_T_s(), ref.T_s)


@pytest.mark.parametrize("small", [False, True], ids=["full", "small"])
def test_kitchen_sizes(kitchen, small):
    k = SharedWorkspace.small() if small else SharedWorkspace()
    task = k.task if small else kitchen
    cfg = int(np.prod(k.joints))
    robot = cfg + k.n_cups * (k.pour_steps - 1) + (k.refill_steps - 1)
    assert (12, robot, 2 ** k.n_cups * (k.capacity + 1)) == task.sizes
    assert task.sizes == ((12, 105, 32) if small else (12, 4648, 32))
    np.testing.assert_allclose(task.robot.prob.sum(axis=3), 1.0)


# --------------------------------------------------------------------------- bad input
def test_macro_with_unknown_pose():
    with pytest.raises(InvalidTaskError, match=r"robot.macros\[0\].pose: unknown pose 'sink'"):
        joint_grid("robot", joints=[2], poses={"a": [0]},
                   macros=[{"name": "m", "pose": "sink", "steps": 2, "event": "e"}])


@pytest.mark.parametrize("poses,second", [({"a": [0]}, "a"), ({"a": [0], "b": [0]}, "b")],
                         ids=["same_name", "same_joint_values"])
def test_two_macros_at_one_pose(poses, second):
    macros = [{"name": "m1", "pose": "a", "steps": 2, "event": "e1"},
              {"name": "m2", "pose": second, "steps": 2, "event": "e2"}]
    with pytest.raises(InvalidTaskError,
                       match=rf"robot.macros\[1\].pose: pose '{second}' already has a macro"):
        joint_grid("robot", joints=[2], poses=poses, macros=macros)


def test_flags_counter_going_out_of_range():
    with pytest.raises(InvalidTaskError) as info:
        flags("environment", counters={"n": 2}, rules=[{"on": "e", "then": {"n": "+1"}}])
    msg = str(info.value)
    for part in ("environment.rules[0].then", "takes n to 3", "'n=2'", "[0, 2]"):
        assert part in msg, msg


@pytest.mark.parametrize("bad", ["+x", "", "2"])
def test_flags_malformed_counter_change(bad):
    with pytest.raises(InvalidTaskError, match=r"environment.rules\[0\].then.n: expected"):
        flags("environment", counters={"n": 2}, rules=[{"on": "e", "then": {"n": bad}}])
