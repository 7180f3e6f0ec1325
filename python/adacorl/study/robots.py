"""Each condition's robot, built once per process (a web server or a Dask worker), and a
new closed loop of it for each episode.

* Shared workspace (Ch. 6): the world is the communication task (the kitchen with the
  robot's messages); ``silent`` plans on the robot POMDP without messages, ``hand-crafted``
  adds the rules of Sec. 6.11.1 to that planner, ``pomdp`` plans actions and messages
  jointly (the models of :mod:`adacorl.experiments.table_6_1`).
* Handover (Ch. 5): the silent robot on the condition's human model (hand-crafted or an
  AMM learned with ``adacorl learn``).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from .studyfile import Condition, Study
from ._loop import DespotPolicy, ExternalTeammate, Loop, RulesPolicy

__all__ = ["kitchen_of", "Robot", "robot_for", "new_loop", "world_task_of", "Layout", "layout_of",
           "HUMAN_ACTIONS"]

HUMAN_ACTIONS = ("up", "down", "left", "right", "interact")


def kitchen_of(study: Study):
    """The study's task (a :class:`~adacorl.domains.kitchen.KitchenTask`) at its size."""
    if study.task == "shared_workspace":
        from ..domains.kitchen import SharedWorkspace

        if study.size == "full":
            return SharedWorkspace()
        if study.size == "tiny":
            return SharedWorkspace.small(joints=(4, 3, 1), n_cups=2, pour_steps=2,
                                         refill_steps=1)
        return SharedWorkspace.small()
    from ..domains.handover import Handover

    if study.size == "full":
        return Handover()
    if study.size == "tiny":
        return Handover.small(handovers=1, pick_steps=1, hand_steps=1)
    return Handover.small()


@dataclass
class Robot:
    """What one condition's loops share: the world's model and task, the planner's model and
    its bounds, the communication model (shared workspace) and the rules."""

    condition: Condition
    world_model: Any
    world_task: Any
    plan_model: Any
    bounds: Any
    comm: Any = None
    rules: Any = None


_LOCK = threading.Lock()
_CACHE: dict = {}


def _human_model(study: Study, cond: Condition, kitchen):
    path = study.model_path(cond)
    if path is None:
        return kitchen.hand_crafted()
    from ..amm.model import AgentMarkovModel

    return AgentMarkovModel.load(path)


def robot_for(study: Study, cond: Condition) -> Robot:
    """The condition's robot, compiled and bounded on first use in this process."""
    key = (study.digest, cond.name)
    with _LOCK:
        if key in _CACHE:
            return _CACHE[key]
        from ..planning import bounds
        from ..robot import compile

        k = kitchen_of(study)
        human = _human_model(study, cond, k)
        silent = compile(k.task, human)
        if study.task == "shared_workspace":
            cm = k.compile_comm(human)
            if cond.robot == "pomdp":
                robot = Robot(cond, cm.pomdp, cm.task, cm.pomdp,
                              bounds(cm.pomdp, verbose=0), cm)
            else:
                rules = k.comm_rules(cm) if cond.robot == "hand-crafted" else None
                robot = Robot(cond, cm.pomdp, cm.task, silent, bounds(silent, verbose=0), cm,
                              rules)
        else:
            robot = Robot(cond, silent, k.task, silent, bounds(silent, verbose=0))
        _CACHE[key] = robot
        return robot


def derive_seed(*parts: int) -> int:
    """A 63-bit seed from ``parts`` (independent streams for one episode's parts)."""
    ss = np.random.SeedSequence([int(p) for p in parts])
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


_TASKS: dict = {}


def world_task_of(study: Study):
    """The task the world steps (the communication task for the shared workspace), without
    building any planner: what the web tier needs to draw states."""
    with _LOCK:
        if study.digest not in _TASKS:
            k = kitchen_of(study)
            _TASKS[study.digest] = (k.compile_comm(k.hand_crafted()).task
                                    if study.task == "shared_workspace" else k.task)
        return _TASKS[study.digest]


def _initial(task, seed: int) -> tuple[int, int, int]:
    rng = np.random.default_rng([seed, 1])
    return tuple(int(rng.choice(len(b), p=np.asarray(b) / np.sum(b))) for b in task.initial)


_IDLE: dict = {}  # (study, condition) -> planners whose episode ended


def _planner(study: Study, cond: Condition, robot: Robot, seed: int):
    """An idle planner of the condition, or a new one. Reuse keeps what a planner learned of
    this machine: its time margin (``DespotConfig.time_margin="auto"``) comes from the
    overruns of its last decisions, so a new planner each episode would overrun its budget
    at the start of every episode."""
    from ..planning import DespotConfig, solve

    with _LOCK:
        idle = _IDLE.get((study.digest, cond.name))
        if idle:
            return idle.pop()
    return solve(DespotConfig(K=study.K, time_budget=study.budget,
                              random_state=derive_seed(seed, 2)), robot.plan_model,
                 bounds=robot.bounds)


def release_planner(study: Study, cond: Condition, planner) -> None:
    """Give back the planner of an episode that ended."""
    with _LOCK:
        _IDLE.setdefault((study.digest, cond.name), []).append(planner)


def new_loop(study: Study, cond: Condition, seed: int, max_steps: int):
    """A fresh closed loop of ``cond``'s robot with a person (an external teammate)."""
    robot = robot_for(study, cond)
    planner = _planner(study, cond, robot, seed)
    if robot.rules is not None:
        policy = RulesPolicy(robot.rules, planner, robot.comm)
    elif cond.robot == "silent" and robot.comm is not None:
        # The silent robot plans on the model without messages, in the world with them.
        policy = RulesPolicy(None, planner, robot.comm)
    else:
        policy = DespotPolicy(planner)
    return Loop(robot.world_model, policy, ExternalTeammate(), max_steps=max_steps,
                random_state=seed, initial=_initial(robot.world_task, seed), comm=robot.comm)


# ---------------------------------------------------------------------- the picture
@dataclass(frozen=True)
class Layout:
    """What the page draws that does not change in an episode: the grid, the numbered
    landmarks and the cups (or stoves)."""

    rows: int
    cols: int
    landmarks: list  # [{"number", "name", "row", "col"}]
    cups: int
    table_cols: int
    intents: list  # the answer buttons: [{"intent", "number", "name"}]

    def to_dict(self) -> dict:
        return {"rows": self.rows, "cols": self.cols, "landmarks": self.landmarks,
                "cups": self.cups, "table_cols": self.table_cols, "intents": self.intents}


def layout_of(study: Study) -> Layout:
    k = kitchen_of(study)
    h = k.human
    if study.task == "shared_workspace":
        from ..domains.kitchen import STATION_NAMES as names
    else:
        from ..domains.handover import HANDOVER_INTENTS as names
    marks = [{"number": i + 1, "name": n.replace("_", " "), "row": int(rc[0]),
              "col": int(rc[1])} for i, (n, rc) in enumerate(zip(names, h.stations))]
    cups = getattr(k, "n_cups", 0)
    return Layout(h.height, h.width, marks, cups, h.width,
                  [{"intent": i, "number": i + 1, "name": n.replace("_", " ")}
                   for i, n in enumerate(names)])
