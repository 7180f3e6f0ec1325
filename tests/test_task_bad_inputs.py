"""Task files and the builder refuse every bad input with a ValueError subclass naming
the part (and on the CLI one line ``error: ...``, exit 2): sizes that cannot fit are refused
before anything is allocated, deep nesting, malformed pairs, zero or negative counts,
duplicate names."""

from __future__ import annotations

import copy
import time

import pytest
from typer.testing import CliRunner

from adacorl.cli import app
from adacorl.errors import InvalidTaskError
from adacorl.task import TaskBuilder, compile_spec, load_task

RUN = CliRunner()

BASE = {
    "name": "t", "discount": 0.95,
    "human": {"states": ["a", "b"], "actions": ["stay"], "default": "stay"},
    "robot": {"states": ["home", "out"], "actions": ["wait"], "default": "stay"},
    "environment": {"states": ["todo", "done"], "terminal": ["done"]},
}


def _with(path: str, value):
    spec = copy.deepcopy(BASE)
    *head, last = path.split(".")
    d = spec
    for k in head:
        d = d.setdefault(k, {})
    d[last] = value
    return spec


@pytest.mark.parametrize("path, value, match", [
    ("human.states", 10**12, r"human.states: 1,000,000,000,000 states is more than a task "
                             r"can hold \(at most 10,000,000\)"),
    ("human.states", 0, r"human.states: a count must be at least 1, got 0"),
    ("human.states", -4, r"human.states: a count must be at least 1, got -4"),
    ("robot.states", ["home", "out", "home"], r"robot.states: the name 'home' is given twice"),
    ("human", {"grid": {"rows": 10**6, "cols": 10**6}},
     r"human.grid: 1,000,000,000,000 cells \(1,000,000 x 1,000,000\) is more than"),
    ("human", {"grid": {"rows": 0, "cols": 3}}, r"human.grid.rows: 0 is outside >= 1"),
    ("robot", {"joint_grid": {"joints": [10**4, 10**4, 10**4], "poses": {}}},
     r"robot.joint_grid.joints: 1,000,000,000,000 joint configurations"),
    ("robot", {"joint_grid": {"joints": [2**40] * 4, "poses": {}}},
     r"joint configurations .* is more than"),  # past 2^64: no silent wrap-around
    ("robot", {"joint_grid": {"joints": 5, "poses": {}}},
     r"robot.joint_grid.joints: expected a list of joint sizes, got 5"),
    ("environment", {"flags": {"flags": [f"f{i}" for i in range(64)]}},
     r"environment.flags: about 10\^19 progress states \(64 flags, 0 counters\)"),
    ("environment", {"flags": {"counters": {"n": ["0", 3]}}},
     r"environment.counters.n\[0\]: expected an integer, got '0'"),
])
def test_bad_task_parts_are_named(path, value, match):
    t0 = time.perf_counter()
    with pytest.raises(InvalidTaskError, match=match) as info:
        compile_spec(_with(path, value))
    assert isinstance(info.value, ValueError)
    assert time.perf_counter() - t0 < 5  # refused from the sizes, nothing allocated


def test_a_joint_task_too_large_is_refused_before_building():
    spec = _with("human.states", 5_000_000)
    spec["robot"]["states"] = 5_000
    spec["robot"]["default"] = "stay"
    with pytest.raises(InvalidTaskError, match=r"task: 50,000,000,000 joint states "
                                               r"\(5,000,000 x 5,000 x 2\)"):
        compile_spec(spec)


def test_deep_nesting_is_named_not_a_recursion_error(tmp_path):
    p = tmp_path / "deep.yaml"
    p.write_text("human: " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(InvalidTaskError, match="deep.yaml: nested too deeply"):
        load_task(p)
    deep: list = []
    for _ in range(5000):
        deep = [deep]
    with pytest.raises(InvalidTaskError, match="nested too deeply"):
        compile_spec({**BASE, "reward": {"step": deep}})


@pytest.mark.parametrize("text, match", [
    ("human: {states: 1000000000000, actions: [s]}\nrobot: {states: [r], actions: [w]}\n"
     "environment: {states: [e]}\n", "human.states: 1,000,000,000,000 states"),
    ("human: " + "[" * 3000 + "]" * 3000 + "\n", "nested too deeply"),
    ("human: {states: [a, a], actions: [s]}\nrobot: {states: [r], actions: [w]}\n"
     "environment: {states: [e]}\n", "the name 'a' is given twice"),
])
def test_the_cli_prints_one_line_and_exits_2(tmp_path, text, match):
    p = tmp_path / "task.yaml"
    p.write_text(text)
    res = RUN.invoke(app, ["simulate", "--task", str(p), "-o", str(tmp_path / "o"), "--quiet"])
    assert res.exit_code == 2, res.output
    assert res.output.startswith("error: ") and match in res.output
    assert res.output.count("\n") == 1 and "Traceback" not in res.output


def test_the_builder_names_a_malformed_safety_pair():
    b = TaskBuilder("t").human(["a"], ["s"])
    with pytest.raises(InvalidTaskError, match=r"safety.near\[1\]: expected a pair \(human "
                                               r"states, robot states\), got \('a',\)"):
        b.safety([("a", "r"), ("a",)])
