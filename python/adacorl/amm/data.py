"""Trajectories: a ragged set of AMM execution traces stored flat with offsets.

Trace ``i`` occupies steps ``offsets[i]:offsets[i+1]`` of the flat arrays. A trace of
``N + 1`` steps holds ``s[0..N]`` and ``a[0..N]`` (thesis Sec. 4.2), optional latent labels
``x`` (-1 = unknown) and optional change-points ``c[0..N-1]`` (-1 = unknown, 1 = x stays,
0 = x changes; Eq. 4.30), trusted with probability ``p_c``.

Flat storage: ``c`` is stored aligned with the steps, ``c[t]`` describing the transition
``t -> t+1``; the last step of every trace carries -1. This keeps one ``offsets`` array for
everything the Rust kernels read.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np

from .._io import atomic_write, atomic_write_text
from .._readers import (existing_file, int_values, list_column, read_csv, read_parquet,
                        require_columns, scalar_column, short)
from .._validate import changepoint_confidence, index_array
from ..errors import AdacorlError, InvalidConfigError, InvalidDataError

__all__ = ["Trace", "Trajectories", "read_traces"]

_P_C_KEY = b"adacorl.p_c"


@dataclass(frozen=True)
class Trace:
    """One trace: ``s``, ``a`` and ``x`` have length N+1, ``c`` has length N (or None)."""

    s: np.ndarray
    a: np.ndarray
    x: np.ndarray | None
    c: np.ndarray | None


def _indices(name: str, value) -> np.ndarray:
    """``value`` as a 1-D int64 array, refusing what is not an integer (0.5, True, "1",
    numbers beyond int64) instead of truncating it; the range is checked by the caller."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InvalidDataError(f"{name}: cannot be read as a sequence of indices "
                               f"({short(exc)})") from None
    if arr.ndim != 1:
        raise InvalidDataError(f"{name}: expected a 1-D sequence of indices, got shape "
                               f"{arr.shape}")
    return int_values(name, arr, minimum=np.iinfo(np.int64).min)


def _per_trace(name: str, value) -> list:
    """``value`` (one sequence per trace) as a list; a string or a scalar is refused."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or not hasattr(
            value, "__iter__"):
        raise InvalidDataError(f"{name}: expected one sequence per trace, got {value!r:.80}")
    return list(value)


def _check_p_c(p_c: float | None) -> float | None:
    return None if p_c is None else changepoint_confidence("p_c", p_c)


class Trajectories:
    """A ragged set of traces, stored flat with ``offsets`` (length ``n_traces + 1``).

    Build with :meth:`from_lists`; read/write with :meth:`to_parquet` / :meth:`read_parquet`.
    Attributes are read-only numpy int64 arrays: ``s``, ``a`` (shape ``(T,)``), ``x`` and
    ``c`` (shape ``(T,)`` or ``None``), ``offsets`` (shape ``(I + 1,)``); ``p_c`` a float or None.
    """

    __slots__ = ("s", "a", "x", "c", "offsets", "p_c")

    def __init__(self, s: np.ndarray, a: np.ndarray, offsets: np.ndarray,
                 x: np.ndarray | None = None, c: np.ndarray | None = None,
                 p_c: float | None = None) -> None:
        offsets = np.asarray(offsets)
        if offsets.ndim != 1 or offsets.size < 2:
            raise InvalidDataError("data: an empty dataset (no traces) cannot be used")
        offsets = _indices("offsets", offsets)
        if offsets[0] != 0 or np.any(np.diff(offsets) < 0):
            raise InvalidDataError(f"offsets: must start at 0 and be non-decreasing, got {offsets}")
        lengths = np.diff(offsets)
        if np.any(lengths == 0):
            raise InvalidDataError(
                f"s[{int(np.argmin(lengths))}]: trace {int(np.argmin(lengths))} has zero length"
            )
        total = int(offsets[-1])
        s = index_array("s", _indices("s", s), np.iinfo(np.int64).max)
        a = index_array("a", _indices("a", a), np.iinfo(np.int64).max)
        if s.size != total or a.size != total:
            raise InvalidDataError(
                f"s/a: flat lengths {s.size}/{a.size} do not match offsets total {total}"
            )
        if x is not None:
            x = index_array("x", _indices("x", x), np.iinfo(np.int64).max, allow_missing=True)
            if x.size != total:
                raise InvalidDataError(f"x: flat length {x.size} does not match {total} steps")
        if c is not None:
            c = index_array("c", _indices("c", c), 2, allow_missing=True)
            if c.size != total:
                raise InvalidDataError(f"c: flat length {c.size} does not match {total} steps")
            if np.any(c[offsets[1:] - 1] != -1):
                raise InvalidDataError("c: the last step of every trace must carry -1")
        p_c = _check_p_c(p_c)
        if c is not None and np.any(c >= 0) and p_c is None:
            raise InvalidConfigError("p_c: change-points are given, so their confidence p_c is needed")
        for arr in (s, a, x, c, offsets):
            if arr is not None:
                arr.setflags(write=False)
        object.__setattr__(self, "s", s)
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "c", c)
        object.__setattr__(self, "offsets", offsets)
        object.__setattr__(self, "p_c", p_c)

    def __setattr__(self, name, value):  # noqa: ANN001
        raise AttributeError("Trajectories is immutable; use with_labels/with_changepoints")

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_lists(cls, s: Sequence[Sequence[int]], a: Sequence[Sequence[int]],
                   x: Sequence[Sequence[int] | None] | None = None,
                   c: Sequence[Sequence[int] | None] | None = None,
                   p_c: float | None = None) -> "Trajectories":
        """Build from per-trace sequences. ``x[i]`` has the trace's length (or is None for an
        unlabelled trace); ``c[i]`` has length ``len(s[i]) - 1`` (or is None)."""
        s, a = _per_trace("s", s), _per_trace("a", a)
        if len(s) == 0:
            raise InvalidDataError("data: an empty dataset (no traces) cannot be used")
        if len(a) != len(s):
            raise InvalidDataError(f"a: {len(a)} traces given but s has {len(s)}")
        s = [_indices(f"s[{i}]", si) for i, si in enumerate(s)]
        a = [_indices(f"a[{i}]", ai) for i, ai in enumerate(a)]
        lengths = np.array([len(si) for si in s], dtype=np.int64)
        for i, (si, ai) in enumerate(zip(s, a)):
            if len(si) == 0:
                raise InvalidDataError(f"s[{i}]: trace {i} has zero length")
            if len(ai) != len(si):
                raise InvalidDataError(f"a[{i}]: length {len(ai)} differs from len(s[{i}]) = {len(si)}")
        offsets = np.concatenate([[0], np.cumsum(lengths)])
        flat_s = np.concatenate(s)
        flat_a = np.concatenate(a)
        flat_x = None
        if x is not None:
            x = _per_trace("x", x)
            if len(x) != len(s):
                raise InvalidDataError(f"x: labels for {len(x)} traces given but there are {len(s)}")
            parts = []
            for i, xi in enumerate(x):
                if xi is None:
                    parts.append(np.full(lengths[i], -1, dtype=np.int64))
                    continue
                xi = _indices(f"x[{i}]", xi)
                if xi.shape != (lengths[i],):
                    raise InvalidDataError(
                        f"x[{i}]: labels have length {xi.size} but trace {i} has {lengths[i]} steps"
                    )
                parts.append(xi)
            flat_x = np.concatenate(parts)
        flat_c = None
        if c is not None:
            c = _per_trace("c", c)
            if len(c) != len(s):
                raise InvalidDataError(
                    f"c: change-points for {len(c)} traces given but there are {len(s)}"
                )
            parts = []
            for i, ci in enumerate(c):
                if ci is None:
                    parts.append(np.full(lengths[i], -1, dtype=np.int64))
                    continue
                ci = _indices(f"c[{i}]", ci)
                if ci.shape != (lengths[i] - 1,):
                    raise InvalidDataError(
                        f"c[{i}]: change-points have length {ci.size} but trace {i} has "
                        f"{lengths[i] - 1} transitions"
                    )
                parts.append(np.concatenate([ci, [-1]]))
            flat_c = np.concatenate(parts)
        return cls(flat_s, flat_a, offsets, flat_x, flat_c, p_c)

    # ------------------------------------------------------------------ views
    @property
    def n_traces(self) -> int:
        return int(self.offsets.size - 1)

    @property
    def lengths(self) -> np.ndarray:
        """Steps per trace (N_i + 1), shape ``(I,)``."""
        return np.diff(self.offsets)

    @property
    def n_steps(self) -> int:
        return int(self.offsets[-1])

    def __len__(self) -> int:
        return self.n_traces

    def __getitem__(self, i: int) -> Trace:
        if not -self.n_traces <= i < self.n_traces:
            raise IndexError(f"trace index {i} out of range for {self.n_traces} traces")
        i %= self.n_traces
        lo, hi = int(self.offsets[i]), int(self.offsets[i + 1])
        return Trace(
            s=self.s[lo:hi], a=self.a[lo:hi],
            x=None if self.x is None else self.x[lo:hi],
            c=None if self.c is None else self.c[lo:hi - 1],
        )

    def __iter__(self) -> Iterator[Trace]:
        for i in range(self.n_traces):
            yield self[i]

    def __repr__(self) -> str:
        n_lab = 0 if self.x is None else int(np.sum(self.x >= 0))
        n_cp = 0 if self.c is None else int(np.sum(self.c >= 0))
        return (f"Trajectories(n_traces={self.n_traces}, n_steps={self.n_steps}, "
                f"labels={n_lab}, change_points={n_cp}, p_c={self.p_c})")

    @property
    def trace_index(self) -> np.ndarray:
        """Trace number of every flat step, shape ``(T,)``."""
        return np.repeat(np.arange(self.n_traces), self.lengths)

    @property
    def n_labels(self) -> int:
        return 0 if self.x is None else int(np.sum(self.x >= 0))

    @property
    def n_changepoints(self) -> int:
        return 0 if self.c is None else int(np.sum(self.c >= 0))

    def labelled_traces(self) -> np.ndarray:
        """Indices of traces with at least one label."""
        if self.x is None:
            return np.zeros(0, dtype=np.int64)
        has = np.add.reduceat((self.x >= 0).astype(np.int64), self.offsets[:-1]) > 0
        return np.flatnonzero(has)

    def split(self, x: np.ndarray) -> list[np.ndarray]:
        """Split a flat per-step array (first axis ``T``) into per-trace pieces."""
        x = np.asarray(x)
        if x.shape[0] != self.n_steps:
            raise InvalidDataError(f"x: first axis {x.shape[0]} does not match {self.n_steps} steps")
        return np.split(x, self.offsets[1:-1])

    # ------------------------------------------------------------------ derived sets
    def subset(self, indices: Sequence[int] | np.ndarray) -> "Trajectories":
        """The traces at ``indices`` (in that order)."""
        idx = _indices("indices", np.ravel(indices))
        if idx.size == 0:
            raise InvalidDataError("indices: an empty subset is an empty dataset")
        if np.any((idx < -self.n_traces) | (idx >= self.n_traces)):
            bad = idx[(idx < -self.n_traces) | (idx >= self.n_traces)][0]
            raise InvalidDataError(f"indices: trace {int(bad)} does not exist ({self.n_traces} traces)")
        idx %= self.n_traces
        steps = np.concatenate([np.arange(self.offsets[i], self.offsets[i + 1]) for i in idx])
        offsets = np.concatenate([[0], np.cumsum(self.lengths[idx])])
        take = lambda v: None if v is None else v[steps]  # noqa: E731
        return Trajectories(self.s[steps], self.a[steps], offsets, take(self.x), take(self.c),
                            self.p_c)

    def train_test_split(self, test_size: float | int = 0.5, random_state=None
                         ) -> tuple["Trajectories", "Trajectories"]:
        """Shuffle traces with ``random_state`` and split them; ``test_size`` is a fraction
        in (0, 1) or a count in [1, n_traces - 1]."""
        n = self.n_traces
        if isinstance(test_size, float) and 0 < test_size < 1:
            n_test = int(round(test_size * n))
        elif isinstance(test_size, (int, np.integer)) and not isinstance(test_size, bool):
            n_test = int(test_size)
        else:
            raise InvalidConfigError(f"test_size: expected a fraction in (0, 1) or a count, got {test_size!r}")
        if not 1 <= n_test <= n - 1:
            raise InvalidConfigError(
                f"test_size: leaves {n - n_test} training and {n_test} test traces of {n}; both need >= 1"
            )
        perm = np.random.default_rng(random_state).permutation(n)
        return self.subset(np.sort(perm[n_test:])), self.subset(np.sort(perm[:n_test]))

    def with_labels(self, x: np.ndarray | Sequence | None) -> "Trajectories":
        """A copy whose labels are ``x`` (flat, shape ``(T,)``, -1 unknown; or per-trace list)."""
        if x is not None and not isinstance(x, np.ndarray):
            x = np.concatenate([
                np.full(n, -1, dtype=np.int64) if xi is None else _indices(f"x[{i}]", xi)
                for i, (xi, n) in enumerate(zip(x, self.lengths))
            ]) if len(x) == self.n_traces else np.asarray(x)
        return Trajectories(self.s, self.a, self.offsets, x, self.c, self.p_c)

    def keep_labels(self, traces: Sequence[int] | np.ndarray) -> "Trajectories":
        """A copy that keeps labels only on the given traces (others become -1)."""
        if self.x is None:
            raise InvalidDataError("x: these trajectories carry no labels to keep")
        mask = np.zeros(self.n_traces, dtype=bool)
        idx = _indices("traces", np.ravel(traces))
        if np.any((idx < 0) | (idx >= self.n_traces)):
            raise InvalidDataError(f"traces: {idx} names traces outside [0, {self.n_traces})")
        mask[idx] = True
        x = np.where(np.repeat(mask, self.lengths), self.x, -1)
        return self.with_labels(x)

    def without_labels(self) -> "Trajectories":
        return Trajectories(self.s, self.a, self.offsets, None, self.c, self.p_c)

    def with_changepoints(self, c: np.ndarray | None, p_c: float | None) -> "Trajectories":
        """A copy with change-points ``c`` (flat, aligned with steps, see module doc)."""
        return Trajectories(self.s, self.a, self.offsets, self.x, c, p_c)

    def changepoints_from_labels(self, traces: Sequence[int] | np.ndarray, p_c: float,
                                 random_state=None) -> "Trajectories":
        """Change-points derived from this set's true labels on ``traces``, each flipped with
        probability ``1 - p_c`` (the noise model of Eq. 4.30), labels kept as they are."""
        if self.x is None or np.any(self.x < 0):
            raise InvalidDataError("x: change-points from labels need fully labelled trajectories")
        p = _check_p_c(p_c)
        rng = np.random.default_rng(random_state)
        c = np.full(self.n_steps, -1, dtype=np.int64)
        for i in _indices("traces", np.ravel(traces)):
            if not 0 <= i < self.n_traces:
                raise InvalidDataError(f"traces: trace {int(i)} does not exist ({self.n_traces} traces)")
            lo, hi = int(self.offsets[i]), int(self.offsets[i + 1])
            stay = (self.x[lo + 1:hi] == self.x[lo:hi - 1]).astype(np.int64)
            flip = rng.random(stay.size) >= p
            c[lo:hi - 1] = np.where(flip, 1 - stay, stay)
        return Trajectories(self.s, self.a, self.offsets, self.x, c, p)

    @staticmethod
    def concatenate(parts: Sequence["Trajectories"]) -> "Trajectories":
        if not parts:
            raise InvalidDataError("parts: an empty list of trajectories")
        lens = np.concatenate([p.lengths for p in parts])
        offsets = np.concatenate([[0], np.cumsum(lens)])
        has_x = any(p.x is not None for p in parts)
        has_c = any(p.c is not None for p in parts)
        fill = lambda p, v: np.full(p.n_steps, -1, np.int64) if v is None else v  # noqa: E731
        p_cs = {p.p_c for p in parts if p.p_c is not None}
        if len(p_cs) > 1:
            raise InvalidDataError(f"p_c: parts disagree on the change-point confidence {sorted(p_cs)}")
        return Trajectories(
            np.concatenate([p.s for p in parts]), np.concatenate([p.a for p in parts]), offsets,
            np.concatenate([fill(p, p.x) for p in parts]) if has_x else None,
            np.concatenate([fill(p, p.c) for p in parts]) if has_c else None,
            p_cs.pop() if p_cs else None,
        )

    def check_against(self, n_states: int, n_actions: int, n_latent: int | None = None) -> None:
        """Raise :class:`InvalidDataError` if an index exceeds the model's sizes."""
        index_array("s", self.s, n_states)
        index_array("a", self.a, n_actions)
        if self.x is not None and n_latent is not None:
            index_array("x", self.x, n_latent, allow_missing=True)

    # ------------------------------------------------------------------ parquet
    def to_table(self):
        """A pyarrow Table with one row per trace (list columns s, a, x, c)."""
        import pyarrow as pa

        def ints(v: np.ndarray):  # int32 as before; int64 where an index needs it
            small = v.size == 0 or (v.min() >= -(2**31) and v.max() < 2**31)
            return pa.list_(pa.int32() if small else pa.int64())

        cols = {
            "s": pa.array(self.split(self.s), type=ints(self.s)),
            "a": pa.array(self.split(self.a), type=ints(self.a)),
        }
        if self.x is not None:
            cols["x"] = pa.array(self.split(self.x), type=ints(self.x))
        if self.c is not None:
            cols["c"] = pa.array([p[:-1] for p in self.split(self.c)], type=pa.list_(pa.int8()))
        meta = {b"adacorl.p_c": b"" if self.p_c is None else repr(self.p_c).encode()}
        return pa.table(cols).replace_schema_metadata(meta)

    @classmethod
    def from_table(cls, table, where: str = "table", first_row: int = 0) -> "Trajectories":
        """Read a table written by :meth:`to_table` (list columns ``s``, ``a`` and optional
        ``x``, ``c``; ``p_c`` in the schema metadata). A missing column, a non-list or
        non-integer column (0.5 is never read as 0, True never as 1), a null where it is not
        allowed or bad metadata raises :class:`InvalidDataError` naming ``where`` (the file)
        and the column (rows counted from ``first_row``, for a batch streamed from a file). A
        null ``x`` or ``c`` row is an unlabelled trace."""
        require_columns(table, ("s", "a"), where)
        if table.num_rows == 0:
            raise InvalidDataError(f"{where}: holds no traces (0 rows)")
        p_c = _p_c_from_metadata(table.schema.metadata, where)
        s, lengths, null_s = list_column(table, "s", where, first_row)
        a, len_a, null_a = list_column(table, "a", where, first_row)
        for col, null in (("s", null_s), ("a", null_a)):
            if np.any(null):
                raise InvalidDataError(f"{where}: column {col!r}, row {first_row + int(np.argmax(null))}: "
                                       "is null (every trace needs its states and actions)")
        if np.any(lengths == 0):
            raise InvalidDataError(f"{where}: column 's', row {first_row + int(np.argmin(lengths))}: the "
                                   "trace has zero length")
        if np.any(len_a != lengths):
            r = int(np.argmax(len_a != lengths))
            raise InvalidDataError(f"{where}: column 'a', row {first_row + r}: {int(len_a[r])} actions "
                                   f"but {int(lengths[r])} states")
        offsets = np.concatenate([[0], np.cumsum(lengths)])
        row_of = _row_of(offsets, first_row)
        s = int_values(f"{where}: column 's'", s, minimum=0, row_of=row_of)
        a = int_values(f"{where}: column 'a'", a, minimum=0, row_of=row_of)
        total = int(offsets[-1])
        x = c = None
        if "x" in table.column_names:
            vals, len_x, null_x = list_column(table, "x", where, first_row)
            bad = ~null_x & (len_x != lengths)
            if np.any(bad):
                r = int(np.argmax(bad))
                raise InvalidDataError(f"{where}: column 'x', row {first_row + r}: {int(len_x[r])} labels "
                                       f"but {int(lengths[r])} steps")
            keep = np.repeat(~null_x, lengths)
            x = np.full(total, -1, dtype=np.int64)
            x[keep] = int_values(f"{where}: column 'x'", vals, minimum=-1,
                                 row_of=_row_of(np.concatenate([[0], np.cumsum(len_x)]), first_row))
        if "c" in table.column_names:
            vals, len_c, null_c = list_column(table, "c", where, first_row)
            bad = ~null_c & (len_c != lengths - 1)
            if np.any(bad):
                r = int(np.argmax(bad))
                raise InvalidDataError(f"{where}: column 'c', row {first_row + r}: {int(len_c[r])} "
                                       f"change-points but {int(lengths[r]) - 1} transitions")
            last = np.zeros(total, dtype=bool)
            last[offsets[1:] - 1] = True
            keep = np.repeat(~null_c, lengths) & ~last
            c = np.full(total, -1, dtype=np.int64)
            c[keep] = int_values(f"{where}: column 'c'", vals, minimum=-1, maximum=1,
                                 row_of=_row_of(np.concatenate([[0], np.cumsum(len_c)]), first_row))
            if p_c is None and np.any(c >= 0):
                raise InvalidDataError(f"{where}: column 'c' holds change-points but the "
                                       "metadata 'adacorl.p_c' (their confidence) is missing")
        return cls._checked(where, s, a, offsets, x, c, p_c)

    @classmethod
    def _checked(cls, where: str, *args) -> "Trajectories":
        """The constructor, its errors prefixed with ``where`` (the file they come from)."""
        try:
            return cls(*args)
        except AdacorlError as exc:
            raise type(exc)(f"{where}: {exc}") from None

    def to_parquet(self, path: str | Path) -> Path:
        """Write atomically to a Parquet file (one row per trace)."""
        import pyarrow.parquet as pq

        table = self.to_table()
        return atomic_write(path, lambda tmp: pq.write_table(table, tmp))

    @classmethod
    def read_parquet(cls, path: str | Path) -> "Trajectories":
        """Read a Parquet file written by :meth:`to_parquet` (see :meth:`from_table`)."""
        return cls.from_table(read_parquet(path), str(path))

    # ------------------------------------------------------------------ csv
    def to_csv(self, path: str | Path) -> Path:
        """Write atomically to a CSV file, one row a step: ``trace,s,a`` and, when present,
        ``x`` (-1 unknown) and ``c`` (the transition to the next step; empty on a trace's last
        step). ``p_c`` is not stored: give it to :func:`read_traces`."""
        import csv
        import io

        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        cols = ["trace", "s", "a"] + (["x"] if self.x is not None else []) + (
            ["c"] if self.c is not None else [])
        w.writerow(cols)
        last = np.zeros(self.n_steps, dtype=bool)
        last[self.offsets[1:] - 1] = True
        for t, (i, s, a) in enumerate(zip(self.trace_index, self.s, self.a)):
            row = [int(i), int(s), int(a)]
            if self.x is not None:
                row.append(int(self.x[t]))
            if self.c is not None:
                row.append("" if last[t] else int(self.c[t]))
            w.writerow(row)
        return atomic_write_text(path, buf.getvalue())

    @classmethod
    def read_csv(cls, path: str | Path, p_c: float | None = None) -> "Trajectories":
        """Read a CSV file of one row a step (the format of :meth:`to_csv`): columns
        ``trace`` (any id; a trace's rows are consecutive, in step order), ``s``, ``a`` and
        optional ``x`` (empty or -1: unknown) and ``c`` (empty or -1: unknown; a trace's last
        row must leave it empty or -1); ``p_c`` is the change-points' confidence."""
        where = str(path)
        p_c = _check_p_c(p_c)
        table = read_csv(path)
        require_columns(table, ("trace", "s", "a"), where)
        if table.num_rows == 0:
            raise InvalidDataError(f"{where}: holds no traces (no rows after the header)")
        line = lambda i: f"line {int(i) + 2}"  # noqa: E731  (the header is line 1)
        trace = table.column("trace")
        if trace.null_count:
            i = int(np.argmax(trace.is_null().to_numpy(zero_copy_only=False)))
            raise InvalidDataError(f"{where}: column 'trace', {line(i)}: is empty")
        ids = np.asarray(trace.to_pylist(), dtype=object)
        starts = np.concatenate([[True], ids[1:] != ids[:-1]])
        first = ids[starts]
        seen: set = set()
        for k, v in enumerate(first):
            if v in seen:
                i = int(np.flatnonzero(starts)[k])
                raise InvalidDataError(f"{where}: column 'trace', {line(i)}: trace {v!r} "
                                       "continues after other traces; a trace's rows must be "
                                       "consecutive")
            seen.add(v)
        offsets = np.concatenate([np.flatnonzero(starts), [len(ids)]]).astype(np.int64)

        def col(name: str, **kw) -> np.ndarray:
            return scalar_column(table, name, where, "int", row_name=line, **kw)

        s = col("s", minimum=0)
        a = col("a", minimum=0)
        x = col("x", nulls="any", minimum=-1) if "x" in table.column_names else None
        c = None
        if "c" in table.column_names:
            c = col("c", nulls="any", minimum=-1, maximum=1)
            ends = offsets[1:] - 1
            if np.any(c[ends] != -1):
                i = int(ends[np.argmax(c[ends] != -1)])
                raise InvalidDataError(f"{where}: column 'c', {line(i)}: the last step of "
                                       f"trace {ids[i]!r} has no transition, so its "
                                       f"change-point must be empty or -1, got {int(c[i])}")
        return cls._checked(where, s, a, offsets, x, c, p_c)


def _row_of(offsets: np.ndarray, first_row: int = 0):
    """Flat position -> "row r, step k" for messages (``offsets`` of the list column)."""

    def row_of(i: int) -> str:
        r = int(np.searchsorted(offsets, i, side="right") - 1)
        return f"row {first_row + r}, step {int(i - offsets[r])}"
    return row_of


def _p_c_from_metadata(meta: dict | None, where: str) -> float | None:
    raw = (meta or {}).get(_P_C_KEY, b"")
    if not raw:
        return None
    try:
        v = float(raw.decode("ascii"))
    except (UnicodeDecodeError, ValueError):
        v = float("nan")
    if not (0.5 < v <= 1.0):
        raise InvalidDataError(f"{where}: metadata 'adacorl.p_c' (the change-point "
                               f"confidence) is {raw[:40]!r}, expected a number in (0.5, 1]")
    return v


def read_traces(path: str | Path, p_c: float | None = None) -> Trajectories:
    """Traces from a Parquet file (:meth:`Trajectories.to_parquet`) or a CSV file
    (:meth:`Trajectories.to_csv`), told apart by the file's first bytes. ``p_c`` gives the
    change-points' confidence (a CSV file has nowhere to keep it; for Parquet it replaces
    the file's own). Bad files raise :class:`InvalidDataError` naming the file and the
    column."""
    p_c = _check_p_c(p_c)
    p = existing_file(path, "trace file (Parquet or CSV)")
    try:
        with open(p, "rb") as fh:
            magic = fh.read(4)
    except OSError as exc:
        raise InvalidDataError(f"{p}: cannot be read ({short(exc)})") from None
    if magic == b"PAR1":
        data = Trajectories.read_parquet(p)
        return data if p_c is None else data.with_changepoints(data.c, p_c)
    if p.suffix.lower() == ".parquet":
        raise InvalidDataError(f"{p}: not a readable Parquet file (it does not start with "
                               "the Parquet magic bytes)")
    return Trajectories.read_csv(p, p_c=p_c)
