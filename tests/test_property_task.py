"""Properties of the task surfaces (issue: the inputs that still crash): whatever the task
specification, task file or builder call, the answer is a task or an adacorl error that is
a ValueError, promptly; never another
exception type, a MemoryError, a RecursionError or a hang. Bounded under the "ci" profile,
many more examples under `make fuzz` (tests/conftest.py)."""

from __future__ import annotations

import copy
import time

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from adacorl.errors import AdacorlError
from adacorl.task import TaskBuilder, compile_spec, load_task

FUNCTION_SCOPED = [HealthCheck.function_scoped_fixture]

# A small valid task: every mutation below starts from it, so most examples reach deep
# into the compiler rather than stopping at the first key.
BASE = {
    "name": "t", "discount": 0.95, "horizon": 20,
    "human": {"states": ["left", "mid", "right"], "actions": ["go", "work"],
              "transitions": [{"state": "*", "action": "go", "next": {"mid": 0.5, "=": 0.5}},
                              {"state": "*", "action": "work", "next": "=",
                               "event": "worked"}]},
    "robot": {"states": ["home", "reach"], "actions": ["wait", "move"], "wait": "wait",
              "transitions": [{"state": "*", "action": "wait", "next": "="},
                              {"state": "home", "action": "move", "next": "reach",
                               "event": "gave"},
                              {"state": "reach", "action": "move", "next": "home"}]},
    "environment": {"states": ["todo", "half", "done"], "terminal": ["done"],
                    "transitions": [{"state": "todo", "on": "gave", "next": "half"},
                                    {"state": "half", "on": "worked", "next": "done"}]},
    "safety": {"near": [{"human_in": ["mid"], "robot_in": ["reach"]}]},
    "reward": {"step": -1, "near": -5},
}
GRID = {"grid": {"rows": 2, "cols": 3, "landmarks": {"a": [0, 0]}}}
JOINTS = {"joint_grid": {"joints": [3, 2], "poses": {"p": [1, 1]},
                         "macros": [{"name": "m", "pose": "p", "steps": 2, "event": "gave"}]}}
FLAGS = {"flags": {"flags": ["x"], "counters": {"n": 2},
                   "rules": [{"on": "gave", "then": {"x": True}}], "terminal": {"all": ["x"]}}}

_huge = st.sampled_from([2**31, 2**40, 2**64, 10**12, -(2**62)])
_leaf = st.one_of(st.integers(-3, 6), _huge, st.floats(allow_nan=True, allow_infinity=True),
                  st.booleans(), st.none(), st.text(max_size=4),
                  st.sampled_from(["*", "=", "left", "mid", "home", "reach", "todo", "done",
                                   "gave", "worked", "go", "wait", "stay", "uniform"]))
_value = st.recursive(_leaf, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.sampled_from(
        ["state", "action", "next", "event", "to", "p", "on", "rows", "cols", "joints",
         "states", "actions", "human_in", "robot_in", "flags", "counters", "x"]), inner,
        max_size=3)), max_leaves=8)


def _paths(tree, prefix=()):
    """Every (path, value) of a nested tree, the root's children first."""
    out = []
    if isinstance(tree, dict):
        for k, v in tree.items():
            out.append((prefix + (k,), v))
            out += _paths(v, prefix + (k,))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            out.append((prefix + (i,), v))
            out += _paths(v, prefix + (i,))
    return out


def _set(tree, path, value):
    d = tree
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value


@st.composite
def task_specs(draw):
    spec = copy.deepcopy(BASE)
    for key, section in (("human", GRID), ("robot", JOINTS), ("environment", FLAGS)):
        if draw(st.integers(0, 3)) == 0:  # sometimes a template instead
            spec[key] = copy.deepcopy(section)
    if isinstance(spec["robot"], dict) and "joint_grid" in spec["robot"]:
        spec.pop("safety")
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(spec)
        path, _ = draw(st.sampled_from(paths))
        if draw(st.integers(0, 4)) == 0:  # drop the key or entry
            d = spec
            for k in path[:-1]:
                d = d[k]
            d.pop(path[-1]) if isinstance(d, dict) else d.pop(path[-1])
        else:
            _set(spec, path, draw(_value))
    return spec


def _check(call, where: str):
    t0 = time.perf_counter()
    try:
        value = call()
    except AdacorlError as exc:
        assert isinstance(exc, ValueError), repr(exc)
        event(f"{where}: {type(exc).__name__}")
        value = None
    else:
        event(f"{where}: ok")
    assert time.perf_counter() - t0 < 20, "no input may hang"
    return value


@given(spec=task_specs())
def test_random_task_specs_compile_or_name_the_part(spec):
    task = _check(lambda: compile_spec(spec), "spec")
    if task is not None:
        assert task.n_states == int(np.prod(task.sizes)) >= 1


@settings(suppress_health_check=FUNCTION_SCOPED)
@given(spec=task_specs(), fmt=st.sampled_from(["yaml", "toml"]))
def test_random_task_files_load_or_name_the_file(tmp_path, spec, fmt):
    path = tmp_path / f"task.{fmt}"
    if fmt == "toml":
        import tomli_w

        try:
            text = tomli_w.dumps(spec)
        except (TypeError, ValueError):
            return  # not representable in TOML (None, NaN keys): YAML covers those trees
    else:
        text = yaml.safe_dump(spec)
    path.write_text(text)
    try:
        load_task(path)
    except AdacorlError as exc:
        assert isinstance(exc, ValueError) and "task." in str(exc), str(exc)


_texts = st.one_of(st.text(max_size=30), st.sampled_from([
    "human: " + "[" * 2000 + "]" * 2000, "{", "human: {states: 1e400}", "human: !!python/none",
    "a: &x [*x]", "human: {states: [a, a]}", "- 1\n- 2\n"]))


@settings(suppress_health_check=FUNCTION_SCOPED)
@given(text=_texts, fmt=st.sampled_from(["yaml", "toml"]))
def test_random_task_file_texts_load_or_name_the_file(tmp_path, text, fmt):
    path = tmp_path / f"task.{fmt}"
    path.write_text(text)
    _check(lambda: load_task(path), "text")


_arg = st.one_of(_leaf, st.lists(_leaf, max_size=3), st.tuples(_leaf),
                 st.tuples(_leaf, _leaf), st.tuples(_leaf, _leaf, _leaf),
                 st.dictionaries(st.text(max_size=3), _leaf, max_size=2))


@given(calls=st.lists(st.tuples(st.sampled_from([
    "human", "human_grid", "robot", "robot_joint_grid", "environment", "environment_flags",
    "safety", "reward", "human_transition", "robot_transition", "environment_transition"]),
    st.lists(_arg, max_size=3)), max_size=5))
def test_random_builder_calls_build_or_name_the_part(calls):
    b = TaskBuilder("t")
    for name, args in calls:
        def call(name=name, args=args):
            try:
                return getattr(b, name)(*args)
            except TypeError as exc:  # a wrong Python signature is the caller's bug...
                if "positional argument" in str(exc) or "required" in str(exc):
                    return None  # ...not an input the builder must name
                raise
        _check(call, f"builder.{name}")
    _check(b.build, "build")
