"""The 2019 games as kitchen states for behaviour cloning: every recorded step of a layout
and split as our flat state (:class:`~adacorl.overcooked.kitchen.Kitchen`) with the joint
action taken, cached as ``.npz`` beside the dataset's Parquet cache."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from .._io import atomic_write
from ..errors import InvalidDataError
from .kitchen import Kitchen, check_layout

__all__ = ["GameRows", "game_rows", "read_frame"]

_FORMAT = 1


class GameRows:
    """``states (N, L)``, ``actions (N, 2)``, ``game (N,)`` (the game each row is from)."""

    def __init__(self, layout: str, split: str, states, actions, game):
        self.layout, self.split = layout, split
        self.states, self.actions, self.game = states, actions, game

    def examples(self, kitchen: Kitchen):
        """Both chefs' ``(features (2N, F), actions (2N,))``: each game seen from each seat."""
        X = np.concatenate([kitchen.features(self.states, p) for p in (0, 1)])
        y = np.concatenate([self.actions[:, 0], self.actions[:, 1]])
        return X, y


def read_frame(split: str, data_dir=None):
    from ..datasets.overcooked import SPLITS, _read_frame, _source, find_data_dir

    if split not in SPLITS:
        raise InvalidDataError(f"split: expected one of {sorted(SPLITS)}, got {split!r}")
    src = _source(find_data_dir(data_dir), split)
    return src, _read_frame(src)


def game_rows(layout: str, split: str, *, data_dir=None, cache_dir=None) -> GameRows:
    """Every recorded step of ``layout`` in ``split`` (the first call parses the pickle)."""
    from ..datasets.overcooked import SPLITS, _cache_dir, _source, find_data_dir
    from .reference import data_transitions

    layout = check_layout(layout)
    if split not in SPLITS:
        raise InvalidDataError(f"split: expected one of {sorted(SPLITS)}, got {split!r}")
    src = _source(find_data_dir(data_dir), split)
    st = src.stat()
    sig = hashlib.sha1(f"{_FORMAT}:{src.resolve()}:{st.st_size}:{st.st_mtime_ns}".encode())
    path = _cache_dir(cache_dir) / f"{layout}-{split}-rows-{sig.hexdigest()[:12]}.npz"
    if path.is_file():
        try:
            z = np.load(path, allow_pickle=False)
            return GameRows(layout, split, z["states"], z["actions"], z["game"])
        except (OSError, KeyError, ValueError):
            pass
    _, frame = read_frame(split, data_dir)
    kitchen = Kitchen(layout)
    from ..datasets.overcooked import _layout_name

    rows = frame[[_layout_name(n) == layout for n in frame["layout_name"]]]
    states, actions, game = [], [], []
    for g, (_, part) in enumerate(rows.groupby(["workerid_num", "round_num"], sort=True)):
        _, sts, acts = data_transitions(part, layout)
        states.extend(kitchen.from_data(s) for s in sts)
        actions.append(acts)
        game.extend([g] * len(sts))
    out = GameRows(layout, split, np.array(states, dtype=np.int64), np.concatenate(actions),
                   np.array(game, dtype=np.int64))

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            np.savez(f, states=out.states, actions=out.actions, game=out.game)

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, write, name="cache_dir")
    except OSError:
        pass
    return out
