"""The shared-workspace task of thesis Sec. 5.2.3 and 5.6.1-5.6.2, at full size or small.

A human makes sandwiches at a kitchen table (pantry -> cooking station -> wrapping station,
the simulated sandwich maker of :mod:`adacorl.domains.sandwich`) while a robot arm across
the table pours a drink into each of four cups. The human walks on a 3 x 4 grid whose
first row runs along the table::

        robot side                     supply (robot's refill station)
    +-----------------------------------------------------------+
    |   cup 1         cup 2          cup 3          cup 4        |   table
    +-----------------------------------------------------------+
      cook (K)     cook (M)       wrap (R)       wrap (Y)          row 0: stations
        .             .              .              .              row 1
        .          pantry (P)        .              .              row 2

* ``s_H``: the human's cell (12). Actions up, down, left, right, interact (working at a
  station is interacting there; elsewhere it waits).
* ``s_R``: the arm's joint angles on a grid (yaw x reach x height, 32 x 12 x 12 = 4,608
  configurations at full size) and the progress of its macro actions: pouring takes 10
  uses of ``use`` at a cup's pose, refilling the pitcher 5 at the supply pose (40 progress
  states), 4,648 in all (the thesis: about 4,000). Moves change one joint by one step.
* ``s_E``: which cups are full (2^4) and whether the pitcher holds a drink (the robot pours
  one cup per refill), 32 states (the thesis: about 30).
* 12 x 4,648 x 32 = 1.78 M task states (the thesis: about 1.8 M); with the human's five
  intents the robot's POMDP has 8.9 M states.

Coupling and reward: the robot cannot pour into a cup while the human works at the station
in front of it or at a neighbouring one (the pour waits); the safety radius is the arm low
over the cups of the human's station column while the human stands there, where the robot's
safety stop holds it (in the world and in the task model alike). Reward -1 a step until all
cups are full, -10 a step within the safety radius, and +20 for each cup filled.

Why the cup reward: the planner discounts with 0.95 (R-DESPOT's setting), so a reward that
only counts the steps until the last cup is full (about 200) is invisible to it: finishing
at step 180 or 190 differs by ``0.95^180 * (1 - 0.95^10) / 0.05 < 10^-3``. Rewarding each
cup makes progress visible within the planning horizon; the experiments also report the
thesis's team reward without it (``-steps - 10 * steps within the radius``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Sequence

import numpy as np

from .._validate import positive_int
from ..amm.data import Trajectories
from ..amm.model import AgentMarkovModel
from ..errors import InvalidConfigError
from ..task import Task, TaskBuilder
from .sandwich import INTENTS, SandwichTask

__all__ = ["KitchenTask", "SharedWorkspace", "STATION_NAMES", "STUDY_STEP_SECONDS", "STUDY_H_RC"]

#: The step of the communication study (docs/comm.md): the human walks one cell (about
#: 0.7 m) in a step, the arm turns one of 16 yaw steps; 3 s of interruption interval is 4
#: steps; the robot decides within 0.3 s of each step.
STUDY_STEP_SECONDS = 0.75
#: Eq. 6.1's interruption interval in the study: 3 s (thesis Sec. 6.6.1) at 0.75 s a step.
STUDY_H_RC = 4

#: Landmark names of the kitchen, in the order of the sandwich task's intents.
STATION_NAMES = ("pantry", "cook_ketchup", "cook_mustard", "wrap_red", "wrap_yellow")


def _kitchen_human() -> SandwichTask:
    # Row 0 holds the four table stations; the pantry is in the back row.
    return SandwichTask(width=4, height=3,
                        stations=((2, 1), (0, 0), (0, 1), (0, 2), (0, 3)))


class KitchenTask(ABC):
    """What the kitchen tasks share (the modular factors of thesis Sec. 5.2.2): the human is
    a grid walker with intent-driven, bounded-rational motion (``human``, a
    :class:`~adacorl.domains.sandwich.SandwichTask`), the robot an arm on a joint-angle grid
    across the table with macro actions. A task adds its stations, macros and progress in
    :meth:`spec`. Subclasses are frozen dataclasses with ``joints``, ``step_reward``,
    ``near_reward``, ``discount``, ``horizon`` and ``human`` fields."""

    # ------------------------------------------------------------------ geometry
    @property
    def columns(self) -> int:
        return self.human.width

    def _col_span(self, c: int) -> tuple[int, int]:
        yaw = self.joints[0]
        return c * yaw // self.columns, (c + 1) * yaw // self.columns - 1

    def _column_pose(self, c: int, reach: int, height: int = 0) -> list[int]:
        lo, hi = self._col_span(c)
        return [(lo + hi + 1) // 2, reach] + ([height] if len(self.joints) == 3 else [])

    @property
    def supply_pose(self) -> list[int]:
        return [self.joints[0] // 2, 0] + ([0] if len(self.joints) == 3 else [])

    @property
    def low(self) -> int:
        """The highest height index at which the arm can touch the human (a planar arm,
        ``(yaw, reach)``, is always at the human's height)."""
        return self.joints[2] // 4 if len(self.joints) == 3 else 0

    def _low_box(self) -> list:
        """The height part of a region's box (none for a planar arm)."""
        return [[0, self.low]] if len(self.joints) == 3 else []

    def _check_arm(self) -> None:
        if len(self.joints) not in (2, 3):
            raise InvalidConfigError(f"joints: expected (yaw, reach, height) or (yaw, reach), "
                                     f"got {self.joints}")
        vals = [positive_int(f"joints[{i}]", j) for i, j in enumerate(self.joints)]
        if vals[0] < self.human.width or vals[1] < 3:
            raise InvalidConfigError(f"joints: need yaw >= {self.human.width}, reach >= 3, "
                                     f"got {self.joints}")
        positive_int("horizon", self.horizon)

    def _arm(self, poses: dict, macros: list, regions: dict, builder: TaskBuilder) -> TaskBuilder:
        """The robot section: the arm (module docs) with ``poses``, ``macros``, ``regions``."""
        return builder.robot_joint_grid(self.joints, poses, macros=macros, regions=regions,
                                        initial="supply")

    def _walker(self, builder: TaskBuilder, names: Sequence[str], events=()) -> TaskBuilder:
        """The human section: the grid walker with the landmarks ``names`` (intent order)."""
        h = self.human
        landmarks = {name: list(rc) for name, rc in zip(names, h.stations)}
        return builder.human_grid(h.height, h.width,
                                  actions=("up", "down", "left", "right", "interact"),
                                  landmarks=landmarks, events=list(events), initial="uniform")

    @abstractmethod
    def spec(self) -> dict:
        """The task specification (the builder's dict) of this kitchen."""

    @cached_property
    def task(self) -> Task:
        """The compiled task."""
        return TaskBuilder.from_spec(self.spec()).build()

    # ------------------------------------------------------------------ the human
    def hand_crafted(self) -> AgentMarkovModel:
        """The hand-crafted AMM: the Markovian version of the ground truth (a geometric
        stay at each station with the interval's mean); ``T_x`` of shape ``(K, S, 1, K)``."""
        return self.human.true_model()

    def _intent_human(self, human: SandwichTask):
        from ..sim import IntentHuman

        b_x = np.zeros(human.n_latent)
        b_x[0] = 1.0
        counts = np.zeros(human.n_latent, dtype=bool)
        counts[list(human.finishing)] = True
        return IntentHuman(pi=human.pi, b_x=b_x, landmark=human.station_states,
                           duration=np.array(human.durations), next=human.next_intent(),
                           counts=counts)

    def ground_truth(self):
        """The simulated human of the world (non-Markovian; :class:`adacorl.sim.IntentHuman`)."""
        return self._intent_human(self.human)

    def _traces(self, human: SandwichTask, n_traces: int, seed: int) -> Trajectories:
        from ..sim import human_traces

        return human_traces(self.task, self._intent_human(human), n_traces,
                            length=human.max_steps, finish_after=human.n_sandwiches, seed=seed)

    def traces(self, n_traces: int, seed: int = 0) -> Trajectories:
        """Traces of the ground-truth human finishing ``human.n_sandwiches`` items, with its
        true intents (robot idle: the human's dynamics do not depend on it)."""
        return self._traces(self.human, n_traces, seed)

    def train_traces(self, n_traces: int, seed: int = 0) -> Trajectories:
        """The training traces of Tables 5.1-5.2."""
        return self.traces(n_traces, seed)

    def test_traces(self, n_traces: int, seed: int = 0) -> Trajectories:
        return self.traces(n_traces, seed)

    def hybrid_inputs(self) -> list:
        """Hybrid-A's high-level inputs (thesis Sec. 5.6.3: about 10): the goal sequences,
        one PS1 per goal listing the goals that never follow it and a PS2 for each pair of
        equally likely next goals, and the minimum time at each goal (PS3, the lower end of
        its interval). All hold for the hand-crafted model."""
        from ..amm.specs import PS1, PS2, PS3

        P = self.human.next_intent()
        K = self.human.n_latent
        out: list = []
        for x in range(K):
            never = tuple(j for j in range(K) if j != x and P[x, j] == 0.0)
            if never:
                out.append(PS1(x, never))
            nxt = [j for j in range(K) if P[x, j] > 0]
            for j, k in zip(nxt, nxt[1:]):
                if P[x, j] == P[x, k]:
                    out.append(PS2(x, j, k))
        out += [PS3(x, lo) for x, (lo, _) in enumerate(self.human.durations)]
        return out

    def team_reward(self, record) -> float:
        """The episode's reward as the thesis counts it (default: the task's own)."""
        return float(record.total_reward)

    def episode_metrics(self, record) -> dict:
        return {"safety_stops": record.safety_stops}

    @property
    def intents(self) -> tuple[str, ...]:
        return INTENTS


@dataclass(frozen=True)
class SharedWorkspace(KitchenTask):
    """The shared-workspace task (module docs); :meth:`small` is a fast version for tests
    and demos with the same human and the same rules.

    Parameters
    ----------
    joints : (int, int, int)
        Grid sizes of the arm's yaw, reach and height.
    n_cups : int
        Cups on the table (1-4), in front of the first ``n_cups`` stations.
    pour_steps, refill_steps : int
        Uses of ``use`` a pour and a refill take.
    capacity : int
        Drinks the pitcher holds.
    step_reward, near_reward, cup_reward : float
        Reward a step until the cups are full, a step within the safety radius, and a cup
        filled.
    discount : float
    horizon : int
        Steps an episode may last.
    human : SandwichTask
        The sandwich maker (grid, stations, activity durations, rationality).
    """

    joints: tuple[int, int, int] = (32, 12, 12)
    n_cups: int = 4
    pour_steps: int = 10
    refill_steps: int = 5
    capacity: int = 1
    step_reward: float = -1.0
    near_reward: float = -10.0
    cup_reward: float = 20.0
    discount: float = 0.95
    horizon: int = 600
    human: SandwichTask = field(default_factory=_kitchen_human)

    def __post_init__(self) -> None:
        self._check_arm()
        n = positive_int("n_cups", self.n_cups)
        if n > self.human.width:
            raise InvalidConfigError(f"n_cups: at most {self.human.width} (one per station "
                                     f"column), got {n}")
        positive_int("pour_steps", self.pour_steps)
        positive_int("refill_steps", self.refill_steps)
        positive_int("capacity", self.capacity)
        if self.human.height < 2 or self.human.stations[1:] != tuple(
                (0, c) for c in range(4)):
            raise InvalidConfigError("human: the kitchen needs the four table stations on row 0 "
                                     "(cook_ketchup, cook_mustard, wrap_red, wrap_yellow)")

    @classmethod
    def small(cls, **kw: Any) -> "SharedWorkspace":
        """The same task with an 8 x 4 x 3 joint grid and short macros: 12 x 105 x 32 =
        40,320 task states (fast to compile and solve)."""
        base = dict(joints=(8, 4, 3), pour_steps=3, refill_steps=2, horizon=300)
        base.update(kw)
        return cls(**base)

    @classmethod
    def study(cls, **kw: Any) -> "SharedWorkspace":
        """The task of the communication study (thesis Sec. 6.11.1) at its size: a planar
        arm (yaw 16 x reach 4 = 64 configurations; with 6 actions, so that the 7 messages of
        :meth:`comm_spec` make the thesis's 13), pours of 10 steps and refills of 5 (40
        progress states): 12 x 104 x 32 = 39,936 task states (the thesis: 39,816). At
        :data:`STUDY_STEP_SECONDS` a step, an episode lasts about 90-100 s (docs/comm.md
        derives every count)."""
        base = dict(joints=(16, 4), pour_steps=10, refill_steps=5, horizon=240)
        base.update(kw)
        return cls(**base)

    @property
    def cup_reach(self) -> int:
        return self.joints[1] * 2 // 3

    def cup_pose(self, k: int) -> list[int]:
        return self._column_pose(k, self.cup_reach)

    # ------------------------------------------------------------------ the task
    def spec(self) -> dict:
        """The task's specification (what :func:`adacorl.task.save_task` writes)."""
        stations = list(STATION_NAMES[1:])  # columns 0..3 of row 0
        cups = [f"cup{k + 1}" for k in range(self.n_cups)]
        poses = {"supply": self.supply_pose}
        poses.update({f"at_{c}": self.cup_pose(k) for k, c in enumerate(cups)})
        macros = [dict(name="refill", pose="supply", steps=self.refill_steps, event="refilled")]
        for k, c in enumerate(cups):
            beside = [stations[j] for j in (k - 1, k, k + 1) if 0 <= j < len(stations)]
            macros.append(dict(name=f"pour_{c}", pose=f"at_{c}", steps=self.pour_steps,
                               event=f"poured_{c}", paused_when_human_in=beside))
        reach = self.joints[1]
        regions = {}
        for c in range(self.columns):
            lo, hi = self._col_span(c)
            regions[f"over_{stations[c]}"] = {
                "box": [[lo, hi], [self.cup_reach - 1, reach - 1]] + self._low_box()}
        rules = [dict(on="refilled", then={"pitcher": self.capacity})]
        for c in cups:
            rules.append(dict(on=f"poured_{c}", **{"if": {"pitcher": ">=1", c: False}},
                              then={c: True, "pitcher": "-1"}))
        b = self._walker(TaskBuilder("shared_workspace", discount=self.discount,
                                     horizon=self.horizon), STATION_NAMES)
        b = (self._arm(poses, macros, regions, b)
             .environment_flags(cups, {"pitcher": self.capacity},
                                initial={"pitcher": self.capacity}, rules=rules,
                                terminal={"all": cups})
             .safety([([s], f"over_{s}") for s in stations], halt=True)
             .reward(step=self.step_reward, near=self.near_reward,
                     flag_set={c: self.cup_reward for c in cups}))
        return b.spec

    def reward_description(self) -> str:
        """The planner's reward in words, with this task's numbers (for the tables' notes)."""
        return (f"{self.step_reward:+g} a step until every cup is full, {self.near_reward:+g} a "
                f"step within the safety radius, {self.cup_reward:+g} a cup filled; the team "
                f"reward (the thesis's measure) drops the cup term")

    def team_reward(self, record) -> float:
        """The thesis's measure: -1 a step until done, -10 a step within the safety radius
        (the cup reward is the planner's, not the team's)."""
        return float(self.step_reward * record.steps + self.near_reward * record.safety_stops)

    def episode_metrics(self, record) -> dict:
        """Safety-stop steps and the cups full at the end."""
        names = self.task.environment.states
        cups = names[int(record.env[-1])].split("|")[0]
        return {"safety_stops": record.safety_stops,
                "cups": 0 if cups == "-" else len(cups.split("+"))}

    # ------------------------------------------------------------------ communication
    def cup_blockers(self, k: int) -> list[str]:
        """The stations whose use blocks cup ``k`` (1-based): its own and its neighbours'."""
        stations = STATION_NAMES[1:]
        return [stations[j] for j in (k - 2, k - 1, k) if 0 <= j < len(stations)]

    def comm_spec(self, *, p_command: float = 0.8, p_inform: float = 0.8, responses=None,
                  cost=None):
        """The communication capability of thesis Sec. 6.4.2 for this kitchen: "I am going
        to pour at cup k" (the human then avoids the stations that block cup k, with
        ``p_inform``), "Where are you going?", and "Please make the next sandwich at <cooking
        station>" (followed with ``p_command`` when the human is at the pantry)."""
        from ..comm import Ask, Command, CommSpec, CostModel, Inform, Responses

        msgs: list = [Inform(f"inform_cup{k}", event=f"poured_cup{k}",
                             avoid=tuple(self.cup_blockers(k)), compliance=p_inform)
                      for k in range(1, self.n_cups + 1)]
        msgs.append(Ask("ask"))
        msgs += [Command(f"command_{st}", target=st, when_human_in=("pantry",),
                         compliance=p_command) for st in ("cook_ketchup", "cook_mustard")]
        return CommSpec(messages=tuple(msgs), cost=cost or CostModel(),
                        responses=responses or Responses())

    def compile_comm(self, interim: AgentMarkovModel, spec=None):
        """The joint POMDP of this kitchen with ``spec`` (default :meth:`comm_spec`)."""
        from ..comm import compile_comm

        return compile_comm(self.task, interim, spec or self.comm_spec(),
                            intents=STATION_NAMES)

    def participant(self, cm, *, speed: float = 1.0, p_command: float = 0.8,
                    p_inform: float | Sequence[float] = 0.8, p_r: float = 0.9,
                    p_t: float = 0.9, p_a: float = 0.01, p_interfere: float = 0.0,
                    human=None):
        """A simulated study participant for the communication model ``cm``: the ground
        truth (or ``human``, a :class:`SandwichTask` with its own recipe and rationality)
        with its activities ``speed`` times as long, its own compliance with commands and
        with each cup's inform (one value, or one per cup), its own responsivity and
        truthfulness, and ``p_interfere``: with no message in effect, finishing at the
        pantry it heads for the mustard station (which blocks cups 1-3) with this
        probability (:mod:`adacorl.domains.participants`)."""
        from dataclasses import replace

        from ..sim import IntentHuman

        h = self.human if human is None else human
        dur = tuple((max(1, round(lo * speed)), max(1, round(hi * speed)))
                    for lo, hi in h.durations)
        h2 = replace(h, durations=dur)
        K = h.n_latent
        per_cup = ([float(p_inform)] * self.n_cups if np.ndim(p_inform) == 0
                   else [float(v) for v in p_inform])
        if len(per_cup) != self.n_cups:
            raise InvalidConfigError(f"p_inform: expected one value or {self.n_cups} (one per "
                                     f"cup), got {p_inform!r}")
        pantry = np.zeros(h.n_states, dtype=bool)
        pantry[h.station_states[0]] = True
        effects = []
        for ctx in cm.contexts:
            if ctx.startswith("inform:"):
                k = int(ctx.split("cup")[-1])
                avoid = np.zeros(K, dtype=bool)
                avoid[[STATION_NAMES.index(s) for s in self.cup_blockers(k)]] = True
                effects.append(("avoid", avoid, per_cup[k - 1]))
            elif ctx.startswith("command:"):
                target = STATION_NAMES.index(ctx.split("command_")[-1])
                effects.append(("redirect", target, pantry, p_command))
            elif p_interfere > 0:
                effects.append(("redirect", STATION_NAMES.index("cook_mustard"), pantry,
                                p_interfere))
            else:
                effects.append(None)
        b_x = np.zeros(K)
        b_x[0] = 1.0
        counts = np.zeros(K, dtype=bool)
        counts[list(h.finishing)] = True
        return IntentHuman(pi=h2.pi, b_x=b_x, landmark=h2.station_states,
                           duration=np.array(h2.durations), next=h2.next_intent(),
                           counts=counts, effects=effects, talk=(p_r, p_t, p_a))

    def comm_rules(self, cm, threshold: float = 0.6):
        """The hand-crafted communication policy's rules for this kitchen (thesis Sec.
        6.11.1; :class:`adacorl.comm.policies.HandCraftedRules`)."""
        from ..comm.policies import HandCraftedRules

        robot = self.task.robot
        near = np.full(robot.n_states, -1)
        poses = {k: self.cup_pose(k - 1) for k in range(1, self.n_cups + 1)}
        for r, name in enumerate(robot.states):
            if name.startswith("q"):
                q = [int(v) for v in name[1:].split(".")]
                for k, pose in poses.items():
                    if sum(abs(a - b) for a, b in zip(q, pose)) <= 2:
                        near[r] = k
            elif name.startswith("pour_cup"):
                near[r] = int(name.split("@")[0][len("pour_cup"):])
        env_names = self.task.environment.states

        def unfilled(e: int) -> list:
            full = env_names[e].split("|")[0]
            have = set() if full == "-" else {int(c[3:]) for c in full.split("+")}
            return [k for k in range(1, self.n_cups + 1) if k not in have]

        blocks = {STATION_NAMES.index(st): [k for k in range(1, self.n_cups + 1)
                                            if st in self.cup_blockers(k)]
                  for st in STATION_NAMES[1:]}
        P = self.human.next_intent()
        next_of = {x: [j for j in range(len(P)) if P[x, j] > 0] for x in range(len(P))}
        pantry = {int(self.human.station_states[0])}
        commands = {}
        for st in ("cook_ketchup", "cook_mustard"):
            tgt = STATION_NAMES.index(st)
            commands[f"command_{st}"] = (pantry, blocks[tgt], tgt)
        inform_at = {f"inform_cup{k}": k for k in range(1, self.n_cups + 1)}
        return HandCraftedRules(threshold, inform_at, commands, blocks, next_of, unfilled,
                                lambda r: None if near[r] < 0 else int(near[r]))

    def __repr__(self) -> str:
        return (f"SharedWorkspace(joints={self.joints}, cups={self.n_cups}, pour={self.pour_steps},"
                f" refill={self.refill_steps})")
