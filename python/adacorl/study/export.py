"""``adacorl study export``: the study's database as files.

* ``episodes.parquet`` -- every episode as an :class:`~adacorl.sim.EpisodeRecord` (one
  closed-loop record format for every pairing; ``load_records`` reads it), its meta naming
  the participant (a number, not the token), condition, repetition and cell;
  the person's latent state is unknown (-1).
* ``traces.parquet`` -- the person's moves as :class:`~adacorl.amm.Trajectories` (``s`` the
  person's cell, ``a`` the move; one trace per episode, unlabelled), so the human model can
  be re-learned from the study with ``adacorl learn traces.parquet --latent 5``.
* ``responses.csv`` -- consent, demographics, Likert and open answers, one row per item.
* ``episodes.csv`` -- one row per episode: participant, condition, repetition, reward,
  steps, task time, robot messages, safety stops.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from .._io import atomic_write_text
from .db import Database
from .studyfile import Study

__all__ = ["export", "episode_rows"]


def _participants(db: Database) -> dict[int, int]:
    """Session id -> participant number (1-based, in joining order)."""
    return {row.id: i + 1 for i, row in enumerate(db.table("sessions"))}


def episode_rows(db: Database, study: Study) -> list[dict]:
    """One summary per finished episode (the analysis's input)."""
    from .robots import kitchen_of

    names = {row.id: row for row in db.table("sessions")}
    who = _participants(db)
    steps_by: dict[int, list] = {}
    for s in db.table("steps"):
        steps_by.setdefault(s.episode_id, []).append(s)
    out = []
    for ep in db.table("episodes"):
        if ep.ended_at is None or ep.session_id not in names:
            continue
        st = sorted(steps_by.get(ep.id, []), key=lambda s: s.step)
        msgs = sum(1 for s in st if s.message)
        kitchen = kitchen_of(study)
        reward = float(sum(s.reward for s in st))
        stops = int(sum(bool(s.stopped) for s in st))
        team = float(kitchen.step_reward * len(st) + kitchen.near_reward * stops)
        out.append({"participant": who[ep.session_id], "session": ep.session_id,
                    "cell": names[ep.session_id].cell, "condition": ep.condition,
                    "repetition": ep.repetition, "training": ep.repetition < 0,
                    "reward": reward, "team_reward": team, "steps": len(st),
                    "time_s": len(st) * study.step_seconds, "messages": msgs,
                    "safety_stops": stops, "done": bool(ep.done),
                    "handovers": _handovers(study, st)})
    return out


def _handovers(study: Study, steps) -> int:
    if study.task != "handover" or not steps:
        return 0
    from .robots import robot_for

    task = robot_for(study, study.conditions[0]).world_task
    name = task.environment.states[steps[-1].next_env]
    for part in name.split("|"):
        if part.startswith("handovers="):
            return int(part.split("=")[1])
    return 0


def export(db: Database, study: Study, out: str | Path) -> dict:
    """Write the files of the module docs into ``out``; returns their paths."""
    from ..amm.data import Trajectories
    from ..sim import EpisodeRecord, save_records
    from .robots import robot_for

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    who = _participants(db)
    sess = {row.id: row for row in db.table("sessions")}
    steps_by: dict[int, list] = {}
    for s in db.table("steps"):
        steps_by.setdefault(s.episode_id, []).append(s)
    records, s_list, a_list = [], [], []
    for ep in db.table("episodes"):
        st = sorted(steps_by.get(ep.id, []), key=lambda s: s.step)
        if not st:
            continue
        robot = robot_for(study, study.condition(ep.condition))
        prior = list(robot.plan_model.human.b_x)
        gamma = robot.world_task.discount
        init = json.loads(ep.initial_json)
        H = [init[0]] + [s.next_human for s in st]
        R = [init[1]] + [s.next_robot for s in st]
        E = [init[2]] + [s.next_env for s in st]
        belief = np.array([prior] + [json.loads(s.belief_json) for s in st])
        rew = np.array([s.reward for s in st], dtype=np.float64)
        n = len(st)
        records.append(EpisodeRecord(
            human=np.array(H), robot=np.array(R), env=np.array(E),
            latent=np.full(n + 1, -1), belief=belief,
            human_action=np.array([s.human_action for s in st]),
            robot_action=np.array([s.robot_action for s in st]),
            robot_executed=np.array([s.executed for s in st]), reward=rew,
            safety_stop=np.array([bool(s.stopped) for s in st]),
            said=np.array([-1 if s.said is None else s.said for s in st]),
            belief_reset=np.zeros(n, dtype=bool),
            trials=np.array([s.trials for s in st]), gap=np.zeros(n),
            decision_s=np.array([s.decision_s for s in st]),
            reused_tree=np.zeros(n, dtype=bool), total_reward=float(rew.sum()),
            discounted_return=float(np.sum(rew * gamma ** np.arange(n))),
            done=bool(ep.done), meta={"participant": who[ep.session_id],
                                      "cell": sess[ep.session_id].cell,
                                      "condition": ep.condition, "repetition": ep.repetition,
                                      "study": study.name}))
        s_list.append(H[:-1])
        a_list.append([s.human_action for s in st])
    paths = {}
    if records:
        paths["episodes"] = save_records(records, out / "episodes.parquet")
        paths["traces"] = Trajectories.from_lists(s_list, a_list).to_parquet(
            out / "traces.parquet")
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["participant", "stage", "kind", "condition", "item", "value", "seconds"])
    for r in db.table("responses"):
        w.writerow([who.get(r.session_id), r.stage, r.kind, r.condition or "", r.item,
                    json.loads(r.value), "" if r.shown_at is None else
                    f"{r.at - r.shown_at:.3f}"])
    paths["responses"] = atomic_write_text(out / "responses.csv", buf.getvalue())
    rows = episode_rows(db, study)
    buf = io.StringIO()
    keys = ["participant", "cell", "condition", "repetition", "reward", "team_reward",
            "steps", "time_s", "messages", "safety_stops", "handovers", "done"]
    w = csv.writer(buf)
    w.writerow(keys)
    for r in rows:
        w.writerow([r[k] for k in keys])
    paths["summary"] = atomic_write_text(out / "episodes.csv", buf.getvalue())
    return {k: str(v) for k, v in paths.items()}
