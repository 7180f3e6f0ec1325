"""The handover task of thesis Sec. 5.2.3 and 5.6.1-5.6.2, at full size or small.

The human makes sandwiches: it fetches ingredients from one of three cabinets and cooks at
one of two stoves on the table; one ingredient is missing, and the robot, which has it at
its supply station, must hand it over at the stove *where and when* the human cooks, three
times an episode. The task reuses the kitchen's factors (:class:`KitchenTask`): the same
grid walker, a 4 x 4 grid this time, and the same arm with a ``pick`` macro at the supply
and one ``hand`` macro per stove::

        robot base + supply
 +-----------------------------------------+
 |          stove 1        stove 2          |   the table
 +-----------------------------------------+
     .        S1             S2        .        row 0
     .         .              .     cabinet 3   row 1
     .         .              .        .        row 2
 cabinet 1     .              .     cabinet 2   row 3

* ``s_H``: 16 cells; a person leaving a stove raises ``left_stove1`` / ``left_stove2``.
* ``s_R``: the 32 x 12 x 12 arm (4,608 configurations) and its macro progress: ``pick``
  at the supply and ``hand_stove1`` / ``hand_stove2`` at a pose in front of each stove, each
  three uses; a handover advances only while the human stands at that stove. 4,614 states.
* ``s_E``: holding the ingredient, whether each stove's current visit got it, and the
  handovers done (0-3): 2 x 2 x 2 x 4 = 32 states. Terminal at three handovers.
* 16 x 4,614 x 32 = 2.36 M task states (the thesis: about 2 M); 11.8 M POMDP states.

Reward: -1 a step until done, -10 a step within the safety radius (the arm reaching over a
table cell the human stands at), +20 a handover (thesis Sec. 5.2.3). An episode lasts at
most 200 steps.

Intents (5, the landmarks): cabinet 1-3, stove 1-2. The ground truth follows the task's
structure with variety: after a cabinet either stove (1/2 each), after a stove any cabinet.
The training traces come from people who always pair cabinet 1 and 3 with stove 1 and
cabinet 2 with stove 2, and half of the test traces follow the other pairings: intent
sequences absent from training (Sec. 5.6.3).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .._validate import positive_int
from ..amm.data import Trajectories
from ..errors import InvalidConfigError
from ..task import TaskBuilder
from .kitchen import KitchenTask
from .sandwich import SandwichTask

__all__ = ["Handover", "HANDOVER_INTENTS", "FULL_RECIPE", "TRAIN_RECIPE", "HELD_OUT_RECIPE"]

HANDOVER_INTENTS = ("cabinet1", "cabinet2", "cabinet3", "stove1", "stove2")
_STATIONS = ((3, 0), (3, 3), (1, 3), (0, 1), (0, 2))
_ANY_CABINET = (1 / 3, 1 / 3, 1 / 3, 0.0, 0.0)

#: The ground truth's structure: after a cabinet either stove, after a stove any cabinet.
FULL_RECIPE = ((0, 0, 0, 0.5, 0.5), (0, 0, 0, 0.5, 0.5), (0, 0, 0, 0.5, 0.5),
               _ANY_CABINET, _ANY_CABINET)
#: What the training data shows: cabinets 1 and 3 go with stove 1, cabinet 2 with stove 2.
TRAIN_RECIPE = ((0, 0, 0, 1, 0), (0, 0, 0, 0, 1), (0, 0, 0, 1, 0), _ANY_CABINET, _ANY_CABINET)
#: The pairings absent from training.
HELD_OUT_RECIPE = ((0, 0, 0, 0, 1), (0, 0, 0, 1, 0), (0, 0, 0, 0, 1), _ANY_CABINET,
                   _ANY_CABINET)


def _handover_human() -> SandwichTask:
    # Fetching takes 10-16 steps, cooking 6-10: the handover window at a stove is short, so
    # the robot has to be there when the human arrives. Seven sandwiches make a trace of
    # ~200 steps.
    return SandwichTask(width=4, height=4, stations=_STATIONS, recipe=FULL_RECIPE,
                        finishing=(3, 4), n_sandwiches=7,
                        durations=((10, 16), (10, 16), (10, 16), (6, 10), (6, 10)))


@dataclass(frozen=True)
class Handover(KitchenTask):
    """The handover task (module docs); :meth:`small` is a fast version with the same human
    and rules.

    Parameters
    ----------
    joints : (int, int, int)
        Grid sizes of the arm's yaw, reach and height.
    handovers : int
        Handovers that finish the task.
    pick_steps, hand_steps : int
        Uses of ``use`` a pick and a handover take.
    step_reward, near_reward, handover_reward : float
    discount : float
    horizon : int
        Steps an episode may last.
    human : SandwichTask
        The cook (grid, landmarks, durations, the full recipe).
    """

    joints: tuple[int, int, int] = (32, 12, 12)
    handovers: int = 3
    pick_steps: int = 3
    hand_steps: int = 3
    step_reward: float = -1.0
    near_reward: float = -10.0
    handover_reward: float = 20.0
    discount: float = 0.95
    horizon: int = 200
    human: SandwichTask = field(default_factory=_handover_human)

    def __post_init__(self) -> None:
        self._check_arm()
        positive_int("handovers", self.handovers)
        positive_int("pick_steps", self.pick_steps)
        positive_int("hand_steps", self.hand_steps)
        if self.human.width != 4 or self.human.stations[3:] != ((0, 1), (0, 2)):
            raise InvalidConfigError("human: the handover kitchen needs a grid 4 wide with the "
                                     "stoves at (0, 1) and (0, 2)")

    @classmethod
    def small(cls, **kw: Any) -> "Handover":
        """The same task with an 8 x 4 x 3 joint grid and two-use macros: 16 x 102 x 32
        task states."""
        base = dict(joints=(8, 4, 3), pick_steps=2, hand_steps=2, horizon=150)
        base.update(kw)
        return cls(**base)

    @property
    def hand_reach(self) -> int:
        """The reach of a handover pose: just outside the safety radius."""
        return self.joints[1] - 3

    def spec(self) -> dict:
        h = self.human
        stoves = ["stove1", "stove2"]
        cells = [f"r{r}c{c}" for r in range(h.height) for c in range(h.width)]
        poses = {"supply": self.supply_pose}
        poses.update({f"at_{s}": self._column_pose(col, self.hand_reach, min(1, self.low))
                      for s, col in zip(stoves, (1, 2))})
        macros = [dict(name="pick", pose="supply", steps=self.pick_steps, event="picked")]
        for s, (r, c) in zip(stoves, h.stations[3:]):
            away = [x for x in cells if x != f"r{r}c{c}"]
            macros.append(dict(name=f"hand_{s}", pose=f"at_{s}", steps=self.hand_steps,
                               event=f"handed_{s}", paused_when_human_in=away))
        reach = self.joints[1]
        regions = {}
        for c in range(self.columns):
            lo, hi = self._col_span(c)
            regions[f"over_col{c}"] = {"box": [[lo, hi], [reach - 2, reach - 1]]
                                       + self._low_box()}
        rules = [dict(on="picked", **{"if": {"holding": False}}, then={"holding": True})]
        for s in stoves:
            rules.append(dict(on=f"handed_{s}",
                              **{"if": {"holding": True, f"got_{s}": False,
                                        "handovers": f"<={self.handovers - 1}"}},
                              then={"holding": False, f"got_{s}": True, "handovers": "+1"}))
            rules.append(dict(on=f"left_{s}", then={f"got_{s}": False}))
        events = [dict(at=s, leave=True, event=f"left_{s}") for s in stoves]
        b = self._walker(TaskBuilder("handover", discount=self.discount, horizon=self.horizon),
                         HANDOVER_INTENTS, events)
        b = (self._arm(poses, macros, regions, b)
             .environment_flags(["holding", "got_stove1", "got_stove2"],
                                {"handovers": self.handovers}, rules=rules,
                                terminal={"when": {"handovers": self.handovers}})
             .safety([([f"r0c{c}"], f"over_col{c}") for c in range(self.columns)], halt=True)
             .reward(step=self.step_reward, near=self.near_reward,
                     counter_gain={"handovers": self.handover_reward}))
        return b.spec

    def reward_description(self) -> str:
        """The planner's reward in words, with this task's numbers (for the tables' notes)."""
        return (f"{self.step_reward:+g} a step until {self.handovers} handovers, "
                f"{self.near_reward:+g} a step within the safety radius, "
                f"{self.handover_reward:+g} a handover")

    # ------------------------------------------------------------------ data
    def train_traces(self, n_traces: int, seed: int = 0) -> Trajectories:
        """Traces of people who always pair cabinets 1 and 3 with stove 1 and cabinet 2
        with stove 2 (:data:`TRAIN_RECIPE`)."""
        return self._traces(replace(self.human, recipe=TRAIN_RECIPE), n_traces, seed)

    def test_traces(self, n_traces: int, seed: int = 0) -> Trajectories:
        """Half of them (the first ``n // 2``) with the training pairings, half with the
        pairings absent from training (:data:`HELD_OUT_RECIPE`)."""
        n_seen = n_traces - n_traces // 2
        seen = self._traces(replace(self.human, recipe=TRAIN_RECIPE), n_seen, seed)
        if n_traces // 2 == 0:
            return seen
        unseen = self._traces(replace(self.human, recipe=HELD_OUT_RECIPE), n_traces // 2,
                              seed + 1)
        return _concat(seen, unseen)

    def episode_metrics(self, record) -> dict:
        """Safety-stop steps and the handovers done."""
        name = self.task.environment.states[int(record.env[-1])]
        done = int(name.split("handovers=")[1])
        return {"safety_stops": record.safety_stops, "handovers": done}

    @property
    def intents(self) -> tuple[str, ...]:
        return HANDOVER_INTENTS

    def __repr__(self) -> str:
        return f"Handover(joints={self.joints}, handovers={self.handovers})"


def _concat(a: Trajectories, b: Trajectories) -> Trajectories:
    off = np.concatenate([a.offsets, b.offsets[1:] + a.offsets[-1]])
    return Trajectories(np.concatenate([a.s, b.s]), np.concatenate([a.a, b.a]), off,
                        x=np.concatenate([a.x, b.x]))
