"""The 2019 Overcooked-AI human-human games as AMM traces (Carroll et al., NeurIPS 2019).

Carroll, Shah, Ho, Griffiths, Seshia, Abbeel and Dragan, "On the Utility of Learning about
Humans for Human-AI Coordination" (NeurIPS 2019) recorded pairs of people cooking onion soup
together in five kitchens. The games ship as two pickled pandas DataFrames inside the
``overcooked-ai`` Python package (version 1.1.0: ``overcooked_ai_py/data/human_data/
clean_train_trials.pickle`` and ``clean_test_trials.pickle``, the paper's train/test split).
This module reads them with pandas; it never imports the Overcooked simulator.

What a trace is
---------------
One trace per player and game: every step of the game (one row of the DataFrame) gives that
player's state and action. The five layouts, under their current names (the data uses the
old names ``random0`` and ``random3`` for two of them, mapped here):
``cramped_room``, ``asymmetric_advantages``, ``coordination_ring``, ``forced_coordination``
(``random0``) and ``counter_circuit`` (``random3``).

Encodings (documented in ``docs/real_data.md`` too)
---------------------------------------------------
* ``s`` -- the player's cell and orientation, ``s = cell * 4 + orientation``, where ``cell``
  numbers the kitchen's floor cells (grid characters ``' '``, ``'1'``, ``'2'``) row by row
  (:func:`floor_cells`) and ``orientation`` is ``north, south, east, west`` (0..3). With
  ``held_object=True`` the held object joins it: ``s = (cell * 4 + orientation) * 4 + held``
  with ``held`` in ``nothing, onion, dish, soup`` (0..3). So ``|S| = 4 n_cells`` or
  ``16 n_cells`` (:class:`StateEncoder`).
* ``a`` -- the six actions in Overcooked's order: ``north, south, east, west, stay,
  interact`` (0..5).
* ``x`` -- the player's next subtask, derived from the future of the trace
  (:func:`subtask_labels`): ``get_onion, put_onion, get_dish, get_soup, serve`` (0..4). A
  subtask ends when the player's held object changes; the change names it:

  ===========================  ==============  =========================================
  held before -> after          subtask         where it happens in these kitchens
  ===========================  ==============  =========================================
  nothing -> onion              ``get_onion``   an onion dispenser, or a counter
  onion -> nothing              ``put_onion``   a pot, or a counter (a hand-over)
  nothing -> dish, dish -> nothing  ``get_dish``  the dish dispenser / a counter (hand-over)
  dish -> soup, nothing -> soup ``get_soup``    a pot, or a counter (a hand-over)
  soup -> nothing               ``serve``       the serving window, or a counter (hand-over)
  ===========================  ==============  =========================================

  Step ``t`` is labelled with the subtask of the first change at or after it (the change
  between steps ``t'`` and ``t' + 1``, ``t' >= t``); the steps after a trace's last change
  have no subtask ahead and are unknown (-1). Fetching a dish and handing it over on a
  counter is one ``get_dish`` segment: the dish is brought to where the soup is made.

The kitchen's task order as PS1 specifications (:func:`task_order_specs`) follows from the
table: holding an onion, the next subtask is ``put_onion``; holding soup, ``serve``; with a
dish, ``get_soup`` or another ``get_dish`` (after a hand-over); with empty hands, anything but
``put_onion`` and ``serve``. Every labelled trace of the five layouts satisfies them.

``T_s`` is estimated from training counts (:func:`estimate_T_s`); the AMM learners do not need
it (:meth:`adacorl.amm.AMMLearner.fit` accepts ``T_s=None``).

Caching: the first read of a split parses its pickle (a few seconds) and writes one Parquet
file per layout and encoding into the cache folder (``cache_dir``; default
``$ADACORL_CACHE_DIR/overcooked`` or ``~/.cache/adacorl/overcooked``), each atomically; the
file name carries a signature of the source file (size and modification time) and of the
encoding, so a changed source is read again.

Pickles run code when loaded: only the files the package ships are read (their SHA-256 is
checked first, :data:`KNOWN_SHA256`); another file needs ``trust_data=True``.
"""

from __future__ import annotations

import ast
import hashlib
import json
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .._io import atomic_write
from .._readers import short
from ..amm.data import Trajectories
from ..amm.specs import PS1
from ..errors import AdacorlError, InvalidConfigError, InvalidDataError

__all__ = [
    "LAYOUTS", "DATA_LAYOUT_NAMES", "SPLITS", "ACTIONS", "ORIENTATIONS", "HELD", "SUBTASKS",
    "GET_ONION", "PUT_ONION", "GET_DISH", "GET_SOUP", "SERVE", "OvercookedLayout",
    "StateEncoder", "floor_cells", "parse_action", "subtask_labels", "encode_game",
    "task_order_specs", "estimate_T_s", "find_data_dir", "load", "load_layouts",
    "INSTALL_HINT",
]

LAYOUTS = ("cramped_room", "asymmetric_advantages", "coordination_ring", "forced_coordination",
           "counter_circuit")
"""The five kitchens of the 2019 study, under their current names."""

DATA_LAYOUT_NAMES = {"random0": "forced_coordination", "random3": "counter_circuit"}
"""Old layout names used in the 2019 data -> current names (the others are unchanged)."""

SPLITS = {"train": "clean_train_trials.pickle", "test": "clean_test_trials.pickle"}

KNOWN_SHA256 = {
    "clean_train_trials.pickle":
        "28659cfd09ee033d82b56bed905b239f078877e1b09d1f1b916e4bc0480ca4fa",
    "clean_test_trials.pickle":
        "59979552a053f1efe762de976f37dd83e269d70d19b67613c61e856c86705666",
}
"""SHA-256 of the 2019 study's two files as ``overcooked-ai`` 1.1.0 ships them. Reading a
pickle runs whatever code it holds, so only these are read unless the caller says it
trusts the file (``trust_data=True``, ``--trust-data``)."""

ACTIONS = ("north", "south", "east", "west", "stay", "interact")
ORIENTATIONS = ("north", "south", "east", "west")
HELD = ("nothing", "onion", "dish", "soup")
SUBTASKS = ("get_onion", "put_onion", "get_dish", "get_soup", "serve")
GET_ONION, PUT_ONION, GET_DISH, GET_SOUP, SERVE = range(5)

_DIRECTIONS = {(0, -1): 0, (0, 1): 1, (1, 0): 2, (-1, 0): 3}  # (dx, dy) -> orientation
_STAY = 4
_INTERACT = 5
_FLOOR = " 12"
_FORMAT = 1  # bump when the encoding changes: old cache files are then ignored
_COLUMNS = ("layout_name", "layout", "state", "joint_action", "workerid_num", "round_num",
            "cur_gameloop")

INSTALL_HINT = (
    "The Overcooked-AI human-human games (Carroll et al., NeurIPS 2019) ship inside the "
    "'overcooked-ai' Python package: install it without its dependencies with "
    "`pip install --no-deps overcooked-ai==1.1.0` (adacorl never imports it, it only reads "
    "its data files), or point --data-dir (data_dir= from Python) at the folder holding "
    "clean_train_trials.pickle and clean_test_trials.pickle (pandas is needed to read them: "
    "`pip install adacorl[data]`)"
)


# ---------------------------------------------------------------------- encodings
def floor_cells(grid: Sequence[str]) -> np.ndarray:
    """The cells a player can stand on (``' '``, ``'1'``, ``'2'``), row by row: an int array
    ``(n_cells, 2)`` of ``(x, y)`` (column, row), the order that numbers them."""
    cells = [(x, y) for y, row in enumerate(grid) for x, ch in enumerate(row) if ch in _FLOOR]
    if not cells:
        raise InvalidDataError(f"grid: no floor cell in {list(grid)!r}")
    return np.array(cells, dtype=np.int64)


@dataclass(frozen=True)
class StateEncoder:
    """The state index of a player in a kitchen ``grid`` (see the module doc):
    ``s = cell * 4 + orientation``, times 4 plus the held object when ``held_object``."""

    grid: tuple[str, ...]
    held_object: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "grid", tuple(str(r) for r in self.grid))
        cells = floor_cells(self.grid)
        object.__setattr__(self, "_cells", cells)
        object.__setattr__(self, "_index", {(int(x), int(y)): k for k, (x, y) in enumerate(cells)})

    @property
    def n_cells(self) -> int:
        return int(self._cells.shape[0])

    @property
    def n_states(self) -> int:
        return self.n_cells * 4 * (len(HELD) if self.held_object else 1)

    @property
    def cells(self) -> np.ndarray:
        return self._cells.copy()

    def encode(self, position: Sequence[int], orientation: Sequence[int],
               held: str | None = None) -> int:
        """``s`` of a player at ``position (x, y)`` facing ``orientation (dx, dy)`` holding
        ``held`` (an object name or None)."""
        try:
            pos = (int(position[0]), int(position[1]))
            ori = (int(orientation[0]), int(orientation[1]))
        except (TypeError, ValueError, IndexError):
            raise InvalidDataError(f"state: position {position!r} / orientation "
                                   f"{orientation!r} are not pairs of integers") from None
        if pos not in self._index:
            raise InvalidDataError(f"state: position {pos} is not a floor cell of the layout")
        if ori not in _DIRECTIONS:
            raise InvalidDataError(f"state: orientation {ori} is not one of "
                                   f"{sorted(_DIRECTIONS)}")
        s = self._index[pos] * 4 + _DIRECTIONS[ori]
        if self.held_object:
            s = s * len(HELD) + _held_index(held)
        return s

    def decode(self, s: int) -> tuple[tuple[int, int], str, str | None]:
        """``((x, y), orientation name, held object name or None)`` of state ``s`` (the held
        object is None without ``held_object``)."""
        if not 0 <= int(s) < self.n_states:
            raise InvalidDataError(f"s: state {s} outside [0, {self.n_states})")
        s = int(s)
        held = None
        if self.held_object:
            s, h = divmod(s, len(HELD))
            held = HELD[h]
        cell, o = divmod(s, 4)
        x, y = self._cells[cell]
        return (int(x), int(y)), ORIENTATIONS[o], held


def _held_index(held: str | None) -> int:
    if held is None or held == "nothing":
        return 0
    try:
        return HELD.index(held)
    except ValueError:
        raise InvalidDataError(f"state: held object {held!r} is not one of {HELD[1:]} "
                               "(the 2019 games use onions only)") from None


def parse_action(action: Any) -> int:
    """One player's action as the data writes it (``'INTERACT'``, or a move ``[dx, dy]``
    with ``[0, 0]`` for stay) -> its index in :data:`ACTIONS`."""
    if isinstance(action, str):
        if action.upper() == "INTERACT":
            return _INTERACT
        raise InvalidDataError(f"joint_action: unknown action {action!r}")
    try:
        move = (int(action[0]), int(action[1]))
        if len(action) != 2:
            raise ValueError
    except (TypeError, ValueError, IndexError):
        raise InvalidDataError(f"joint_action: unknown action {action!r}") from None
    if move == (0, 0):
        return _STAY
    if move not in _DIRECTIONS:
        raise InvalidDataError(f"joint_action: unknown move {list(move)}")
    return _DIRECTIONS[move]


_EVENTS = {
    (0, 1): GET_ONION, (1, 0): PUT_ONION,
    (0, 2): GET_DISH, (2, 0): GET_DISH,
    (2, 3): GET_SOUP, (0, 3): GET_SOUP,
    (3, 0): SERVE,
}


def subtask_labels(held: Sequence[str | None]) -> np.ndarray:
    """The next subtask of every step of one trace, from the held object of each step
    (names from :data:`HELD`, None = nothing): an int array of the trace's length, -1 where
    no subtask lies ahead (see the module doc for the table of changes)."""
    h = np.array([_held_index(v) for v in held], dtype=np.int64)
    n = h.size
    x = np.full(n, -1, dtype=np.int64)
    if n < 2:
        return x
    change = np.flatnonzero(h[1:] != h[:-1])
    if change.size == 0:
        return x
    codes = np.empty(change.size, dtype=np.int64)
    for k, t in enumerate(change):
        key = (int(h[t]), int(h[t + 1]))
        if key not in _EVENTS:
            raise InvalidDataError(f"held object: step {int(t)} changes from "
                                   f"{HELD[key[0]]!r} to {HELD[key[1]]!r} at once, which no "
                                   "subtask does")
        codes[k] = _EVENTS[key]
    # step t takes the first change at t' >= t
    nxt = np.searchsorted(change, np.arange(n), side="left")
    ahead = nxt < change.size
    x[ahead] = codes[nxt[ahead]]
    return x


def _held_name(player: Mapping[str, Any]) -> str | None:
    obj = player.get("held_object")
    if not obj:
        return None
    if not isinstance(obj, Mapping) or "name" not in obj:
        raise InvalidDataError(f"state: held_object {obj!r} has no name")
    return str(obj["name"])


def encode_game(grid: Sequence[str], states: Sequence[Mapping[str, Any]],
                joint_actions: Sequence[Sequence[Any]], player: int, *,
                held_object: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One player's trace of one game: ``(s, a, x)``, int arrays of the game's length.

    ``states`` are the game's states in order (dicts as in the data: ``{"players":
    [{"position": [x, y], "orientation": [dx, dy], "held_object": {"name": ...}}, ...]}``),
    ``joint_actions`` the actions taken in them (one per player), ``player`` 0 or 1.
    """
    if player not in (0, 1):
        raise InvalidConfigError(f"player: expected 0 or 1, got {player!r}")
    if len(states) != len(joint_actions) or len(states) == 0:
        raise InvalidDataError(f"states: {len(states)} states but {len(joint_actions)} joint "
                               "actions (one per state, and at least one)")
    enc = StateEncoder(tuple(grid), held_object)
    s = np.empty(len(states), dtype=np.int64)
    a = np.empty(len(states), dtype=np.int64)
    held = []
    for t, (st, ja) in enumerate(zip(states, joint_actions)):
        try:
            p = st["players"][player]
            pos, ori = p["position"], p["orientation"]
        except (KeyError, IndexError, TypeError):
            raise InvalidDataError(f"state {t}: has no player {player} with a position and "
                                   "an orientation") from None
        name = _held_name(p)
        held.append(name)
        try:
            s[t] = enc.encode(pos, ori, name)
            if len(ja) != 2:
                raise InvalidDataError(f"expected two actions, got {len(ja)}")
            a[t] = parse_action(ja[player])
        except (InvalidDataError, TypeError) as exc:
            raise InvalidDataError(f"step {t}: {exc}") from None
    return s, a, subtask_labels(held)


def task_order_specs(eps: float = 1e-3, *, s: Any = None, a: Any = None) -> list[PS1]:
    """The kitchen's task order as PS1 specifications on ``T_x`` (latent = subtask index):
    after ``get_onion`` comes ``put_onion``; after ``get_soup`` comes ``serve``; after
    ``put_onion`` or ``serve`` (empty hands) never ``serve`` or ``put_onion``; after
    ``get_dish`` never ``put_onion`` or ``serve``. ``eps`` bounds each impossible transition
    (a Dirichlet mean cannot reach 0); ``s`` / ``a`` narrow the rows (default: all)."""
    kw = dict(eps=eps, s=s, a=a)
    return [
        PS1(GET_ONION, (GET_DISH, GET_SOUP, SERVE), **kw),
        PS1(PUT_ONION, (SERVE,), **kw),
        PS1(GET_DISH, (PUT_ONION, SERVE), **kw),
        PS1(GET_SOUP, (GET_ONION, PUT_ONION, GET_DISH), **kw),
        PS1(SERVE, (PUT_ONION,), **kw),
    ]


def estimate_T_s(data: Trajectories, n_states: int, n_actions: int = len(ACTIONS), *,
                 pseudocount: float = 0.01) -> np.ndarray:
    """``T_s[s, a, s2]`` from the transitions of ``data``: additive smoothing,
    ``(n(s, a, s2) + c) / (n(s, a) + c S)`` with ``c = pseudocount`` (> 0), so a row never
    visited is uniform and an unseen transition keeps a small probability."""
    c = float(pseudocount)
    if not (c > 0 and np.isfinite(c)):
        raise InvalidConfigError(f"pseudocount: expected a number > 0, got {pseudocount!r}")
    S, A = int(n_states), int(n_actions)
    data.check_against(S, A)
    nxt = np.ones(data.n_steps, dtype=bool)
    nxt[data.offsets[1:] - 1] = False
    t = np.flatnonzero(nxt)
    flat = np.ravel_multi_index((data.s[t], data.a[t], data.s[t + 1]), (S, A, S))
    counts = np.bincount(flat, minlength=S * A * S).reshape(S, A, S).astype(np.float64) + c
    return counts / counts.sum(axis=2, keepdims=True)


# ---------------------------------------------------------------------- the files
def find_data_dir(data_dir: str | os.PathLike | None = None) -> Path:
    """The folder holding the two pickles: ``data_dir`` if given, else the
    ``$ADACORL_OVERCOOKED_DATA`` folder, else ``overcooked_ai_py/data/human_data`` of the
    installed ``overcooked-ai`` package (found without importing it). Raises
    :class:`InvalidDataError` with :data:`INSTALL_HINT` when there is none."""
    if data_dir is None:
        data_dir = os.environ.get("ADACORL_OVERCOOKED_DATA") or None
    if data_dir is not None:
        if isinstance(data_dir, bool) or not isinstance(data_dir, (str, os.PathLike)):
            raise InvalidConfigError(f"data_dir: expected a folder path, got {data_dir!r}")
        p = Path(data_dir)
        if not p.is_dir():
            raise InvalidDataError(f"data_dir: {str(p)!r} is not a folder. {INSTALL_HINT}")
        return p
    import importlib.util

    spec = importlib.util.find_spec("overcooked_ai_py")  # a top-level package: not imported
    if spec is None or not spec.submodule_search_locations:
        raise InvalidDataError(f"data_dir: the 'overcooked-ai' package is not installed. "
                               f"{INSTALL_HINT}")
    return Path(list(spec.submodule_search_locations)[0]) / "data" / "human_data"


def _source(data_dir: Path, split: str) -> Path:
    p = data_dir / SPLITS[split]
    if not p.is_file():
        raise InvalidDataError(f"{p}: the {split} games are missing. {INSTALL_HINT}")
    return p


def _check_known(path: Path, trust: bool) -> None:
    """Refuse a pickle that is not one of :data:`KNOWN_SHA256` unless ``trust``."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    digest = h.hexdigest()
    if digest == KNOWN_SHA256.get(path.name) or trust:
        return
    raise InvalidDataError(
        f"{path}: not the known 2019 file (its SHA-256 is {digest[:16]}..., overcooked-ai "
        f"1.1.0's {KNOWN_SHA256.get(path.name, '?')[:16]}...); reading a pickle runs the code "
        "it holds, so adacorl reads only the known files. If you trust this file, pass "
        "--trust-data (trust_data=True from Python)")


def _read_frame(path: Path, trust: bool = False):
    _check_known(path, trust)
    try:
        import pandas as pd
    except ImportError:
        raise InvalidDataError(f"{path}: reading it needs pandas, which is not installed "
                               "(`pip install adacorl[data]`)") from None
    try:
        df = pd.read_pickle(path)
    except Exception as exc:  # a damaged pickle can raise nearly anything
        raise InvalidDataError(f"{path}: cannot be read as a pickled DataFrame "
                               f"({type(exc).__name__}: {short(exc)}). {INSTALL_HINT}") from None
    if not isinstance(df, pd.DataFrame):
        raise InvalidDataError(f"{path}: holds a {type(df).__name__}, not the DataFrame of "
                               f"games. {INSTALL_HINT}")
    missing = [c for c in _COLUMNS if c not in df.columns]
    if missing:
        raise InvalidDataError(f"{path}: lacks the column(s) {missing} of the Overcooked-AI "
                               f"human-human games. {INSTALL_HINT}")
    return df


def _literal(value: Any, what: str) -> Any:
    if not isinstance(value, str):
        return value
    try:
        return ast.literal_eval(value)
    except (ValueError, SyntaxError, MemoryError, RecursionError):
        raise InvalidDataError(f"{what}: cannot be read ({value[:60]!r})") from None


def _layout_name(raw: Any) -> str:
    name = DATA_LAYOUT_NAMES.get(str(raw), str(raw))
    return name


def _encode_frame(df, where: Path, held_object: bool, split: str) -> dict[str, "OvercookedLayout"]:
    """Every layout of one split's DataFrame, encoded."""
    out: dict[str, list] = {}
    grids: dict[str, tuple[str, ...]] = {}
    keys = ["layout_name", "workerid_num", "round_num"]
    for (raw_name, worker, rnd), game in df.groupby(keys, sort=True):
        name = _layout_name(raw_name)
        if name not in LAYOUTS:
            continue
        game = game.sort_values("cur_gameloop", kind="stable")
        ctx = f"{where}: layout {raw_name!r}, worker {worker}, round {rnd}"
        try:
            grid = tuple(_literal(game["layout"].iloc[0], "layout"))
            if not all(isinstance(r, str) for r in grid):
                raise InvalidDataError(f"layout: expected rows of text, got {list(grid)!r}")
            if name in grids and grids[name] != grid:
                raise InvalidDataError(f"layout: differs from the other games' {grids[name]}")
            grids[name] = grid
            states = [_literal(v, "state") for v in game["state"]]
            actions = [_literal(v, "joint_action") for v in game["joint_action"]]
            for player in (0, 1):
                s, a, x = encode_game(grid, states, actions, player, held_object=held_object)
                out.setdefault(name, []).append((s, a, x, (int(worker), int(rnd), player)))
        except InvalidDataError as exc:
            raise InvalidDataError(f"{ctx}: {exc}") from None
    return {name: _make_layout(name, split, grids[name], held_object, parts, str(where))
            for name, parts in out.items()}


def _make_layout(name: str, split: str, grid: tuple[str, ...], held_object: bool, parts: list,
                 source: str) -> "OvercookedLayout":
    traces = Trajectories.from_lists([p[0] for p in parts], [p[1] for p in parts],
                                     x=[p[2] for p in parts])
    return OvercookedLayout(name=name, split=split, traces=traces, grid=grid,
                            held_object=held_object, games=tuple(p[3] for p in parts),
                            source=source)


@dataclass(frozen=True)
class OvercookedLayout:
    """One layout's traces of one split.

    ``traces``: :class:`~adacorl.amm.data.Trajectories` (``s``, ``a``, ``x`` as in the
    module doc); ``games[i] = (worker, round, player)`` of trace ``i``; ``grid`` the kitchen;
    ``source`` the file read. ``n_states`` / ``n_actions`` / ``n_latent`` size an AMM;
    :meth:`T_s` estimates the state dynamics from these traces.
    """

    name: str
    split: str
    traces: Trajectories
    grid: tuple[str, ...]
    held_object: bool
    games: tuple[tuple[int, int, int], ...]
    source: str

    @property
    def encoder(self) -> StateEncoder:
        return StateEncoder(self.grid, self.held_object)

    @property
    def n_states(self) -> int:
        return self.encoder.n_states

    @property
    def n_actions(self) -> int:
        return len(ACTIONS)

    @property
    def n_latent(self) -> int:
        return len(SUBTASKS)

    def T_s(self, pseudocount: float = 0.01) -> np.ndarray:
        """:func:`estimate_T_s` on these traces."""
        return estimate_T_s(self.traces, self.n_states, self.n_actions, pseudocount=pseudocount)

    def specs(self, eps: float = 1e-3) -> list[PS1]:
        """:func:`task_order_specs`."""
        return task_order_specs(eps)

    def __repr__(self) -> str:
        return (f"OvercookedLayout({self.name!r}, split={self.split!r}, traces={len(self.traces)},"
                f" steps={self.traces.n_steps}, S={self.n_states}, "
                f"held_object={self.held_object})")

    # --------------------------------------------------------------- parquet cache
    def _table(self):
        import pyarrow as pa

        table = self.traces.to_table()
        games = np.array(self.games, dtype=np.int64).reshape(-1, 3)
        for k, col in enumerate(("worker", "round", "player")):
            table = table.append_column(col, pa.array(games[:, k]))
        meta = dict(table.schema.metadata or {})
        meta[b"adacorl.overcooked"] = json.dumps({
            "format": _FORMAT, "name": self.name, "split": self.split, "grid": list(self.grid),
            "held_object": self.held_object, "source": self.source}).encode()
        return table.replace_schema_metadata(meta)

    @classmethod
    def _from_table(cls, table, where: str) -> "OvercookedLayout":
        raw = (table.schema.metadata or {}).get(b"adacorl.overcooked")
        if raw is None:
            raise InvalidDataError(f"{where}: not an adacorl Overcooked cache file")
        try:
            meta = json.loads(raw.decode())
            traces = Trajectories.from_table(table, where)
            games = tuple(zip(*(table.column(c).to_pylist()
                                for c in ("worker", "round", "player"))))
            out = cls(name=str(meta["name"]), split=str(meta["split"]), traces=traces,
                      grid=tuple(meta["grid"]), held_object=bool(meta["held_object"]),
                      games=tuple(tuple(int(v) for v in g) for g in games),
                      source=str(meta["source"]))
        except (KeyError, TypeError, ValueError, UnicodeDecodeError) as exc:
            if isinstance(exc, InvalidDataError):
                raise
            raise InvalidDataError(f"{where}: damaged cache file ({short(exc)})") from None
        if meta.get("format") != _FORMAT or len(out.games) != len(out.traces):
            raise InvalidDataError(f"{where}: a cache file of another format")
        out.traces.check_against(out.n_states, out.n_actions, out.n_latent)
        return out


def _cache_dir(cache_dir: str | os.PathLike | None) -> Path:
    if cache_dir is not None:
        if isinstance(cache_dir, bool) or not isinstance(cache_dir, (str, os.PathLike)):
            raise InvalidConfigError(f"cache_dir: expected a folder path, got {cache_dir!r}")
        return Path(cache_dir)
    root = os.environ.get("ADACORL_CACHE_DIR")
    return (Path(root) if root else Path.home() / ".cache" / "adacorl") / "overcooked"


def _cache_path(cache: Path, source: Path, split: str, layout: str, held_object: bool) -> Path:
    st = source.stat()
    sig = hashlib.sha1(f"{_FORMAT}:{source.resolve()}:{st.st_size}:{st.st_mtime_ns}".encode())
    enc = "held" if held_object else "cell"
    return cache / f"{layout}-{split}-{enc}-{sig.hexdigest()[:12]}.parquet"


def _read_cache(path: Path) -> OvercookedLayout | None:
    if not path.is_file():
        return None
    from .._readers import read_parquet

    try:
        return OvercookedLayout._from_table(read_parquet(path), str(path))
    except AdacorlError as exc:
        warnings.warn(f"{exc}; reading the source again", RuntimeWarning, stacklevel=3)
        return None


def _check_layouts(layouts: Iterable[str] | str | None) -> tuple[str, ...]:
    if layouts is None:
        return LAYOUTS
    if isinstance(layouts, str):
        layouts = (layouts,)
    out = []
    for name in layouts:
        name = DATA_LAYOUT_NAMES.get(name, name)
        if name not in LAYOUTS:
            raise InvalidConfigError(f"layout: unknown layout {name!r}; choose from "
                                     f"{list(LAYOUTS)} (or the data's {sorted(DATA_LAYOUT_NAMES)})")
        out.append(name)
    if not out:
        raise InvalidConfigError("layout: no layout named")
    return tuple(dict.fromkeys(out))


def load_layouts(layouts: Iterable[str] | None = None, split: str = "train", *,
                 held_object: bool = False, data_dir: str | os.PathLike | None = None,
                 cache_dir: str | os.PathLike | None = None, use_cache: bool = True,
                 trust_data: bool = False) -> dict[str, OvercookedLayout]:
    """Several layouts of one ``split`` (``"train"`` or ``"test"``), by name (default: all
    five; the data's old names ``random0`` / ``random3`` are accepted too). See :func:`load`."""
    names = _check_layouts(layouts)
    if split not in SPLITS:
        raise InvalidConfigError(f"split: expected one of {sorted(SPLITS)}, got {split!r}")
    for name, flag in (("held_object", held_object), ("trust_data", trust_data)):
        if not isinstance(flag, (bool, np.bool_)):
            raise InvalidConfigError(f"{name}: expected True or False, got {flag!r}")
    source = _source(find_data_dir(data_dir), split)
    cache = _cache_dir(cache_dir)
    found: dict[str, OvercookedLayout] = {}
    if use_cache:
        for name in names:
            hit = _read_cache(_cache_path(cache, source, split, name, bool(held_object)))
            if hit is not None:
                found[name] = hit
    if len(found) < len(names):
        encoded = _encode_frame(_read_frame(source, trust_data), source, bool(held_object),
                                split)
        for name, lay in encoded.items():
            if use_cache:
                _write_cache(lay, _cache_path(cache, source, split, name, bool(held_object)))
            if name in names and name not in found:
                found[name] = lay
        absent = [n for n in names if n not in found]
        if absent:
            raise InvalidDataError(f"{source}: holds no games of the layout(s) {absent}")
    return {name: found[name] for name in names}


def _write_cache(lay: OvercookedLayout, path: Path) -> None:
    import pyarrow.parquet as pq

    table = lay._table()
    try:
        atomic_write(path, lambda tmp: pq.write_table(table, tmp), name="cache_dir")
    except (InvalidConfigError, OSError) as exc:  # an unwritable cache only costs time
        warnings.warn(f"cache_dir: could not cache {path.name} ({short(exc)})", RuntimeWarning,
                      stacklevel=3)


def load(layout: str, split: str = "train", *, held_object: bool = False,
         data_dir: str | os.PathLike | None = None, cache_dir: str | os.PathLike | None = None,
         use_cache: bool = True, trust_data: bool = False) -> OvercookedLayout:
    """One layout's human-human games of ``split`` (``"train"`` or ``"test"``).

    ``held_object`` adds the held object to ``s`` (module doc); ``data_dir`` names the folder
    of the two pickles (default: :func:`find_data_dir`); ``cache_dir`` the Parquet cache
    (module doc); ``use_cache=False`` neither reads nor writes it. Missing or unreadable files
    raise :class:`InvalidDataError` naming the file and saying how to get it. A pickle that
    is not one of the 2019 files (:data:`KNOWN_SHA256`) is refused before it is unpickled
    (unpickling runs its code) unless ``trust_data=True``.
    """
    return load_layouts((layout,), split, held_object=held_object, data_dir=data_dir,
                        cache_dir=cache_dir, use_cache=use_cache, trust_data=trust_data)[
        _check_layouts((layout,))[0]]
