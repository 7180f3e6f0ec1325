"""Episode records: per step the task state, both actions, the robot's belief over the
human's latent state, reward, safety stop and search statistics; saved as Parquet."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Sequence

import numpy as np

from .._io import atomic_write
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
            return pa.array(out.tolist(), type=kind)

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
        import json

        want = [f.name for f in fields(cls) if f.name not in ("total_reward",
                                                              "discounted_return", "done",
                                                              "meta")]
        missing = [c for c in ["t"] + want if c not in table.column_names]
        if missing:
            raise InvalidDataError(f"{where}: missing column {missing[0]!r}")
        raw = (table.schema.metadata or {}).get(b"adacorl.episode")
        if raw is None:
            raise InvalidDataError(f"{where}: no adacorl episode metadata")
        meta = json.loads(raw)
        d = {}
        for c in want:
            col = table.column(c).to_pylist()
            if c == "belief":
                d[c] = np.array(col, dtype=np.float64)
            elif c in ("human", "robot", "env", "latent"):
                d[c] = np.array(col, dtype=np.int64)
            else:
                vals = col[:-1]
                dtype = bool if c in ("safety_stop", "belief_reset", "reused_tree") else (
                    np.float64 if c in ("reward", "gap", "decision_s") else np.int64)
                d[c] = np.array(vals, dtype=dtype)
        return cls(**d, total_reward=float(meta.pop("total_reward")),
                   discounted_return=float(meta.pop("discounted_return")),
                   done=bool(meta.pop("done")), meta=meta)


def save_records(records: Sequence[EpisodeRecord], path: str | Path) -> Path:
    """Write episodes to one Parquet file (column ``episode`` numbers them), atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    import json

    if not records:
        raise InvalidDataError("records: nothing to save")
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
    """Read the episodes written by :func:`save_records`."""
    import json

    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    path = Path(path)
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowInvalid) as exc:
        raise InvalidDataError(f"{path.name}: not a readable Parquet file ({exc})") from None
    raw = (table.schema.metadata or {}).get(b"adacorl.episodes")
    if raw is None or "episode" not in table.column_names:
        raise InvalidDataError(f"{path.name}: not an adacorl episode file (no episode metadata)")
    metas = json.loads(raw)
    out = []
    for i, meta in enumerate(metas):
        part = table.filter(pc.equal(table.column("episode"), i)).drop(["episode"])
        part = part.replace_schema_metadata({b"adacorl.episode": json.dumps(meta).encode()})
        out.append(EpisodeRecord.from_table(part, f"{path.name} episode {i}"))
    return out
