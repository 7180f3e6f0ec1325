"""What the page is shown of the world: the human's cell, the arm over the table, the cups
(or handovers), the safety stop, and the robot's messages as sentences that name the
landmarks by their numbers (thesis Sec. 6.11.1: numbered labels ground the words)."""

from __future__ import annotations

from functools import lru_cache

from .robots import kitchen_of
from .studyfile import Study

__all__ = ["state_view", "message_text"]


@lru_cache(maxsize=16)
def _poses(study: Study) -> tuple[tuple[int, int, int], dict]:
    spec = kitchen_of(study).spec()
    robot = spec["robot"]
    grid = robot.get("joint_grid", robot)
    joints = tuple(kitchen_of(study).joints)
    poses = dict(grid.get("poses", {}))
    macros = {m["name"]: poses.get(m["pose"]) for m in grid.get("macros", [])}
    return joints, macros


def _arm(study: Study, name: str) -> dict:
    joints, macros = _poses(study)
    busy = None
    if name.startswith("q"):
        q = [int(v) for v in name[1:].split(".")]
    else:
        busy = name.split("@")[0]
        q = list(macros.get(busy) or [0, 0, 0])
    frac = [q[i] / max(joints[i] - 1, 1) for i in range(3)]
    return {"yaw": frac[0], "reach": frac[1], "height": frac[2], "busy": busy}


def state_view(study: Study, task, state) -> dict:
    """The page's picture of ``state = (s_H, s_R, s_E)`` of ``task`` (the world's)."""
    h, r, e = state
    cols = kitchen_of(study).human.width
    env = task.environment.states[e].split("|")
    filled = [] if env[0] == "-" else env[0].split("+")
    return {"human": [h // cols, h % cols], "arm": _arm(study, task.robot.states[r]),
            "filled": filled, "status": [s for s in env[1:] if "@" not in s],
            "stop": bool(task.core.near(h, r))}


def message_text(study: Study, name: str, layout: dict) -> str:
    """The robot's sentence for message ``name``."""
    marks = {m["name"].replace(" ", "_"): m["number"] for m in layout["landmarks"]}
    if name.startswith("inform_cup"):
        return f"I am going to pour at cup {name[len('inform_cup'):]}."
    if name == "ask" or name.startswith("ask"):
        return "Where are you going? Press the number of the place."
    if name.startswith("command_"):
        st = name[len("command_"):]
        return f"Please make the next sandwich at station {marks.get(st, st)}."
    return name.replace("_", " ")
