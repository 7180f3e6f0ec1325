"""Issue 12 (hardening), properties of the data I/O: whatever the file or the arguments, the
answer is a correct result or an adacorl error (an AdacorlError and a ValueError) naming the
file, never another exception type. Bounded under the "ci" profile, many more examples
under `make fuzz` (tests/conftest.py)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from adacorl.amm import AgentMarkovModel, Trajectories
from adacorl.amm.data import read_traces
from adacorl.cli import app
from adacorl.errors import AdacorlError
from adacorl.sim import load_records

FUNCTION_SCOPED = [HealthCheck.function_scoped_fixture]


def _assert_adacorl_error(exc: BaseException, name: str) -> None:
    assert isinstance(exc, AdacorlError) and isinstance(exc, ValueError), repr(exc)
    assert name in str(exc), str(exc)


def _outcome(read, path: Path):
    """``("ok", value)`` or ``("error", exc)``; any other exception type fails the test."""
    try:
        value = read(path)
    except AdacorlError as exc:
        _assert_adacorl_error(exc, path.name)
        event(f"error: {type(exc).__name__}")
        return "error", exc
    event("read")
    return "ok", value


# ---------------------------------------------------------------------- random tables
_ints = st.integers(min_value=-3, max_value=6)
_huge = st.sampled_from([2**31, 2**40, 2**62, -(2**62)])
_floats = st.one_of(st.sampled_from([0.0, 1.0, 2.0]),
                    st.floats(allow_nan=True, allow_infinity=True, width=64))


def _list_column(n_rows: int):
    """A column of ``n_rows`` values: mostly lists of indices, sometimes anything else."""
    entry = st.one_of(_ints, _ints, _ints, _huge, _floats, st.booleans(), st.none(),
                      st.text(max_size=3))
    row = st.one_of(st.lists(_ints, max_size=5), st.lists(_ints, max_size=5),
                    st.lists(entry, max_size=5), st.none())
    lists = st.lists(row, min_size=n_rows, max_size=n_rows)
    scalars = st.lists(st.one_of(_ints, st.none(), st.text(max_size=2)), min_size=n_rows,
                       max_size=n_rows)
    return st.one_of(lists, lists, lists, scalars)


def _to_arrow(values: list):
    """An arrow array of ``values`` (mixed Python values become strings)."""
    try:
        return pa.array(values)
    except (pa.ArrowException, OverflowError, TypeError, ValueError):
        return pa.array([None if v is None else str(v) for v in values])


@st.composite
def trace_tables(draw):
    """A well-formed trace table (often with labels and change-points), then up to two
    mutations: a column dropped, replaced by anything, or a foreign one added."""
    n = draw(st.integers(min_value=0, max_value=4))
    lengths = draw(st.lists(st.integers(1, 4), min_size=n, max_size=n))

    def rows(lo: int, hi: int, shift: int = 0) -> list:
        return [draw(st.lists(st.integers(lo, hi), min_size=k + shift, max_size=k + shift))
                for k in lengths]

    lists = pa.list_(pa.int64())
    cols = {"s": pa.array(rows(0, 6), lists), "a": pa.array(rows(0, 3), lists)}
    if draw(st.booleans()):
        cols["x"] = pa.array([None if draw(st.booleans()) else r for r in rows(-1, 2)], lists)
    if draw(st.booleans()):
        cols["c"] = pa.array([None if draw(st.booleans()) else r for r in rows(-1, 1, -1)],
                             lists)
    for change in draw(st.lists(st.sampled_from(["drop", "replace", "replace", "add"]),
                                max_size=2)):
        name = draw(st.sampled_from(["s", "a", "x", "c"]))
        if change == "drop":
            cols.pop(name, None)
        elif change == "replace":
            cols[name] = _to_arrow(draw(_list_column(n)))
        else:
            cols["q"] = _to_arrow(draw(_list_column(n)))
    table = pa.table(cols) if cols else pa.table({"empty": pa.array([], pa.int8())})
    meta = draw(st.one_of(st.just(b"0.9"), st.just(b"0.9"), st.none(),
                          st.sampled_from([b"1.0", b"0.2", b"x", b"nan", b""]),
                          st.binary(max_size=6)))
    return table if meta is None else table.replace_schema_metadata({b"adacorl.p_c": meta})


def _flat_ints(column) -> list:
    return [v for row in column.to_pylist() if row is not None for v in row]


@settings(suppress_health_check=FUNCTION_SCOPED)
@given(table=trace_tables())
def test_random_parquet_tables_read_correctly_or_name_the_file(tmp_path, table):
    path = tmp_path / "random_traces.parquet"
    pq.write_table(table, path)
    kind, value = _outcome(Trajectories.read_parquet, path)
    if kind == "ok":  # what was read is exactly what was written: nothing truncated
        for name in ("s", "a"):
            written = _flat_ints(table.column(name))
            assert all(not isinstance(v, bool) and float(v) == int(v) for v in written)
            assert getattr(value, name).tolist() == [int(v) for v in written]
        assert value.n_traces == table.num_rows
        if "x" in table.column_names:
            want = [v for row, k in zip(table.column("x").to_pylist(), value.lengths)
                    for v in (row if row is not None else [-1] * k)]
            assert value.x.tolist() == [int(v) for v in want]


# ---------------------------------------------------------------------- random CSV
_cell = st.one_of(_ints.map(str), st.sampled_from(["", "0.5", "1.0", "true", "x", "-1", "1e400",
                                                   "9" * 25, "a,b", "é"]))


@settings(suppress_health_check=FUNCTION_SCOPED)
@given(header=st.one_of(st.just(["trace", "s", "a"]), st.just(["trace", "s", "a", "x"]),
                        st.lists(st.sampled_from(["trace", "s", "a", "x", "c", "t"]),
                                 max_size=6, unique=True)),
       data=st.data())
def test_random_csv_files_read_correctly_or_name_the_file(tmp_path, header, data):
    width = st.integers(len(header), len(header)) if data.draw(st.booleans()) else \
        st.integers(0, 6)
    good = st.integers(0, 3).map(str)
    rows = data.draw(st.lists(width.flatmap(lambda w: st.lists(
        st.one_of(good, good, good, _cell), min_size=w, max_size=w)), max_size=6))
    path = tmp_path / "random_traces.csv"
    path.write_text("\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n")
    kind, value = _outcome(lambda p: read_traces(p, p_c=0.9), path)
    if kind == "ok":
        assert value.n_steps == sum(1 for r in rows if ",".join(r))  # blank lines skipped


# ---------------------------------------------------------------------- random bytes
READERS = {
    "traces.parquet": Trajectories.read_parquet,
    "traces.csv": read_traces,
    "model.npz": AgentMarkovModel.load,
    "episodes.parquet": load_records,
}
PREFIXES = {"traces.parquet": b"PAR1", "traces.csv": b"trace,s,a\n", "model.npz": b"PK\x03\x04",
            "episodes.parquet": b"PAR1"}


@settings(suppress_health_check=FUNCTION_SCOPED)
@given(name=st.sampled_from(sorted(READERS)), raw=st.binary(max_size=300),
       prefixed=st.booleans(), suffixed=st.booleans())
def test_random_bytes_give_an_adacorl_error_naming_the_file(tmp_path, name, raw, prefixed,
                                                            suffixed):
    magic = PREFIXES[name]
    content = (magic if prefixed else b"") + raw + (b"PAR1" if suffixed else b"")
    path = tmp_path / name
    path.write_bytes(content)
    _outcome(READERS[name], path)


@settings(suppress_health_check=FUNCTION_SCOPED)
@given(cut=st.floats(min_value=0.0, max_value=1.0), flips=st.lists(
    st.integers(min_value=0, max_value=10**6), max_size=4))
def test_damaged_real_files_give_an_adacorl_error_naming_the_file(tmp_path, cut, flips):
    data = Trajectories.from_lists(s=[[0, 1, 2], [1, 0]], a=[[1, 0, 1], [0, 0]],
                                   x=[[0, 0, 1], None], c=[[1, 0], None], p_c=0.9)
    rng = np.random.default_rng(0)
    pi = rng.random((2, 3, 2))
    model = AgentMarkovModel(np.array([0.5, 0.5]), np.full((2, 1, 1, 2), 0.5),
                             np.full((3, 2, 3), 1 / 3), pi / pi.sum(-1, keepdims=True))
    for name, write, read in (
            ("damaged.parquet", data.to_parquet, Trajectories.read_parquet),
            ("damaged.npz", model.save, AgentMarkovModel.load),
            ("damaged.csv", data.to_csv, lambda p: read_traces(p, p_c=0.9))):
        path = Path(write(tmp_path / name))
        raw = bytearray(path.read_bytes())
        raw = raw[: max(1, int(len(raw) * cut))] if cut < 1 else raw
        for f in flips:
            raw[f % len(raw)] ^= 0xA5
        path.write_bytes(bytes(raw))
        _outcome(read, path)


# ---------------------------------------------------------------------- random CLI args
OPTIONS = {
    "table-4.4": ["--n-trials", "--n-train", "--n-test", "--n-labelled", "--max-iter", "--tol",
                  "--alpha", "--rho", "--tx-depends-on", "--init", "--n-init", "--init-iter",
                  "--columns", "--seed"],
    "table-4.2": ["--n-trials", "--truncation", "--max-iter", "--tol", "--n-init", "--alpha",
                  "--gamma", "--rho", "--no-switch-bound", "--columns", "--seed"],
    "table-4.3": ["--n-trials", "--truncation", "--alpha", "--gamma", "--no-switch-bound"],
    "table-5.1": ["--size", "--models", "--episodes", "--budget", "--max-trials", "--K",
                  "--approaches", "--workers", "--seed"],
    "table-5.2": ["--size", "--models", "--episodes", "--budget", "--K", "--approaches"],
    "table-6.1": ["--participants", "--repetitions", "--budget", "--max-trials", "--K",
                  "--workers", "--seed"],
}
_values = st.one_of(st.integers(-3, 40).map(str), st.sampled_from(
    ["0", "1e-9", "-0.5", "nan", "inf", "abc", "", "x,s", "q", "Sup", "Hybrid-A", "small",
     "kmeans", "1" * 30, "--quiet"]))


class _WorkStarted(Exception):
    pass


@pytest.fixture
def stub_work(monkeypatch):
    from adacorl.experiments import closed_loop, nonparametric, table_4_4, table_6_1

    def started(*a, **k):
        raise _WorkStarted

    monkeypatch.setattr(table_4_4, "run_trials", started)
    monkeypatch.setattr(nonparametric, "run_trials", started)
    monkeypatch.setattr(closed_loop, "learn_models", started)
    monkeypatch.setattr(table_6_1, "schedule", started)


@settings(suppress_health_check=FUNCTION_SCOPED)
@given(command=st.sampled_from(sorted(OPTIONS)), data=st.data(), out_is_file=st.booleans())
def test_random_cli_arguments_fail_in_one_line_or_start_work(stub_work, command, data,
                                                             out_is_file):
    opts = data.draw(st.lists(st.tuples(st.sampled_from(OPTIONS[command]), _values),
                              max_size=4))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / ("a_file" if out_is_file else "run")
        if out_is_file:
            out.write_text("keep")
        args = ["reproduce", command, *[w for pair in opts for w in pair], "--out", str(out),
                "--quiet"]
        res = CliRunner().invoke(app, args)
        if isinstance(res.exception, _WorkStarted):  # every check passed: work began
            assert not out_is_file
            return
        assert res.exit_code == 2, (args, res.exit_code, res.output, res.exception)
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), (args, res.stderr)
        assert "Traceback" not in res.output
        if out_is_file:
            assert out.read_text() == "keep"
        else:
            assert not out.exists()
