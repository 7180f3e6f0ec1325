"""Episode records: per step the task state, both actions, the robot's belief over the
human's latent state, reward, safety stop and search statistics; saved as Parquet."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from .._io import atomic_write
from .._readers import json_metadata, list_column, read_parquet, require_columns, scalar_column
from ..errors import InvalidDataError

__all__ = ["EpisodeRecord", "save_records", "load_records"]


@dataclass(frozen=True, eq=False)
class EpisodeRecord:
    """One closed-loop episode of ``steps`` steps.

    Arrays of states (``human``, ``robot``, ``env``, ``latent``: the simulated human's
    latent state when acting) have ``steps + 1`` entries and ``belief`` has shape
    ``(steps + 1, K)`` (the robot's belief over ``x_H`` before each step); the others have
    ``steps``: ``human_action``, ``robot_action`` (planned), ``robot_executed`` (what the
    robot did: its no-op under the safety stop), ``reward``, ``safety_stop``, ``said`` (the
    intent the human named after the step, -1 for nothing),
    ``belief_reset`` (the observation was impossible under the robot's model), and per
    decision ``trials``, ``gap``, ``decision_s``, ``reused_tree``.
    """

    human: np.ndarray
    robot: np.ndarray
    env: np.ndarray
    latent: np.ndarray
    belief: np.ndarray
    human_action: np.ndarray
    robot_action: np.ndarray
    robot_executed: np.ndarray
    reward: np.ndarray
    safety_stop: np.ndarray
    said: np.ndarray
    belief_reset: np.ndarray
    trials: np.ndarray
    gap: np.ndarray
    decision_s: np.ndarray
    reused_tree: np.ndarray
    total_reward: float
    discounted_return: float
    done: bool
    meta: dict = field(default_factory=dict)
    columns: dict = field(default_factory=dict)

    def __post_init__(self):
        n = self.steps
        for name, col in self.columns.items():
            if name in _RESERVED:
                raise InvalidDataError(f"columns: {name!r} is one of the record's own columns")
            if np.asarray(col).shape[:1] != (n,):
                raise InvalidDataError(f"columns[{name!r}]: expected {n} values (one a step), "
                                       f"got shape {np.asarray(col).shape}")

    @classmethod
    def from_loop(cls, d: dict, meta: dict | None = None) -> "EpisodeRecord":
        """The record of a loop (``_core.Loop.record()``)."""
        K = int(d["num_latent"])
        n = int(d["state"].shape[0])
        names = ("human", "robot", "env", "latent", "human_action", "robot_action",
                 "robot_executed", "reward", "safety_stop", "said", "belief_reset", "trials",
                 "gap", "decision_s", "reused_tree")
        rec = {k: d[k] for k in names}
        rec["belief"] = d["belief"].reshape(n, K)
        return cls(**rec, total_reward=float(d["total_reward"]),
                   discounted_return=float(d["discounted_return"]), done=bool(d["done"]),
                   meta=dict(meta or {}))

    def with_columns(self, **columns) -> "EpisodeRecord":
        """The same record with more per-step columns."""
        from dataclasses import replace

        return replace(self, columns={**self.columns, **columns})

    @property
    def steps(self) -> int:
        return int(self.reward.shape[0])

    @property
    def safety_stops(self) -> int:
        """Steps the safety stop held the robot."""
        return int(self.safety_stop.sum())

    def to_table(self):
        """One row per state (``steps + 1``); step columns are empty on the last row."""
        import pyarrow as pa

        n = self.steps + 1

        def pad(a, kind):
            out = np.empty(n, dtype=object)
            out[:-1] = a.tolist()
            out[-1] = None
            return pa.array(out.tolist(), type=kind) if kind is not None else \
                pa.array(out.tolist())

        cols = {
            "t": pa.array(np.arange(n), type=pa.int32()),
            "human": pa.array(self.human, type=pa.int32()),
            "robot": pa.array(self.robot, type=pa.int32()),
            "env": pa.array(self.env, type=pa.int32()),
            "latent": pa.array(self.latent, type=pa.int32()),
            "belief": pa.array(self.belief.tolist(), type=pa.list_(pa.float64())),
        }
        for name, kind in (("human_action", pa.int32()), ("robot_action", pa.int32()),
                           ("robot_executed", pa.int32()), ("reward", pa.float64()),
                           ("safety_stop", pa.bool_()), ("said", pa.int32()),
                           ("belief_reset", pa.bool_()),
                           ("trials", pa.int64()), ("gap", pa.float64()),
                           ("decision_s", pa.float64()), ("reused_tree", pa.bool_())):
            cols[name] = pad(getattr(self, name), kind)
        for name, col in self.columns.items():
            cols[name] = pad(np.asarray(col), None)
        clash = sorted(set(self.meta) & {"total_reward", "discounted_return", "done"})
        if clash:  # it would overwrite the episode's own value in the file
            raise InvalidDataError(f"meta: key {clash[0]!r} is reserved for the episode's own "
                                   "value; rename it")
        meta = {"total_reward": self.total_reward, "discounted_return": self.discounted_return,
                "done": self.done, **self.meta}
        import json

        return pa.table(cols, metadata={b"adacorl.episode": json.dumps(meta).encode()})

    @classmethod
    def from_table(cls, table, where: str = "table") -> "EpisodeRecord":
        """Read a table written by :meth:`to_table`; a missing column, a wrong dtype, a null
        where a value is needed or bad metadata raises :class:`InvalidDataError` naming
        ``where`` and the column."""
        require_columns(table, ["t"] + list(_STATE_COLUMNS) + ["belief"] + list(_STEP_COLUMNS),
                        where)
        if table.num_rows == 0:
            raise InvalidDataError(f"{where}: holds no steps (0 rows)")
        meta = json_metadata(table, b"adacorl.episode", where)
        if meta is None:
            raise InvalidDataError(f"{where}: no adacorl episode metadata")
        meta = _episode_meta(meta, where)
        d: dict = {c: scalar_column(table, c, where, "int") for c in _STATE_COLUMNS}
        d["belief"] = _belief(table, where)
        for c, kind in _STEP_COLUMNS.items():
            d[c] = scalar_column(table, c, where, kind, nulls="last")
        extra = [c for c in table.column_names if c not in _RESERVED and c != "episode"]
        d["columns"] = {c: np.asarray(table.column(c).to_pylist()[:-1]) for c in extra}
        return cls(**d, total_reward=meta.pop("total_reward"),
                   discounted_return=meta.pop("discounted_return"),
                   done=meta.pop("done"), meta=meta)


_STATE_COLUMNS = ("human", "robot", "env", "latent")
_RESERVED = {"t", "belief", "human", "robot", "env", "latent", "human_action", "robot_action",
             "robot_executed", "reward", "safety_stop", "said", "belief_reset", "trials", "gap",
             "decision_s", "reused_tree"}
_STEP_COLUMNS = {"human_action": "int", "robot_action": "int", "robot_executed": "int",
                 "reward": "float", "safety_stop": "bool", "said": "int",
                 "belief_reset": "bool", "trials": "int", "gap": "float",
                 "decision_s": "float", "reused_tree": "bool"}


def _episode_meta(meta, where: str) -> dict:
    """The episode's metadata dict with its own values checked (numbers, a bool)."""
    if not isinstance(meta, dict):
        raise InvalidDataError(f"{where}: the episode metadata is {type(meta).__name__}, "
                               "expected an object")
    out = dict(meta)
    for key in ("total_reward", "discounted_return", "done"):
        if key not in out:
            raise InvalidDataError(f"{where}: the episode metadata lacks {key!r}")
        v = out[key]
        ok = isinstance(v, bool) if key == "done" else (
            isinstance(v, (int, float)) and not isinstance(v, bool))
        if not ok:
            raise InvalidDataError(f"{where}: the episode metadata {key!r} is {v!r}, expected "
                                   + ("true or false" if key == "done" else "a number"))
        out[key] = bool(v) if key == "done" else float(v)
    return out


def _belief(table, where: str) -> np.ndarray:
    """The ``belief`` list column as a ``(rows, K)`` float array (every row the same K)."""
    values, lengths, null = list_column(table, "belief", where)
    if np.any(null):
        raise InvalidDataError(f"{where}: column 'belief', row {int(np.argmax(null))}: is null")
    if np.any(lengths != lengths[0]):
        r = int(np.argmax(lengths != lengths[0])) if np.any(lengths != lengths[0]) else 0
        raise InvalidDataError(f"{where}: column 'belief', row {r}: {int(lengths[r])} entries "
                               f"where row 0 has {int(lengths[0])} (need one per intent)")
    if lengths[0] == 0:  # a robot without a belief (a bare task)
        return np.zeros((len(lengths), 0))
    if values.dtype.kind not in "fiu":
        raise InvalidDataError(f"{where}: column 'belief' holds {values.dtype} values, "
                               "expected probabilities")
    return values.astype(np.float64).reshape(len(lengths), int(lengths[0]))


def save_records(records: Sequence[EpisodeRecord], path: str | Path) -> Path:
    """Write episodes to one Parquet file (column ``episode`` numbers them), atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    import json

    if isinstance(records, EpisodeRecord):
        records = [records]
    if not records:
        raise InvalidDataError("records: nothing to save")
    for i, r in enumerate(records):
        if not isinstance(r, EpisodeRecord):
            raise InvalidDataError(f"records[{i}]: expected an EpisodeRecord, got "
                                   f"{type(r).__name__}")
    tables = []
    metas = []
    for i, r in enumerate(records):
        t = r.to_table()
        metas.append(json.loads(t.schema.metadata[b"adacorl.episode"]))
        tables.append(t.replace_schema_metadata(None).append_column(
            "episode", pa.array(np.full(t.num_rows, i), type=pa.int32())))
    table = pa.concat_tables(tables).replace_schema_metadata(
        {b"adacorl.episodes": json.dumps(metas).encode()})

    def _w(tmp: str) -> None:
        pq.write_table(table, tmp)

    return atomic_write(path, _w)


def load_records(path: str | Path) -> list[EpisodeRecord]:
    """Read the episodes written by :func:`save_records`; a missing, truncated or foreign
    file, a missing column, a wrong dtype, a null or bad metadata raises
    :class:`InvalidDataError` naming the file (and the episode and column)."""
    import json

    import pyarrow.compute as pc

    table = read_parquet(path)
    where = str(path)
    metas = json_metadata(table, b"adacorl.episodes", where)
    if metas is None or "episode" not in table.column_names:
        raise InvalidDataError(f"{where}: not an adacorl episode file (no episode metadata)")
    if not isinstance(metas, list) or not metas:
        raise InvalidDataError(f"{where}: the episode metadata is {_brief(metas)}, expected a "
                               "list with one object per episode")
    episode = scalar_column(table, "episode", where, "int", minimum=0,
                            maximum=len(metas) - 1)
    counts = np.bincount(episode, minlength=len(metas))
    if np.any(counts == 0):
        raise InvalidDataError(f"{where}: column 'episode' has no rows for episode "
                               f"{int(np.argmin(counts))} of the {len(metas)} in its metadata")
    out = []
    for i, meta in enumerate(metas):
        part = table.filter(pc.equal(table.column("episode"), i)).drop(["episode"])
        part = part.replace_schema_metadata({b"adacorl.episode": json.dumps(meta).encode()})
        out.append(EpisodeRecord.from_table(part, f"{where} episode {i}"))
    return out


def _brief(v) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."
