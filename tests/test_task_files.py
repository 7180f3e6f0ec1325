"""adacorl.task.io: task files in TOML and YAML (save_task / load_task / read_spec)."""

import numpy as np
import pytest

from adacorl.domains.kitchen import SharedWorkspace
from adacorl.errors import InvalidTaskError
from adacorl.task import load_task, read_spec, save_task
from test_task_builder import tiny_builder


def assert_same_task(a, b):
    for f in ("human", "robot", "environment"):
        fa, fb = getattr(a, f), getattr(b, f)
        assert (fa.states, fa.actions, fa.events) == (fb.states, fb.actions, fb.events)
        for arr in ("next", "prob", "event"):
            np.testing.assert_array_equal(getattr(fa, arr), getattr(fb, arr), err_msg=f)
        assert fa.groups.keys() == fb.groups.keys()
        for g in fa.groups:
            np.testing.assert_array_equal(fa.groups[g], fb.groups[g])
    for k in a.rewards:
        np.testing.assert_array_equal(a.rewards[k], b.rewards[k], err_msg=k)
    for x, y in zip(a.initial, b.initial):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a.robot_context, b.robot_context)
    np.testing.assert_array_equal(a.terminal, b.terminal)
    np.testing.assert_array_equal(a.safety, b.safety)
    assert (a.name, a.discount, a.horizon, a.robot_wait) == \
        (b.name, b.discount, b.horizon, b.robot_wait)


@pytest.mark.parametrize("suffix", [".toml", ".yaml", ".yml"])
def test_round_trip_gives_the_same_spec_and_tables(tmp_path, suffix):
    task = tiny_builder().build()
    path = save_task(task, tmp_path / f"tiny{suffix}")
    assert path.exists() and path.read_text().strip()
    back = load_task(path)
    assert back.spec == task.spec
    assert_same_task(task, back)
    assert task.save(tmp_path / f"again{suffix}").read_text() == path.read_text()


def test_toml_and_yaml_hold_the_same_tree(tmp_path):
    spec = SharedWorkspace.small().spec()
    trees = [read_spec(save_task(spec, tmp_path / f"k.{ext}")) for ext in ("toml", "yaml")]
    assert trees[0] == trees[1] == spec


def test_kitchen_spec_round_trips(tmp_path):
    k = SharedWorkspace.small()
    for ext in ("toml", "yaml"):
        back = load_task(save_task(k.task, tmp_path / f"kitchen.{ext}"))
        assert back.spec == k.task.spec
        assert_same_task(k.task, back)
    full = SharedWorkspace().spec()  # the full size as a tree only (no second compile)
    assert read_spec(save_task(full, tmp_path / "full.toml")) == full


HAND_TOML = """
name = "tiny"
discount = 0.9
horizon = 20

[human]
states = ["c0", "c1", "c2"]
actions = ["stay", "left", "right"]
events = ["working"]
initial = "c0"
transitions = [
  { state = "c0", action = "stay", next = "c0" },
  { state = "c1", action = "stay", next = "c1" },
  { state = "c2", action = "stay", next = "c2", event = "working" },
  { state = "c0", action = "left", next = "c0" },
  { state = "c1", action = "left", next = { c0 = 0.9, c1 = 0.1 } },
  { state = "c2", action = "left", next = { c1 = 0.9, c2 = 0.1 } },
  { state = "c0", action = "right", next = { c1 = 0.9, c0 = 0.1 } },
  { state = "c1", action = "right", next = [{ to = "c2", p = 0.9 }, { to = "c1", p = 0.1 }] },
  { state = "c2", action = "right", next = "c2" },
]

[robot]
states = ["home", "cup", "pouring"]
actions = ["wait", "move", "pour"]
wait = "wait"
default = "stay"
initial = "home"
groups = { at_cup = ["cup", "pouring"] }

[[robot.transitions]]
state = "home"
action = "move"
next = "cup"

[[robot.transitions]]
state = ["cup", "pouring"]
action = "move"
next = "home"

[[robot.transitions]]
state = "cup"
action = "pour"
next = "pouring"

[[robot.transitions]]
state = "pouring"
action = "pour"
next = [{ to = "cup", p = 0.8, event = "poured" }, { to = "pouring", p = 0.2 }]

[[robot.transitions]]
state = "pouring"
action = "pour"
next = "pouring"
when_human_in = ["c0"]

[environment]
states = ["empty", "full"]
terminal = ["full"]
initial = "empty"
transitions = [{ state = "empty", on = "poured", next = "full" }]

[safety]
near = [{ human_in = ["c1"], robot_in = "at_cup" }]
halt = true

[reward]
step = -1.0
near = -5.0
robot_action = { move = -0.1 }
progress = [{ from = "empty", to = "full", reward = 2.0 }]
"""

HAND_YAML = """
# YAML 1.1 would read the keys `on` and the state `off` as booleans; task files do not.
human: {states: [off, on], actions: [flip], default: stay, events: [flipped],
        transitions: [{state: off, action: flip, next: on, event: flipped}]}
robot: {states: [r], actions: [w], default: stay}
environment:
  states: [todo, done]
  terminal: [done]
  transitions:
    - {state: todo, on: flipped, next: done}
safety: {halt: yes}
"""


def test_hand_written_toml_loads(tmp_path):
    path = tmp_path / "hand.toml"
    path.write_text(HAND_TOML)
    assert_same_task(load_task(path), tiny_builder().build())


def test_hand_written_yaml_keeps_on_and_off_as_names(tmp_path):
    path = tmp_path / "hand.yaml"
    path.write_text(HAND_YAML.replace("halt: yes", "halt: true"))
    task = load_task(path)
    assert task.human.states == ("off", "on")
    _, _, es, ps, _ = task.core.successors(0, 0, 0, 0, 0)
    assert es.tolist() == [1] and ps.tolist() == [1.0]
    path.write_text(HAND_YAML)  # `yes` is not a boolean either
    with pytest.raises(InvalidTaskError, match="hand.yaml: safety.halt: expected true or false"):
        load_task(path)


# --------------------------------------------------------------------------- bad input
def test_bad_suffix(tmp_path):
    with pytest.raises(InvalidTaskError, match=r"path: .*task\.json.* must end in \.toml"):
        save_task(tiny_builder().build(), tmp_path / "task.json")
    assert not (tmp_path / "task.json").exists()
    (tmp_path / "task.txt").write_text("name = 'x'")
    with pytest.raises(InvalidTaskError, match=r"task\.txt.* must end in"):
        load_task(tmp_path / "task.txt")


def test_invalid_toml_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[human\nstates = [")
    with pytest.raises(InvalidTaskError, match=r"broken\.toml: not valid TOML"):
        load_task(path)


def test_missing_file(tmp_path):
    with pytest.raises(InvalidTaskError, match=r"path: cannot read .*nowhere\.yaml"):
        load_task(tmp_path / "nowhere.yaml")


def test_yaml_that_is_not_a_table(tmp_path):
    path = tmp_path / "list.yaml"
    path.write_text("- human\n- robot\n")
    with pytest.raises(InvalidTaskError, match=r"list\.yaml: expected a table of sections"):
        load_task(path)


def test_errors_inside_a_file_name_the_file_and_the_part(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(HAND_TOML.replace("c1 = 0.9, c0 = 0.1", "c1 = 0.9, c0 = 0.2"))
    with pytest.raises(InvalidTaskError) as info:
        load_task(path)
    msg = str(info.value)
    for part in ("bad.toml", "human.transitions[6]", "'c0'", "'right'", "sum to 1.1"):
        assert part in msg, msg
