"""What a developer specifies about communication (thesis Sec. 6.4-6.8).

* The communication space ``A_RC`` (Sec. 6.4): :class:`Inform` ("I am going to pour at cup
  2": the robot shares its intent and commits to it), :class:`Ask` ("Where are you
  going?") and :class:`Command` ("Please make the next sandwich at station M"); each is
  grounded in the task: an inform in the robot event that fulfils it, a command in the
  human intent it asks for and the human states where it can be followed. The type
  *answer* is handled by policy: the robot always answers (Sec. 6.4.1).
* The cost model (Sec. 6.6.1, Eq. 6.1): ``R_c = -rho_a exp((1 - t_RC / h_RC) ln rho_b)``
  for a message ``t_RC`` steps after the previous one (``t_RC >= h_RC``: ``-rho_a``); an
  inform earns ``commitment_reward`` when the robot does what it announced and
  ``commitment_penalty`` when it does another such thing first.
* Compliance (Sec. 6.7.2): how a message changes the human's behaviour, as the probability
  ``p`` that the human's next intent follows a command (where it can) or avoids the
  robot's announced subgoal; any other effect can be given as tables (:class:`Override`).
* The human's communication (Sec. 6.8): responsivity ``p_r``, truthfulness ``p_t``,
  unprompted tell ``p_a`` (:class:`Responses`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..errors import InvalidModelError

__all__ = ["Inform", "Ask", "Command", "Override", "CostModel", "Responses", "CommSpec",
           "message_cost"]


def _number(where: str, v: Any, what: str = "a number") -> float:
    """A real number: not a bool (``True`` is no probability or cost), not a string."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer,
                                                            np.floating)):
        raise InvalidModelError(f"{where}: expected {what}, got {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise InvalidModelError(f"{where}: must be finite, got {v!r}")
    return x


def _prob(where: str, p: Any) -> float:
    v = _number(where, p, "a probability")
    if not 0.0 <= v <= 1.0:
        raise InvalidModelError(f"{where}: must lie in [0, 1], got {p!r}")
    return v


def _names(where: str, v: Any) -> tuple[str, ...]:
    """A list of names; a bare string is refused (it would read as its letters)."""
    if isinstance(v, str) or not isinstance(v, (list, tuple)):
        raise InvalidModelError(f"{where}: expected a list of names, got {v!r}")
    return tuple(_name(f"{where}[{i}]", n) for i, n in enumerate(v))


def _name(where: str, n: Any) -> str:
    if not isinstance(n, str) or not n:
        raise InvalidModelError(f"{where}: expected a non-empty name, got {n!r}")
    return n


@dataclass(frozen=True)
class Inform:
    """"I am going to <action> at <landmark>": fulfilled by the robot event ``event``;
    after it, the human avoids the intents ``avoid`` (the landmarks the robot's subgoal
    takes) with probability ``compliance`` when choosing its next intent."""

    name: str
    event: str
    avoid: tuple[str, ...] = ()
    compliance: float = 0.8

    kind = "inform"

    def __post_init__(self) -> None:
        _name("Inform.name", self.name)
        _name(f"{self.name}.event", self.event)
        object.__setattr__(self, "avoid", _names(f"{self.name}.avoid", self.avoid))
        object.__setattr__(self, "compliance", _prob(f"{self.name}.compliance", self.compliance))


@dataclass(frozen=True)
class Ask:
    """"Where are you going?": the human answers with its responsivity; no compliance."""

    name: str = "ask"

    kind = "ask"

    def __post_init__(self) -> None:
        _name("Ask.name", self.name)


@dataclass(frozen=True)
class Command:
    """"Please make the next sandwich at <landmark>": while the command is fresh (within
    ``h_RC`` steps) and the human is in one of ``when_human_in`` (where it can be followed:
    the pantry), an intent that ends is followed by ``target`` with probability
    ``compliance``."""

    name: str
    target: str
    when_human_in: tuple[str, ...] = ()
    compliance: float = 0.8

    kind = "command"

    def __post_init__(self) -> None:
        _name("Command.name", self.name)
        _name(f"{self.name}.target", self.target)
        object.__setattr__(self, "when_human_in",
                           _names(f"{self.name}.when_human_in", self.when_human_in))
        object.__setattr__(self, "compliance", _prob(f"{self.name}.compliance", self.compliance))


@dataclass(frozen=True)
class Override:
    """The general compliance of Sec. 6.7.2: while ``message`` is in effect, the human's
    ``T_x`` (indirect influence, shape ``(K, S_H, A_H, K)``) and/or ``pi`` (direct, shape
    ``(K, S_H, A_H)``) are these tables instead of the interim model's."""

    message: str
    T_x: Any = None
    pi: Any = None


@dataclass(frozen=True)
class CostModel:
    """Eq. 6.1 with ``rho_a <= rho_b`` and an interruption interval of ``h`` steps (the
    thesis: rho_a = 1, rho_b = 15, 3 s = 10 steps at 0.3 s); ``per_type`` overrides
    ``(rho_a, rho_b)`` for "inform", "ask" or "command". The commitment reward of an
    inform kept (the thesis gives no value) stays below ``rho_a``, so that announcing pays
    only through its effect on the human, never by itself."""

    rho_a: float = 1.0
    rho_b: float = 15.0
    h: int = 10
    commitment_reward: float = 0.5
    commitment_penalty: float = -5.0
    per_type: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if isinstance(self.h, bool) or not isinstance(self.h, (int, np.integer)) or self.h < 1:
            raise InvalidModelError(f"cost.h: expected an interval of >= 1 steps, got {self.h!r}")
        if not isinstance(self.per_type, dict):
            raise InvalidModelError(f"cost.per_type: expected a mapping of type -> (rho_a, "
                                    f"rho_b), got {self.per_type!r}")
        pairs = {}
        for kind, pair in [("", (self.rho_a, self.rho_b))] + list(self.per_type.items()):
            where = f"cost.per_type.{kind}" if kind else "cost"
            if kind and kind not in ("inform", "ask", "command"):
                raise InvalidModelError(f"cost.per_type: unknown type {kind!r} (inform, ask, "
                                        "command)")
            if isinstance(pair, (str, bytes)) or not isinstance(pair, (list, tuple)) or len(
                    pair) != 2:
                raise InvalidModelError(f"{where}: expected a pair (rho_a, rho_b), got {pair!r}")
            a = _number(f"{where}.rho_a" if kind else "cost.rho_a", pair[0])
            b = _number(f"{where}.rho_b" if kind else "cost.rho_b", pair[1])
            if a <= 0:
                raise InvalidModelError(f"{where}: rho_a and rho_b must be finite and > 0, got "
                                        f"({pair[0]!r}, {pair[1]!r})")
            if b < a:
                raise InvalidModelError(f"{where}: rho_b ({pair[1]!r}) must be >= rho_a "
                                        f"({pair[0]!r})")
            if kind:
                pairs[kind] = (a, b)
        object.__setattr__(self, "per_type", pairs)
        for name in ("commitment_reward", "commitment_penalty"):
            _number(f"cost.{name}", getattr(self, name))

    def rho(self, kind: str) -> tuple[float, float]:
        a, b = self.per_type.get(kind, (self.rho_a, self.rho_b))
        return float(a), float(b)


def message_cost(cost: CostModel, kind: str, t: int) -> float:
    """Eq. 6.1: the reward (a negative cost) of a ``kind`` message ``t`` steps after the
    previous one."""
    a, b = cost.rho(kind)
    frac = min(max(t, 0), cost.h) / cost.h
    return -a * math.exp((1.0 - frac) * math.log(b))


@dataclass(frozen=True)
class Responses:
    """The human's communication (Sec. 6.8; the thesis: 0.9, 0.9, 0.01)."""

    p_r: float = 0.9
    p_t: float = 0.9
    p_a: float = 0.01

    def __post_init__(self) -> None:
        for n in ("p_r", "p_t", "p_a"):
            object.__setattr__(self, n, _prob(f"responses.{n}", getattr(self, n)))


@dataclass(frozen=True)
class CommSpec:
    """A communication capability: messages, cost, compliance tables, responses."""

    messages: tuple = ()
    cost: CostModel = field(default_factory=CostModel)
    responses: Responses = field(default_factory=Responses)
    overrides: tuple = ()

    def __post_init__(self) -> None:
        msgs = tuple(self.messages)
        if not msgs:
            raise InvalidModelError("messages: a communication space needs at least one message")
        names = [m.name for m in msgs]
        for m in msgs:
            if not isinstance(m, (Inform, Ask, Command)):
                raise InvalidModelError(f"messages: expected Inform, Ask or Command, got {m!r}")
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise InvalidModelError(f"messages: {sorted(dup)[0]!r} is listed twice")
        object.__setattr__(self, "messages", msgs)
        object.__setattr__(self, "overrides", tuple(self.overrides))
        for o in self.overrides:
            if not isinstance(o, Override) or o.message not in names:
                raise InvalidModelError(f"overrides: {o!r} names no message of {names}")
        if not isinstance(self.cost, CostModel):
            raise InvalidModelError(f"cost: expected a CostModel, got {self.cost!r}")
        if not isinstance(self.responses, Responses):
            raise InvalidModelError(f"responses: expected Responses, got {self.responses!r}")

    def names(self) -> list[str]:
        return [m.name for m in self.messages]


def check_grounding(spec: CommSpec, intents: Sequence[str], human_groups: dict,
                    human_states: Sequence[str], robot_events: Sequence[str]) -> None:
    """Every message's grounding exists in the task and the human model."""
    for m in spec.messages:
        if isinstance(m, Inform):
            if m.event not in robot_events:
                raise InvalidModelError(f"{m.name}.event: the robot raises no event {m.event!r} "
                                        f"(events: {list(robot_events[1:])})")
            for a in m.avoid:
                if a not in intents:
                    raise InvalidModelError(f"{m.name}.avoid: unknown landmark {a!r} "
                                            f"(intents: {list(intents)})")
        if isinstance(m, Command):
            if m.target not in intents:
                raise InvalidModelError(f"{m.name}.target: unknown landmark {m.target!r} "
                                        f"(intents: {list(intents)})")
            for w in m.when_human_in:
                if w not in human_groups and w not in human_states:
                    raise InvalidModelError(f"{m.name}.when_human_in: unknown landmark {w!r}")
