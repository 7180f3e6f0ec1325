"""The ``overcooked-ai`` package's simulator beside ours: the transition check.

Every recorded state of the 2019 human games, with the joint action taken in it, gives the
package's next state (``OvercookedGridworld.get_state_transition``, the package's 1.1.0
cooking rules, the onion-soup order of its layouts); :func:`check_transitions` steps ours
from the same state and counts the rows where the two disagree (positions, orientations,
held objects, pots, counters or points).

The package's top-level ``__init__`` registers a Gym environment and so imports ``gym``,
which its simulator does not use; :func:`simulator` loads ``overcooked_ai_py.mdp`` without
running it when ``gym`` is absent (the package is installed ``--no-deps``).
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import types
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..errors import InvalidDataError
from .kitchen import COOK_TIME, Kitchen

__all__ = ["simulator", "package_mdp", "to_package_state", "from_package_state",
           "TransitionCheck", "check_transitions", "data_transitions"]

_HINT = ("the transition check needs the 'overcooked-ai' package: "
         "`pip install --no-deps overcooked-ai==1.1.0` (make test installs it)")
_ORDER = [{"ingredients": ["onion", "onion", "onion"]}]


def simulator():
    """The package's ``overcooked_mdp`` module."""
    spec = importlib.util.find_spec("overcooked_ai_py")
    if spec is None or not spec.submodule_search_locations:
        raise InvalidDataError(f"overcooked-ai: not installed; {_HINT}")
    if "overcooked_ai_py" not in sys.modules and importlib.util.find_spec("gym") is None:
        pkg = types.ModuleType("overcooked_ai_py")
        pkg.__path__ = list(spec.submodule_search_locations)
        pkg.__spec__ = spec
        sys.modules["overcooked_ai_py"] = pkg
    return importlib.import_module("overcooked_ai_py.mdp.overcooked_mdp")


def package_mdp(grid: Sequence[str]):
    """The package's gridworld of ``grid`` with its layouts' one order (three onions)."""
    m = simulator()
    return m.OvercookedGridworld.from_grid(list(grid), {"start_all_orders": _ORDER})


def to_package_state(state: dict):
    """A 2019 state dict as the package's ``OvercookedState`` (objects as a list, the order)."""
    m = simulator()
    objects = state["objects"]
    objects = list(objects.values()) if isinstance(objects, dict) else list(objects)
    d = {"players": state["players"], "objects": objects, "all_orders": _ORDER,
         "bonus_orders": [], "timestep": 0}
    return m.OvercookedState.from_dict(d)


def from_package_state(kitchen: Kitchen, st) -> np.ndarray:
    """The package's state as our flat state."""
    d = st.to_dict()
    for p in d["players"]:
        if p["held_object"] is not None and p["held_object"]["name"] == "soup":
            p["held_object"]["cooking_tick"] = COOK_TIME  # held soups are ready
    return kitchen.from_data(d)


_ACTIONS = [(0, -1), (0, 1), (1, 0), (-1, 0), (0, 0), "interact"]


@dataclass
class TransitionCheck:
    """Rows checked and those that differ (the first few kept, with both next states)."""

    layout: str
    checked: int = 0
    mismatches: int = 0
    examples: list = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"layout": self.layout, "checked": self.checked, "mismatches": self.mismatches,
                "examples": self.examples[:3]}


def data_transitions(frame, layout: str, max_games: int | None = None):
    """``(grid, states, joint actions)`` of the recorded steps of ``layout`` in a 2019
    games DataFrame (``max_games``: the first games only)."""
    from ..datasets.overcooked import _layout_name, _literal, parse_action

    rows = frame[[_layout_name(n) == layout for n in frame["layout_name"]]]
    games = rows.groupby(["workerid_num", "round_num"], sort=True)
    grid, states, actions = None, [], []
    for k, (_, game) in enumerate(games):
        if max_games is not None and k >= max_games:
            break
        game = game.sort_values("cur_gameloop", kind="stable")
        grid = tuple(_literal(game["layout"].iloc[0], "layout"))
        for st, ja in zip(game["state"], game["joint_action"]):
            ja = _literal(ja, "joint_action")
            states.append(_literal(st, "state"))
            actions.append((parse_action(ja[0]), parse_action(ja[1])))
    if grid is None:
        raise InvalidDataError(f"layout: no games of {layout!r} in the data")
    return grid, states, np.array(actions, dtype=np.int64).reshape(-1, 2)


def check_transitions(layout: str, states: Sequence[dict], actions: np.ndarray,
                      grid: Sequence[str], *, auto_cook: bool = False) -> TransitionCheck:
    """Step each recorded ``states[i]`` with ``actions[i]`` in the package and in ours
    (``auto_cook``: ours under the study's older rules, which must then disagree)."""
    kitchen = Kitchen(layout, auto_cook)
    mdp = package_mdp(grid)
    ours = np.stack([kitchen.from_data(s) for s in states]) if len(states) else \
        np.zeros((0, kitchen.state_len), dtype=np.int64)
    nxt, rew = kitchen.game.step_batch(ours, np.asarray(actions, dtype=np.int64))
    out = TransitionCheck(layout)
    for i, st in enumerate(states):
        ja = (_ACTIONS[actions[i, 0]], _ACTIONS[actions[i, 1]])
        pkg_next, info = mdp.get_state_transition(to_package_state(st), ja)
        want = from_package_state(kitchen, pkg_next)
        want_r = float(sum(info["sparse_reward_by_agent"]))
        out.checked += 1
        if not (np.array_equal(want, nxt[i]) and want_r == rew[i]):
            out.mismatches += 1
            if len(out.examples) < 3:
                out.examples.append({"row": i, "package": want.tolist(), "ours": nxt[i].tolist(),
                                     "package_reward": want_r, "our_reward": float(rew[i])})
    return out
