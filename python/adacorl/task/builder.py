"""A small builder for tasks: the calls of a task file, from Python.

Every call records a section of the task's specification (:mod:`adacorl.task.spec`), so a
built task can be written to a TOML or YAML file and read back unchanged::

    task = (TaskBuilder("handoff", discount=0.95)
            .human(["left", "right"], ["stay", "move"], events=["working"])
            .human_transition("*", "stay", "=")  # "=" : stay where you are
            ...
            .build())

Validation happens once, in :meth:`TaskBuilder.build` (errors name the section, the state
and the action at fault).
"""

from __future__ import annotations

import copy
from typing import Any, Mapping, Sequence

from ..errors import InvalidTaskError
from .model import Task
from .spec import compile_spec, plain

__all__ = ["TaskBuilder"]


def _seq(v: Any) -> Any:
    """A list, range or tuple as a list; anything else as given, for the compiler to name
    (``human.grid.blocked: expected a list, got 5``) instead of a TypeError here."""
    return list(v) if isinstance(v, (list, tuple, range)) else v


def _map(v: Any) -> Any:
    """A mapping as a dict (None: empty); anything else as given, for the compiler to name."""
    if v is None:
        return {}
    return dict(v) if isinstance(v, Mapping) else v


class TaskBuilder:
    """Collects a task specification section by section; :meth:`build` compiles it."""

    def __init__(self, name: str = "task", *, discount: float = 0.95,
                 horizon: int | None = None):
        self._spec: dict[str, Any] = {"name": str(name), "discount": discount}
        if horizon is not None:
            self._spec["horizon"] = horizon

    @classmethod
    def from_spec(cls, spec: Mapping) -> "TaskBuilder":
        """A builder holding an existing specification (a task file's contents)."""
        b = cls.__new__(cls)
        b._spec = plain(spec)
        return b

    @property
    def spec(self) -> dict:
        """A copy of the specification collected so far."""
        return copy.deepcopy(self._spec)

    def _section(self, key: str, value: dict) -> "TaskBuilder":
        self._spec[key] = plain(value)
        return self

    def _rows(self, key: str, call: str, row: dict) -> "TaskBuilder":
        if key not in self._spec:
            raise InvalidTaskError(f"{call}: define the {key} factor first")
        self._spec[key].setdefault("transitions", []).append(plain(row))
        return self

    # ------------------------------------------------------------------ human
    def human_grid(self, rows: int, cols: int, *, blocked: Sequence = (), slip: float = 0.0,
                   actions: Sequence[str] = ("up", "down", "left", "right", "stay"),
                   landmarks: Mapping[str, Sequence[int]] | None = None,
                   events: Sequence[Mapping] = (), initial: Any = None,
                   groups: Mapping[str, Any] | None = None) -> "TaskBuilder":
        """The human walks on a grid (:func:`adacorl.task.templates.grid`)."""
        g = dict(rows=rows, cols=cols, blocked=_seq(blocked), slip=slip, actions=_seq(actions),
                 landmarks=_map(landmarks), events=_seq(events))
        sec: dict[str, Any] = {"grid": g}
        if initial is not None:
            sec["initial"] = initial
        if groups:
            sec["groups"] = _map(groups)
        return self._section("human", sec)

    def human(self, states: Sequence[str] | int, actions: Sequence[str] | int, *,
              events: Sequence[str] = (), groups: Mapping[str, Any] | None = None,
              initial: Any = None, default: str | None = None) -> "TaskBuilder":
        """An explicit human factor; add rows with :meth:`human_transition`."""
        sec: dict[str, Any] = {"states": _seq(states), "actions": _seq(actions),
                               "events": _seq(events), "transitions": []}
        for k, v in (("groups", groups), ("initial", initial), ("default", default)):
            if v is not None:
                sec[k] = v
        return self._section("human", sec)

    def human_transition(self, state: Any, action: Any, next: Any, *,
                         event: str | None = None) -> "TaskBuilder":
        row = {"state": state, "action": action, "next": next}
        if event is not None:
            row["event"] = event
        return self._rows("human", "human_transition", row)

    # ------------------------------------------------------------------ robot
    def robot_joint_grid(self, joints: Sequence[int], poses: Mapping[str, Sequence[int]], *,
                         macros: Sequence[Mapping] = (), regions: Mapping[str, Any] | None = None,
                         wait: str = "wait", use: str = "use",
                         initial: Any = None) -> "TaskBuilder":
        """The robot is an arm on a joint-angle grid with macro actions
        (:func:`adacorl.task.templates.joint_grid`)."""
        jg = dict(joints=_seq(joints), poses=_map(poses), macros=_seq(macros),
                  regions=_map(regions), wait=wait, use=use)
        sec: dict[str, Any] = {"joint_grid": jg}
        if initial is not None:
            sec["initial"] = initial
        return self._section("robot", sec)

    def robot(self, states: Sequence[str] | int, actions: Sequence[str] | int, *,
              wait: Any = None, events: Sequence[str] = (),
              groups: Mapping[str, Any] | None = None, initial: Any = None,
              default: str | None = None) -> "TaskBuilder":
        """An explicit robot factor; add rows with :meth:`robot_transition`. ``wait`` names
        the no-op the safety stop executes."""
        sec: dict[str, Any] = {"states": _seq(states), "actions": _seq(actions),
                               "events": _seq(events), "transitions": []}
        for k, v in (("wait", wait), ("groups", groups), ("initial", initial),
                     ("default", default)):
            if v is not None:
                sec[k] = v
        return self._section("robot", sec)

    def robot_transition(self, state: Any, action: Any, next: Any, *, event: str | None = None,
                         when_human_in: Any = None) -> "TaskBuilder":
        """A robot row; with ``when_human_in`` it applies only while the human is there."""
        row: dict[str, Any] = {"state": state, "action": action, "next": next}
        if event is not None:
            row["event"] = event
        if when_human_in is not None:
            row["when_human_in"] = when_human_in
        return self._rows("robot", "robot_transition", row)

    # ------------------------------------------------------------------ environment
    def environment_flags(self, flags: Sequence[str] = (), counters: Mapping | None = None, *,
                          initial: Mapping | None = None, rules: Sequence[Mapping] = (),
                          terminal: Mapping | None = None) -> "TaskBuilder":
        """Task progress as flags and counters (:func:`adacorl.task.templates.flags`)."""
        fl = dict(flags=_seq(flags), counters=_map(counters), initial=_map(initial),
                  rules=_seq(rules))
        if terminal is not None:
            fl["terminal"] = _map(terminal)
        return self._section("environment", {"flags": fl})

    def environment(self, states: Sequence[str] | int, *, terminal: Any = (),
                    initial: Any = None, groups: Mapping | None = None) -> "TaskBuilder":
        """An explicit environment factor; add rows with :meth:`environment_transition`."""
        sec: dict[str, Any] = {"states": _seq(states), "terminal": _seq(terminal),
                               "transitions": []}
        for k, v in (("initial", initial), ("groups", groups)):
            if v is not None:
                sec[k] = v
        return self._section("environment", sec)

    def environment_transition(self, state: Any, on: str, next: Any) -> "TaskBuilder":
        """Progress ``state`` becomes ``next`` when the event ``on`` is raised."""
        return self._rows("environment", "environment_transition",
                          {"state": state, "on": on, "next": next})

    # ------------------------------------------------------------------ coupling, reward
    def safety(self, near: Sequence[tuple[Any, Any]] = (), *, halt: bool = True) -> "TaskBuilder":
        """The safety radius: pairs ``(human states, robot states)`` that are too close.
        With ``halt`` the robot's model includes the safety stop (it holds while near)."""
        pairs = []
        near = _seq(near)
        if not isinstance(near, list):
            raise InvalidTaskError(f"safety.near: expected a list of pairs, got {near!r:.60}")
        for i, pair in enumerate(near):
            if isinstance(pair, (str, bytes)) or not isinstance(pair, (list, tuple)) or len(
                    pair) != 2:
                raise InvalidTaskError(f"safety.near[{i}]: expected a pair (human states, "
                                       f"robot states), got {pair!r}")
            pairs.append({"human_in": pair[0], "robot_in": pair[1]})
        return self._section("safety", {"near": pairs, "halt": halt})

    def reward(self, *, step: Any = 0.0, near: float = 0.0, proximity: Sequence[Mapping] = (),
               human_action: Mapping | None = None, robot_action: Mapping | None = None,
               progress: Sequence[Mapping] = (), flag_set: Mapping | None = None,
               counter_gain: Mapping | None = None) -> "TaskBuilder":
        """``step``: reward per step of unfinished progress; ``near``: per step within the
        safety radius; ``proximity``: more ``{human_in, robot_in, reward}``; action costs;
        ``progress``: ``{from, to, reward}`` on progress transitions; ``flag_set``: reward
        when a flag turns true; ``counter_gain``: reward per unit a counter rises."""
        sec: dict[str, Any] = {"step": step, "near": near}
        for k, v in (("proximity", _seq(proximity)), ("human_action", human_action),
                     ("robot_action", robot_action), ("progress", _seq(progress)),
                     ("flag_set", flag_set), ("counter_gain", counter_gain)):
            if v:
                sec[k] = v
        return self._section("reward", sec)

    def build(self) -> Task:
        """Validate and compile the task (errors name the part at fault)."""
        return compile_spec(self._spec)
