"""The study file (TOML): what a study with people runs (thesis Sec. 5.6.4 and 6.11.1).

A within-subject design: one independent variable (the robot's condition), every
participant doing each condition ``repetitions`` times in a row, in an order from a
balanced Latin square, after a training trial; a questionnaire of 7-point Likert items
(Table 5.3 by default) after each condition, demographics before, open questions at the end.

::

    [study]
    name = "comm-study"
    task = "shared_workspace"      # or "handover"
    size = "small"                 # "full", "small" or "tiny" (tests)
    step_seconds = 0.6             # one step of the game, as the person sees it
    budget = 0.3                   # the robot's decision time (s)
    max_steps = 150                # steps an episode may last
    repetitions = 2
    seed = 0
    consent = "..."

    [[conditions]]
    name = "Silent"
    robot = "silent"               # silent | hand-crafted | pomdp (communication, Ch. 6)
    model = "hand-crafted"         # the robot's human model: hand-crafted or an AMM .npz

    [training]
    condition = "Silent"
    max_steps = 40

    [questionnaire]                # optional: Table 5.3 by default
    scale = 7
    items = [{id = "Q1", text = "The robot was a good partner.", group = "..."}]
    open = ["What did you think of the robot?"]

    [capacity]
    per_core = 3                   # live participants a core plans for
    abandon_minutes = 60           # a session idle this long no longer fills its cell

Every field is checked on loading; an error names the field as written in the file.
"""

from __future__ import annotations

import hashlib
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .._validate import positive_float, positive_int
from ..errors import InvalidConfigError

__all__ = ["Study", "Condition", "Item", "TABLE_5_3", "DEMOGRAPHICS", "OPEN_QUESTIONS",
           "load_study", "parse_study", "TASKS", "ROBOTS", "SIZES"]

TASKS = ("shared_workspace", "handover")
ROBOTS = ("silent", "hand-crafted", "pomdp")
SIZES = ("full", "small", "tiny")


@dataclass(frozen=True)
class Item:
    """One Likert item: ``reverse`` marks items where a lower answer is better (Q3, Q7-Q9)."""

    id: str
    text: str
    group: str
    reverse: bool = False


#: Thesis Table 5.3: collaborative fluency (Q1-Q5) and safety (Q6-Q9), 7-point Likert.
TABLE_5_3 = (
    Item("Q1", "The robot was a good partner.", "Collaborative fluency"),
    Item("Q2", "The robot and I worked well as a team.", "Collaborative fluency"),
    Item("Q3", "I am dissatisfied with how the robot and I worked together.",
         "Collaborative fluency", reverse=True),
    Item("Q4", "The robot perceived accurately what my goals were.", "Collaborative fluency"),
    Item("Q5", "I trusted the robot to do the right thing at the right time.",
         "Collaborative fluency"),
    Item("Q6", "The robot kept a safe distance from me.", "Safety"),
    Item("Q7", "The robot got in my way.", "Safety", reverse=True),
    Item("Q8", "The robot moved too fast.", "Safety", reverse=True),
    Item("Q9", "I felt uncomfortable working so close to the robot.", "Safety", reverse=True),
)

#: The pre-experiment demographic survey (Sec. 5.6.4): id -> (question, kind).
DEMOGRAPHICS = (
    ("age", "Your age in years", "integer"),
    ("gender", "Your gender", "text"),
    ("robot_experience", "Have you worked with robots before?", "yes/no"),
)

OPEN_QUESTIONS = (
    "How did the robots differ, if at all?",
    "What would you change about how the robot worked with you?",
    "Any other comments?",
)

DEFAULT_CONSENT = (
    "You are invited to take part in a research study on how people and robots work "
    "together. You will play a short kitchen game with a simulated robot arm in this browser "
    "window and answer a few questions. It takes about 20 minutes. Your answers and moves "
    "are stored under a random code, never with your name. You may stop at any time. "
    "By pressing 'I agree' you consent to take part.")


@dataclass(frozen=True)
class Condition:
    """One level of the independent variable: how the robot decides (``robot``) and on
    which human model (``model``: ``"hand-crafted"`` or a path to an AMM ``.npz``)."""

    name: str
    robot: str = "silent"
    model: str = "hand-crafted"


@dataclass(frozen=True)
class Study:
    name: str
    task: str
    size: str
    step_seconds: float
    budget: float
    max_steps: int
    repetitions: int
    seed: int
    consent: str
    conditions: tuple[Condition, ...]
    training_condition: str
    training_steps: int
    scale: int = 7
    items: tuple[Item, ...] = TABLE_5_3
    open_questions: tuple[str, ...] = OPEN_QUESTIONS
    per_core: float = 3.0
    abandon_minutes: float = 60.0
    K: int = 500
    source: str = ""
    base_dir: str = "."
    _digest: str = field(default="", repr=False)

    @property
    def digest(self) -> str:
        """A fingerprint of the study's content: the database refuses a changed study."""
        return self._digest

    def condition(self, name: str) -> Condition:
        for c in self.conditions:
            if c.name == name:
                return c
        raise InvalidConfigError(f"condition: no condition named {name!r}")

    def model_path(self, c: Condition) -> Path | None:
        if c.model == "hand-crafted":
            return None
        p = Path(c.model)
        return p if p.is_absolute() else Path(self.base_dir) / p


_STUDY_KEYS = {"name", "task", "size", "step_seconds", "budget", "max_steps", "repetitions",
               "seed", "consent", "K"}
_TOP_KEYS = {"study", "conditions", "training", "questionnaire", "capacity"}


def _unknown(where: str, given: dict, known: set) -> None:
    extra = sorted(set(given) - known)
    if extra:
        raise InvalidConfigError(f"{where}.{extra[0]}: unknown field (known: "
                                 f"{', '.join(sorted(known))})")


def _text(name: str, v: Any, *, limit: int = 20000) -> str:
    if not isinstance(v, str) or not v.strip():
        raise InvalidConfigError(f"{name}: expected a non-empty string, got {v!r:.80}")
    if len(v) > limit:
        raise InvalidConfigError(f"{name}: at most {limit} characters, got {len(v)}")
    return v.strip()


def _table(name: str, v: Any) -> dict:
    if not isinstance(v, dict):
        raise InvalidConfigError(f"{name}: expected a table, got {v!r:.80}")
    return v


def parse_study(data: dict, *, source: str = "<study>", base_dir: str = ".") -> Study:
    """A :class:`Study` from the parsed TOML ``data`` (module docs)."""
    _table("study file", data)
    _unknown("study file", data, _TOP_KEYS)
    s = _table("study", data.get("study", {}))
    _unknown("study", s, _STUDY_KEYS)
    name = _text("study.name", s.get("name", "study"), limit=80)
    task = s.get("task", "shared_workspace")
    if task not in TASKS:
        raise InvalidConfigError(f"study.task: expected one of {TASKS}, got {task!r}")
    size = s.get("size", "small")
    if size not in SIZES:
        raise InvalidConfigError(f"study.size: expected one of {SIZES}, got {size!r}")
    step_s = positive_float("study.step_seconds", s.get("step_seconds", 0.6))
    budget = positive_float("study.budget", s.get("budget", 0.3))
    if budget > step_s:
        raise InvalidConfigError(f"study.budget: the robot's decision time ({budget} s) must "
                                 f"fit in a step (study.step_seconds = {step_s} s), so the "
                                 "page never waits on the planner")
    max_steps = positive_int("study.max_steps", s.get("max_steps", 150))
    reps = positive_int("study.repetitions", s.get("repetitions", 2))
    seed = positive_int("study.seed", s.get("seed", 0), minimum=0)
    K = positive_int("study.K", s.get("K", 500))
    consent = _text("study.consent", s.get("consent", DEFAULT_CONSENT))

    raw = data.get("conditions")
    if not isinstance(raw, list) or not raw:
        raise InvalidConfigError("conditions: expected at least one [[conditions]] table")
    conds = []
    for i, c in enumerate(raw):
        c = _table(f"conditions[{i}]", c)
        _unknown(f"conditions[{i}]", c, {"name", "robot", "model"})
        cname = _text(f"conditions[{i}].name", c.get("name"), limit=60)
        robot = c.get("robot", "silent")
        if robot not in ROBOTS:
            raise InvalidConfigError(f"conditions[{i}].robot: expected one of {ROBOTS}, got "
                                     f"{robot!r}")
        if robot != "silent" and task != "shared_workspace":
            raise InvalidConfigError(f"conditions[{i}].robot: {robot!r} needs the "
                                     "communication task (study.task = 'shared_workspace')")
        model = _text(f"conditions[{i}].model", c.get("model", "hand-crafted"), limit=500)
        if model != "hand-crafted" and not model.endswith(".npz"):
            raise InvalidConfigError(f"conditions[{i}].model: expected 'hand-crafted' or an "
                                     f"AMM file ending in .npz, got {model!r}")
        if any(o.name == cname for o in conds):
            raise InvalidConfigError(f"conditions[{i}].name: {cname!r} is used twice")
        conds.append(Condition(cname, robot, model))

    tr = _table("training", data.get("training", {}))
    _unknown("training", tr, {"condition", "max_steps"})
    tcond = tr.get("condition", conds[0].name)
    if tcond not in [c.name for c in conds]:
        raise InvalidConfigError(f"training.condition: {tcond!r} is not a condition "
                                 f"({', '.join(c.name for c in conds)})")
    tsteps = positive_int("training.max_steps", tr.get("max_steps", min(40, max_steps)))

    q = _table("questionnaire", data.get("questionnaire", {}))
    _unknown("questionnaire", q, {"scale", "items", "open"})
    scale = positive_int("questionnaire.scale", q.get("scale", 7), minimum=2)
    if scale > 11:
        raise InvalidConfigError(f"questionnaire.scale: at most 11 points, got {scale}")
    items = TABLE_5_3
    if "items" in q:
        if not isinstance(q["items"], list) or not q["items"]:
            raise InvalidConfigError("questionnaire.items: expected a non-empty list of tables")
        items = []
        for i, it in enumerate(q["items"]):
            it = _table(f"questionnaire.items[{i}]", it)
            _unknown(f"questionnaire.items[{i}]", it, {"id", "text", "group", "reverse"})
            iid = _text(f"questionnaire.items[{i}].id", it.get("id"), limit=20)
            if not iid.replace("_", "").isalnum() or any(o.id == iid for o in items):
                raise InvalidConfigError(f"questionnaire.items[{i}].id: {iid!r} must be "
                                         "letters, digits or _ and unique")
            rev = it.get("reverse", False)
            if not isinstance(rev, bool):
                raise InvalidConfigError(f"questionnaire.items[{i}].reverse: expected true or "
                                         f"false, got {rev!r}")
            items.append(Item(iid, _text(f"questionnaire.items[{i}].text", it.get("text"),
                                         limit=300),
                              _text(f"questionnaire.items[{i}].group", it.get("group", "Items"),
                                    limit=60), rev))
        items = tuple(items)
    opens = OPEN_QUESTIONS
    if "open" in q:
        if not isinstance(q["open"], list):
            raise InvalidConfigError("questionnaire.open: expected a list of questions")
        opens = tuple(_text(f"questionnaire.open[{i}]", v, limit=300)
                      for i, v in enumerate(q["open"]))

    cap = _table("capacity", data.get("capacity", {}))
    _unknown("capacity", cap, {"per_core", "abandon_minutes"})
    per_core = positive_float("capacity.per_core", cap.get("per_core", 3.0))
    abandon = positive_float("capacity.abandon_minutes", cap.get("abandon_minutes", 60.0))

    digest = hashlib.sha256(repr((name, task, size, step_s, budget, max_steps, reps, seed,
                                  consent, conds, tcond, tsteps, scale, items, opens, K))
                            .encode()).hexdigest()[:16]
    return Study(name, task, size, step_s, budget, max_steps, reps, seed, consent,
                 tuple(conds), tcond, tsteps, scale, items, opens, per_core, abandon, K,
                 source, base_dir, digest)


def load_study(path: str | os.PathLike) -> Study:
    """Read and check a study file (module docs)."""
    p = Path(path)
    if not p.is_file():
        raise InvalidConfigError(f"STUDY: no study file at {str(path)!r}")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InvalidConfigError(f"STUDY: {str(path)!r} is not valid TOML ({exc})") from None
    return parse_study(data, source=str(p), base_dir=str(p.parent))
