"""One factor of a task: named states and actions, a transition table, events and groups.

A factor's table is kept as padded successor lists (the layout the Rust core takes):
``next, prob, event`` of shape ``(contexts, states, actions, width)``, row ``(c, s, a)``
holding up to ``width`` outcomes; unused entries have probability 0. ``events[0]`` is
always ``"none"``. ``groups`` name sets of states (a landmark, a region of the robot's
configuration space) for the parts of a task that relate factors (safety, contexts,
rewards).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from ..errors import InvalidTaskError

__all__ = ["Factor", "RowTable", "resolve_states", "resolve_one"]

NONE_EVENT = "none"


def _names(kind: str, factor: str, names: Sequence[str]) -> tuple[str, ...]:
    out = tuple(str(n) for n in names)
    if not out:
        raise InvalidTaskError(f"{factor}: needs at least one {kind}")
    seen: dict[str, int] = {}
    for i, n in enumerate(out):
        if n in seen:
            raise InvalidTaskError(f"{factor}: {kind} {n!r} is listed twice (at {seen[n]} and {i})")
        seen[n] = i
    return out


def resolve_one(where: str, ref: Any, names: Sequence[str], index: Mapping[str, int]) -> int:
    """A state or action given by name or index, as an index; errors name ``where``."""
    if isinstance(ref, (bool, np.bool_)):
        raise InvalidTaskError(f"{where}: expected a name or an index, got {ref!r}")
    if isinstance(ref, (int, np.integer)):
        if not 0 <= ref < len(names):
            raise InvalidTaskError(f"{where}: index {int(ref)} is outside 0..{len(names)}")
        return int(ref)
    if isinstance(ref, str):
        if ref not in index:
            shown = ", ".join(list(names)[:8]) + (", ..." if len(names) > 8 else "")
            raise InvalidTaskError(f"{where}: unknown name {ref!r} (known: {shown})")
        return index[ref]
    raise InvalidTaskError(f"{where}: expected a name or an index, got {ref!r}")


def resolve_states(where: str, refs: Any, factor: "Factor") -> np.ndarray:
    """A list of state names, indices or group names as a sorted index array."""
    if isinstance(refs, (str, int, np.integer)) and not isinstance(refs, bool):
        refs = [refs]
    if not isinstance(refs, Iterable):
        raise InvalidTaskError(f"{where}: expected a list of states or groups, got {refs!r}")
    out: set[int] = set()
    for i, ref in enumerate(refs):
        if isinstance(ref, str) and ref in factor.groups:
            out.update(int(s) for s in factor.groups[ref])
        else:
            out.add(resolve_one(f"{where}[{i}]", ref, factor.states, factor.state_index))
    return np.array(sorted(out), dtype=np.int64)


@dataclass
class RowTable:
    """Rows under construction: ``rows[(c, s, a)] = [(next, prob, event), ...]``."""

    contexts: int
    states: int
    actions: int
    rows: dict[tuple[int, int, int], list[tuple[int, float, int]]] = field(default_factory=dict)

    def set(self, c: int, s: int, a: int, outcomes: list[tuple[int, float, int]]) -> None:
        self.rows[(c, s, a)] = outcomes

    def arrays(self, factor: str, state_names: Sequence[str], action_names: Sequence[str],
               default: list[tuple[int, float, int]] | None = None,
               stay_default: bool = False):
        """``(next, prob, event)`` padded arrays; a missing row is an error unless a default
        (or staying put) is allowed."""
        width = max([len(v) for v in self.rows.values()] + [1])
        shape = (self.contexts, self.states, self.actions, width)
        nxt = np.zeros(shape, dtype=np.uint32)
        prob = np.zeros(shape, dtype=np.float64)
        ev = np.zeros(shape, dtype=np.uint32)
        for c in range(self.contexts):
            for s in range(self.states):
                for a in range(self.actions):
                    row = self.rows.get((c, s, a))
                    if row is None and self.contexts > 1:
                        row = self.rows.get((0, s, a))
                    if row is None:
                        if stay_default:
                            row = [(s, 1.0, 0)]
                        elif default is not None:
                            row = default
                        else:
                            raise InvalidTaskError(
                                f"{factor}: no transition for state {state_names[s]!r}, action "
                                f"{action_names[a]!r} (every state-action pair needs one)")
                    for m, (n, p, e) in enumerate(row):
                        nxt[c, s, a, m] = n
                        prob[c, s, a, m] = p
                        ev[c, s, a, m] = e
        return nxt, prob, ev


@dataclass
class Factor:
    """A validated factor (see the module docs). Build through :class:`TaskBuilder` or the
    templates; the Rust core checks every row again when the task is compiled."""

    name: str
    states: tuple[str, ...]
    actions: tuple[str, ...]
    next: np.ndarray
    prob: np.ndarray
    event: np.ndarray
    events: tuple[str, ...] = (NONE_EVENT,)
    groups: dict[str, np.ndarray] = field(default_factory=dict)
    initial: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.states = _names("state", self.name, self.states)
        self.actions = _names("action", self.name, self.actions)
        self.events = _names("event", self.name, self.events)
        if self.events[0] != NONE_EVENT:
            raise InvalidTaskError(f"{self.name}: events[0] must be {NONE_EVENT!r}, got "
                                   f"{self.events[0]!r}")
        shape = self.prob.shape
        if self.prob.ndim != 4 or shape[1:3] != (len(self.states), len(self.actions)):
            raise InvalidTaskError(
                f"{self.name}: table of shape {shape} does not fit {len(self.states)} states x "
                f"{len(self.actions)} actions (want (contexts, states, actions, width))")
        for arr in (self.next, self.event):
            if arr.shape != shape:
                raise InvalidTaskError(f"{self.name}: next/event shapes {self.next.shape}, "
                                       f"{self.event.shape} differ from prob's {shape}")
        self.state_index = {n: i for i, n in enumerate(self.states)}
        self.action_index = {n: i for i, n in enumerate(self.actions)}
        self.event_index = {n: i for i, n in enumerate(self.events)}
        for g, members in list(self.groups.items()):
            arr = np.asarray(members, dtype=np.int64)
            if arr.ndim != 1 or (arr.size and (arr.min() < 0 or arr.max() >= len(self.states))):
                raise InvalidTaskError(f"{self.name}: group {g!r} holds states outside "
                                       f"0..{len(self.states)}")
            if g in self.state_index:
                raise InvalidTaskError(f"{self.name}: group {g!r} has the name of a state")
            self.groups[g] = arr

    @property
    def n_states(self) -> int:
        return len(self.states)

    @property
    def n_actions(self) -> int:
        return len(self.actions)

    @property
    def n_contexts(self) -> int:
        return int(self.prob.shape[0])

    def state(self, where: str, ref: Any) -> int:
        return resolve_one(where, ref, self.states, self.state_index)

    def action(self, where: str, ref: Any) -> int:
        return resolve_one(where, ref, self.actions, self.action_index)

    def dense(self, context: int = 0) -> np.ndarray:
        """``T[s, a, s2]`` of one context, summed over events, shape ``(S, A, S)``."""
        S, A = self.n_states, self.n_actions
        T = np.zeros((S, A, S))
        c = min(context, self.n_contexts - 1)
        idx_s, idx_a = np.meshgrid(np.arange(S), np.arange(A), indexing="ij")
        for m in range(self.prob.shape[3]):
            np.add.at(T, (idx_s, idx_a, self.next[c, :, :, m]), self.prob[c, :, :, m])
        return T

    def core_args(self) -> tuple:
        """The tuple the Rust binding takes for this factor."""
        return (np.ascontiguousarray(self.next, dtype=np.uint32),
                np.ascontiguousarray(self.prob, dtype=np.float64),
                np.ascontiguousarray(self.event, dtype=np.uint32),
                len(self.events), list(self.states), list(self.actions))
