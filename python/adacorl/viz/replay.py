"""Episode replays: what the report's animation draws, step by step.

:func:`episode_frames` turns an episode into plain JSON-able data: the layout once, then one
frame per state with each agent's state by name, the environment's progress, both actions,
the safety stop, the robot's belief over the human's intent and what either of them said.
A kitchen-like task (a human on a grid of landmarks, a robot arm on a joint-angle grid with
macro actions; :mod:`adacorl.task`'s ``human_grid`` and ``robot_joint_grid`` sections) is
drawn as the kitchen; any other task (its own explicit states) is replayed state by state:
the layout is ``{"kind": "states"}`` and the page shows the states by name step by step.
The browser side (``replay.js``) only draws it.
"""

from __future__ import annotations

import re
from typing import Any, Sequence

import numpy as np

from ..errors import InvalidDataError, InvalidModelError
from ..task import Task

__all__ = ["episode_frames", "layout_of"]

_CELL = re.compile(r"^r(\d+)c(\d+)$")
_JOINTS = re.compile(r"^q(\d+(?:\.\d+)*)$")


def _is_kitchen(task: Task) -> bool:
    spec = task.spec
    return (spec.get("human", {}).get("grid") is not None
            and spec.get("robot", {}).get("joint_grid") is not None)


def layout_of(task: Task) -> dict:
    """The drawable layout of ``task``: for a kitchen-like task (module docs) its grid size,
    landmarks, arm joints and named poses (``"kind": "kitchen"``); for any other task
    ``{"kind": "states", ...}`` with the agents' names, replayed state by state."""
    if not isinstance(task, Task):
        raise InvalidModelError(f"task: expected an adacorl.task.Task, got {type(task).__name__}")
    if not _is_kitchen(task):
        return {"kind": "states", "task": task.name,
                "factors": ["human", "robot", "environment"]}
    spec = task.spec
    grid, arm = spec["human"]["grid"], spec["robot"]["joint_grid"]
    landmarks = [{"name": n, "r": int(rc[0]), "c": int(rc[1])}
                 for n, rc in grid.get("landmarks", {}).items()]
    return {"kind": "kitchen", "rows": int(grid["rows"]), "cols": int(grid["cols"]),
            "blocked": [list(map(int, b)) for b in grid.get("blocked", [])],
            "landmarks": landmarks, "joints": [int(j) for j in arm["joints"]],
            "poses": {n: [int(v) for v in p] for n, p in arm.get("poses", {}).items()},
            "regions": {n: r["box"] for n, r in arm.get("regions", {}).items() if "box" in r}}


def _human_cells(task: Task) -> list[list[int]]:
    cells = []
    for name in task.human.states:
        m = _CELL.match(name)
        if m is None:
            raise InvalidModelError(f"task: human state {name!r} is not a grid cell 'r<row>c<col>'")
        cells.append([int(m.group(1)), int(m.group(2))])
    return cells


def _arm_joints(task: Task, layout: dict) -> list[list[int]]:
    """Joint angles per robot state; a macro's progress states sit at the macro's pose."""
    macros = {m["name"]: m["pose"] for m in task.spec["robot"]["joint_grid"].get("macros", [])}
    out = []
    for name in task.robot.states:
        m = _JOINTS.match(name)
        if m is not None:
            out.append([int(v) for v in m.group(1).split(".")])
            continue
        macro = name.split("@")[0]
        if macro not in macros or macros[macro] not in layout["poses"]:
            raise InvalidModelError(f"task: robot state {name!r} is neither a joint "
                                    "configuration nor a macro's progress")
        out.append(list(layout["poses"][macros[macro]]))
    return out


def _name(names: Sequence[str], i) -> str:
    i = int(i)
    return names[i] if 0 <= i < len(names) else str(i)


def _col(record, name: str, n: int) -> np.ndarray:
    a = np.asarray(getattr(record, name))
    if a.shape[0] != n:
        raise InvalidDataError(f"record.{name}: expected {n} entries, got {a.shape[0]}")
    return a


def episode_frames(task: Task, record, *, latent_names: Sequence[str] | None = None,
                   robot_actions: Sequence[str] | None = None, dt: float = 0.3,
                   title: str = "episode") -> dict[str, Any]:
    """The replay data of one episode (module docs).

    ``record`` is an :class:`adacorl.sim.EpisodeRecord` (or any object with its arrays);
    ``robot_actions`` names the robot's actions when the model has more than the task
    (a communicating robot's messages: ``CommModel.actions``), and a robot action that is
    not one of the task's is shown as a message. ``dt`` is the step's duration in seconds.
    """
    layout = layout_of(task)
    kitchen = layout["kind"] == "kitchen"
    cells, joints = (_human_cells(task), _arm_joints(task, layout)) if kitchen else (None, None)
    acts_r = list(robot_actions) if robot_actions is not None else list(task.robot.actions)
    task_acts = set(task.robot.actions)
    n = int(np.asarray(record.reward).shape[0])
    human, robot, env = (_col(record, f, n + 1) for f in ("human", "robot", "env"))
    belief = np.asarray(record.belief, dtype=np.float64)
    if belief.ndim != 2 or belief.shape[0] != n + 1:
        raise InvalidDataError(f"record.belief: expected shape ({n + 1}, K), got {belief.shape}")
    K = belief.shape[1]
    names = list(latent_names) if latent_names is not None else [f"x{k}" for k in range(K)]
    if len(names) != K:
        raise InvalidDataError(f"latent_names: {K} latent states need {K} names, got {len(names)}")
    latent = _col(record, "latent", n + 1)
    ah, ar = _col(record, "human_action", n), _col(record, "robot_executed", n)
    reward, stop = _col(record, "reward", n), _col(record, "safety_stop", n)
    said = _col(record, "said", n) if hasattr(record, "said") else np.full(n, -1)
    env_names = task.environment.states
    frames = []
    total = 0.0
    for t in range(n + 1):
        f: dict[str, Any] = {
            "t": t, "time_s": round(t * dt, 3),
            "human_state": _name(task.human.states, human[t]),
            "robot_state": _name(task.robot.states, robot[t]),
            "env": _name(env_names, env[t]),
            "belief": [round(float(p), 4) for p in belief[t]],
            "latent": int(latent[t]), "total_reward": round(total, 3),
        }
        if kitchen:
            f.update(human=cells[int(human[t])], arm=joints[int(robot[t])])
        if t < n:
            a = acts_r[int(ar[t])]
            total += float(reward[t])
            f.update(human_action=task.human.actions[int(ah[t])], robot_action=a,
                     message=None if a in task_acts else a, stop=bool(stop[t]),
                     reward=float(reward[t]),
                     said=names[int(said[t])] if 0 <= int(said[t]) < K else None)
        frames.append(f)
    return {"title": title, "layout": layout, "latent_names": names, "dt": dt,
            "steps": n, "frames": frames}
