"""The Rust Overcooked kitchen (``adacorl._core.OvercookedGame``) with the 2019 games' state
dicts read into it.

A state is a flat int array (``Kitchen.state_len`` long): for each chef ``cell`` (the
dataset's floor-cell numbering), ``orientation`` (north, south, east, west) and ``held``
(:data:`OBJECTS`); for each pot its onions and cooking tick (-1 idle, ready at 20); for
each counter the object on it. Actions are the dataset's: north, south, east, west, stay,
interact (0..5).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from .. import _core
from ..errors import InvalidConfigError, InvalidDataError

__all__ = ["LAYOUTS", "OBJECTS", "COOK_TIME", "Kitchen", "check_layout"]

LAYOUTS = ("cramped_room", "asymmetric_advantages", "coordination_ring", "forced_coordination",
           "counter_circuit")
OBJECTS = ("nothing", "onion", "dish", "soup1", "soup2", "soup3")
COOK_TIME = 20
_DIRS = {(0, -1): 0, (0, 1): 1, (1, 0): 2, (-1, 0): 3}
_DATA_NAMES = {"random0": "forced_coordination", "random3": "counter_circuit"}


def check_layout(layout: Any, name: str = "layout") -> str:
    """``layout`` as one of :data:`LAYOUTS` (the data's ``random0`` / ``random3`` too)."""
    if not isinstance(layout, str):
        raise InvalidConfigError(f"{name}: expected a layout name, got {layout!r}")
    lay = _DATA_NAMES.get(layout, layout)
    if lay not in LAYOUTS:
        raise InvalidConfigError(f"{name}: unknown layout {layout!r}; choose from {list(LAYOUTS)}")
    return lay


class Kitchen:
    """One kitchen: ``Kitchen("cramped_room")``; ``auto_cook=True`` plays the study's older
    rules (a full pot starts cooking by itself) instead of the package's."""

    def __init__(self, layout: str, auto_cook: bool = False, *, name: str = "layout"):
        self.layout = check_layout(layout, name)
        if not isinstance(auto_cook, (bool, np.bool_)):
            raise InvalidConfigError(f"auto_cook: expected True or False, got {auto_cook!r}")
        self.auto_cook = bool(auto_cook)
        self.game = _core.OvercookedGame(self.layout, self.auto_cook)
        self.cells = [tuple(c) for c in self.game.cells]
        self._cell = {c: k for k, c in enumerate(self.cells)}
        self.pots = [tuple(p) for p in self.game.pots]
        self.counters = [tuple(c) for c in self.game.counters]
        self._pot = {p: k for k, p in enumerate(self.pots)}
        self._counter = {c: k for k, c in enumerate(self.counters)}
        self.state_len = self.game.state_len
        self.num_features = self.game.num_features

    def start(self) -> np.ndarray:
        return self.game.start()

    def step(self, state: np.ndarray, a0: int, a1: int):
        """``(next state, points, events)`` (events: potted, dish taken, soup taken, served;
        per chef)."""
        return self.game.step(np.asarray(state, dtype=np.int64), int(a0), int(a1))

    def features(self, states: np.ndarray, player: int) -> np.ndarray:
        """Chef ``player``'s behaviour-cloning features, float32 ``(N, num_features)``."""
        return self.game.features_batch(np.atleast_2d(np.asarray(states, dtype=np.int64)), player)

    # ------------------------------------------------------------- the 2019 data
    def to_data(self, state: np.ndarray) -> dict:
        """A flat state as a state dict in the 2019 games' form (the inverse of
        :meth:`from_data`; a pot's timer 0 is idle there, so a started pot shows 1 or more)."""
        state = np.asarray(state)
        inv = {v: k for k, v in _DIRS.items()}

        def obj(code: int, pos) -> dict | None:
            if code == 0:
                return None
            if code <= 2:
                return {"name": OBJECTS[code], "position": list(pos)}
            return {"name": "soup", "position": list(pos), "state": ["onion", code - 2, COOK_TIME]}

        players = []
        for i in range(2):
            cell, ori, held = (int(v) for v in state[3 * i:3 * i + 3])
            pos = self.cells[cell]
            players.append({"position": list(pos), "orientation": list(inv[ori]),
                            "held_object": obj(held, pos)})
        objects = {}
        for k, pos in enumerate(self.pots):
            n, tick = int(state[6 + 2 * k]), int(state[7 + 2 * k])
            if n:
                objects[f"{pos[0]},{pos[1]}"] = {"name": "soup", "position": list(pos),
                                                 "state": ["onion", n, max(tick, 0)]}
        base = 6 + 2 * len(self.pots)
        for k, pos in enumerate(self.counters):
            o = obj(int(state[base + k]), pos)
            if o is not None:
                objects[f"{pos[0]},{pos[1]}"] = o
        return {"players": players, "objects": objects}

    def _object(self, obj: Mapping[str, Any], where: str) -> int:
        name = obj.get("name")
        if name == "onion":
            return 1
        if name == "dish":
            return 2
        if name == "soup":
            n, ready = _soup(obj, where)
            if not ready:
                raise InvalidDataError(f"{where}: a soup away from a pot is not ready ({obj!r})")
            return 2 + n
        raise InvalidDataError(f"{where}: unknown object {obj!r} (onion soup only)")

    def from_data(self, state: Mapping[str, Any]) -> np.ndarray:
        """A state dict of the 2019 games (``{"players": [...], "objects": {"x,y": ...}}``)
        as a flat state; a cooking soup's timer above 20 is a ready soup (the package reads
        it so)."""
        out = np.zeros(self.state_len, dtype=np.int64)
        try:
            players = state["players"]
            objects = state["objects"]
        except (KeyError, TypeError):
            raise InvalidDataError(f"state: expected players and objects, got {state!r}") from None
        objects = objects.values() if isinstance(objects, Mapping) else objects
        pots = 6 + 2 * np.arange(len(self.pots))
        out[pots + 1] = -1
        for i, p in enumerate(players):
            pos = tuple(p["position"])
            if pos not in self._cell:
                raise InvalidDataError(f"state: chef {i} at {pos}, not a floor cell of {self.layout}")
            ori = _DIRS.get(tuple(p["orientation"]))
            if ori is None:
                raise InvalidDataError(f"state: chef {i} faces {p['orientation']!r}")
            held = p.get("held_object")
            out[3 * i:3 * i + 3] = (self._cell[pos], ori,
                                    0 if not held else self._object(held, f"state: chef {i}"))
        base = 6 + 2 * len(self.pots)
        for obj in objects:
            pos = tuple(obj["position"])
            if pos in self._pot:
                n, ready = _soup(obj, f"state: pot at {pos}")
                tick = _tick(obj)
                out[pots[self._pot[pos]]:pots[self._pot[pos]] + 2] = (n, COOK_TIME if ready else tick)
            elif pos in self._counter:
                out[base + self._counter[pos]] = self._object(obj, f"state: counter at {pos}")
            else:
                raise InvalidDataError(f"state: object at {pos}, neither a pot nor a counter")
        return out


def _soup(obj: Mapping[str, Any], where: str) -> tuple[int, bool]:
    """``(onions, ready)`` of a soup dict: the data's ``state: [name, n, time]`` or the
    package's ``_ingredients`` / ``cooking_tick``."""
    if "state" in obj:
        kind, n, time = obj["state"]
        if kind != "onion":
            raise InvalidDataError(f"{where}: a {kind} soup (onion soup only)")
        return int(n), int(time) >= COOK_TIME
    n = len(obj.get("_ingredients", ()))
    return n, int(obj.get("cooking_tick", -1)) >= COOK_TIME


def _tick(obj: Mapping[str, Any]) -> int:
    if "state" in obj:
        t = int(obj["state"][2])
        return -1 if t == 0 else min(t, COOK_TIME)
    return min(int(obj.get("cooking_tick", -1)), COOK_TIME)
