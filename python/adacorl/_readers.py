"""Reading files safely: every file adacorl reads (traces, models, episode records, run
folders) goes through these helpers, so that a missing, truncated or foreign file, a missing
column or array, a wrong dtype, a null or an out-of-range number raises
:class:`~adacorl.errors.InvalidDataError` naming the file and the column or array, never a
pyarrow, numpy or json exception.

``where`` is how a message names the file (its path as given, or ``"table"`` for an
in-memory table).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InvalidDataError

_INT64_MAX = np.iinfo(np.int64).max


def short(exc: BaseException) -> str:
    """The first line of ``exc``'s message, at most 160 characters (for wrapped errors)."""
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return text if len(text) <= 160 else text[:157] + "..."


def existing_file(path: Any, what: str, name: str = "path") -> Path:
    """``path`` as a :class:`Path` to an existing regular file; else InvalidDataError naming
    the argument ``name`` (``what`` says which kind of file is wanted)."""
    if isinstance(path, bool) or not isinstance(path, (str, os.PathLike)):
        raise InvalidDataError(f"{name}: expected the path of a {what}, got {path!r}")
    p = Path(path)
    if not p.exists():
        raise InvalidDataError(f"{name}: no such file {str(p)!r}")
    if not p.is_file():
        raise InvalidDataError(f"{name}: {str(p)!r} is a folder, not a {what}")
    return p


# ---------------------------------------------------------------------- whole files
_ARROW_ERRORS: tuple[type[BaseException], ...] = (OSError, ValueError, EOFError)


def _arrow_errors() -> tuple[type[BaseException], ...]:
    import pyarrow as pa

    return _ARROW_ERRORS + (pa.ArrowException,)


def _read(path: Any, name: str, kind: str, read):
    """``read(p)`` for the existing file ``p``; what it raises becomes InvalidDataError."""
    p = existing_file(path, f"{kind} file", name)
    try:
        return read(p)
    except _arrow_errors() as exc:
        raise InvalidDataError(f"{p}: not a readable {kind} file ({short(exc)})") from None


def read_parquet(path: Any, name: str = "path"):
    """The whole Parquet file at ``path`` as a pyarrow Table."""
    import pyarrow.parquet as pq

    return _read(path, name, "Parquet", pq.read_table)


def open_parquet(path: Any, name: str = "path"):
    """A :class:`pyarrow.parquet.ParquetFile` for streaming ``path`` (footer read and checked)."""
    import pyarrow.parquet as pq

    def _open(p: Path):
        pf = pq.ParquetFile(p)
        pf.schema_arrow  # noqa: B018  (parses the schema: a foreign footer fails here)
        return pf

    return _read(path, name, "Parquet", _open)


def read_csv(path: Any, name: str = "path"):
    """The CSV file at ``path`` (a header line, then one row a line) as a pyarrow Table."""
    import pyarrow.csv as pcsv

    def _csv(p: Path):
        table = pcsv.read_csv(p)
        table.column_names  # noqa: B018  (a header that is not UTF-8 fails here)
        return table

    return _read(path, name, "CSV", _csv)


def json_metadata(table, key: bytes, where: str) -> Any:
    """The JSON document in ``table``'s schema metadata under ``key`` (None when absent)."""
    raw = (table.schema.metadata or {}).get(key)
    if raw is None:
        return None
    try:
        return json.loads(raw)
    except (ValueError, RecursionError) as exc:
        raise InvalidDataError(f"{where}: the metadata {key.decode()!r} is not JSON "
                               f"({short(exc)})") from None


def read_json(path: Any, name: str = "path") -> Any:
    """The JSON document in the file at ``path``."""
    p = existing_file(path, "JSON file", name)
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise InvalidDataError(f"{p}: not a readable JSON file ({short(exc)})") from None


# ---------------------------------------------------------------------- numbers
def int_values(what: str, values: np.ndarray, *, minimum: int,
               maximum: int | None = None, row_of=None) -> np.ndarray:
    """``values`` (a 1-D numpy array read from a file) as int64, every entry an integer in
    ``[minimum, maximum]``. Floats are accepted only when integral (0.5 is never read as 0);
    booleans, strings and numbers beyond int64 are refused. ``row_of(i)`` turns flat
    position ``i`` into words for the message (default ``"entry i"``)."""
    row_of = row_of or (lambda i: f"entry {i}")
    kind = values.dtype.kind
    if values.size == 0:
        return np.zeros(0, dtype=np.int64)
    if kind == "b":
        raise InvalidDataError(f"{what}: holds booleans ({row_of(0)} is {bool(values[0])}), "
                               "expected integer indices")
    if kind == "u":
        too_big = values > np.uint64(_INT64_MAX)
        if np.any(too_big):
            i = int(np.argmax(too_big))
            raise InvalidDataError(f"{what}: {row_of(i)} is {int(values[i])}, beyond int64")
        out = values.astype(np.int64)
    elif kind == "i":
        out = values.astype(np.int64, copy=False)
    elif kind == "f":
        values = values.astype(np.float64)  # float16's 2**63 is inf
        with np.errstate(invalid="ignore"):
            bad = ~np.isfinite(values) | (values != np.round(values)) | (
                np.abs(values) >= 2.0**63)
        if np.any(bad):
            i = int(np.argmax(bad))
            raise InvalidDataError(f"{what}: {row_of(i)} is {float(values[i])!r}, not an "
                                   "integer index")
        out = values.astype(np.int64)
    else:
        raise InvalidDataError(f"{what}: holds {values.dtype} values ({row_of(0)} is "
                               f"{_show(values[0])}), expected integer indices")
    low = out < minimum
    high = np.zeros_like(low) if maximum is None else out > maximum
    if np.any(low | high):
        i = int(np.argmax(low | high))
        allowed = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
        raise InvalidDataError(f"{what}: {row_of(i)} is {int(out[i])}, expected {allowed}")
    return out


# ---------------------------------------------------------------------- table columns
def require_columns(table, columns, where: str) -> None:
    """Raise naming ``where`` and the first of ``columns`` missing from ``table`` (a pyarrow
    Table or Schema)."""
    names = list(table.names if hasattr(table, "names") else table.column_names)
    for col in columns:
        if col not in names:
            raise InvalidDataError(f"{where}: column {col!r} is missing (columns: {names})")


def _combined(table, col: str):
    import pyarrow as pa

    arr = table.column(col)
    if isinstance(arr, pa.ChunkedArray):
        arr = arr.combine_chunks() if arr.num_chunks else pa.array([], type=arr.type)
    return arr


def list_column(table, col: str, where: str,
                first_row: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A list column (one list a row) as ``(values, lengths, null_rows)``: the non-null
    rows' entries back to back as numpy, each row's length (0 where null) and which rows
    are null. Null entries inside a list and non-list columns are refused."""
    import pyarrow as pa
    import pyarrow.compute as pc

    arr = _combined(table, col)
    t = arr.type
    if pa.types.is_fixed_size_list(t):
        arr = arr.cast(pa.list_(t.value_type))
    elif not (pa.types.is_list(t) or pa.types.is_large_list(t)):
        raise InvalidDataError(f"{where}: column {col!r} has type {t}, expected a list of "
                               "integers a row (one list per trace)")
    null_rows = arr.is_null().to_numpy(zero_copy_only=False)
    lengths = pc.list_value_length(arr).fill_null(0).to_numpy(zero_copy_only=False)
    lengths = lengths.astype(np.int64)
    values = arr.flatten()
    if values.null_count:
        i = int(np.argmax(values.is_null().to_numpy(zero_copy_only=False)))
        r = first_row + int(np.searchsorted(np.cumsum(lengths), i, side="right"))
        raise InvalidDataError(f"{where}: column {col!r}, row {r}: holds a null entry")
    return _to_numpy(values, where, col), lengths, null_rows


def _to_numpy(values, where: str, col: str) -> np.ndarray:
    import pyarrow as pa

    t = values.type
    if len(values) == 0:
        return np.zeros(0, dtype=np.int64)
    if not (pa.types.is_integer(t) or pa.types.is_floating(t) or pa.types.is_boolean(t)):
        raise InvalidDataError(f"{where}: column {col!r} holds {t} values (the first: "
                               f"{_show(values[0].as_py())}), expected numbers")
    return values.to_numpy(zero_copy_only=False)


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def scalar_column(table, col: str, where: str, kind: str, *, nulls: str = "none",
                  minimum: int = np.iinfo(np.int64).min, maximum: int | None = None,
                  row_name=lambda i: f"row {i}") -> np.ndarray:
    """A column of scalars as numpy: ``kind`` "int" (int64 in ``[minimum, maximum]``,
    integral floats accepted), "float" (float64 from any number) or "bool". ``nulls``:
    "none" refuses them, "last" allows one on the last row only (that row is dropped),
    "any" allows them anywhere (read as -1; int columns only). ``row_name(i)`` names row
    ``i`` in messages (a CSV reader says the line)."""
    import pyarrow as pa

    arr = _combined(table, col)
    t = arr.type
    n = len(arr)
    numeric = pa.types.is_integer(t) or pa.types.is_floating(t)
    if not pa.types.is_null(t) and not (pa.types.is_boolean(t) if kind == "bool" else numeric):
        want = {"int": "integers", "float": "numbers", "bool": "booleans"}[kind]
        raise InvalidDataError(f"{where}: column {col!r} has type {t}, expected {want}")
    null = arr.is_null().to_numpy(zero_copy_only=False).astype(bool)
    allowed = np.full(n, nulls == "any")
    if nulls == "last" and n:
        allowed[-1] = True
    if np.any(null & ~allowed):
        raise InvalidDataError(f"{where}: column {col!r}, "
                               f"{row_name(int(np.argmax(null & ~allowed)))}: is null")
    if nulls == "last" and n:
        arr, null, n = arr.slice(0, n - 1), null[:-1], n - 1
    if kind == "bool":
        return (np.zeros(n, dtype=bool) if pa.types.is_null(t) else
                arr.fill_null(False).to_numpy(zero_copy_only=False).astype(bool))
    vals = (np.zeros(n) if pa.types.is_null(t) else
            arr.fill_null(0).to_numpy(zero_copy_only=False))
    if kind == "float":
        return vals.astype(np.float64)
    out = int_values(f"{where}: column {col!r}", vals[~null], minimum=minimum, maximum=maximum,
                     row_of=lambda i: row_name(int(np.flatnonzero(~null)[i])))
    full = np.full(n, -1, dtype=np.int64)
    full[~null] = out
    return full
