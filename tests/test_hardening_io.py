"""Issue 12 (hardening), the readers and writers: every bad file or argument gives an adacorl
error whose message names the file (or argument) and the column or array; a failed or
interrupted write leaves nothing behind."""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from adacorl._io import atomic_write, atomic_write_json, check_output_dir
from adacorl.amm import AgentMarkovModel, Trajectories
from adacorl.amm.data import read_traces
from adacorl.amm.learners.stochastic import StochasticAMMLearner, write_parquet_stream
from adacorl.errors import (AdacorlError, InvalidConfigError, InvalidDataError,
                            InvalidModelError)
from adacorl.sim import load_records, save_records
from adacorl.sim.records import EpisodeRecord


def _traces() -> Trajectories:
    return Trajectories.from_lists(
        s=[[0, 1, 2], [2, 1], [0, 0, 1, 1]], a=[[1, 0, 1], [0, 0], [1, 1, 0, 0]],
        x=[[0, 0, 1], None, [1, 1, 1, 0]], c=[[1, 0], None, [1, -1, 0]], p_c=0.9)


def _model() -> AgentMarkovModel:
    rng = np.random.default_rng(0)

    def rows(*shape):
        v = rng.random(shape)
        return v / v.sum(-1, keepdims=True)

    return AgentMarkovModel(rows(2), rows(2, 3, 2, 2), rows(3, 2, 3), rows(2, 3, 2))


def _record(steps: int = 3, K: int = 2) -> EpisodeRecord:
    n = steps
    return EpisodeRecord(
        human=np.arange(n + 1), robot=np.zeros(n + 1, int), env=np.zeros(n + 1, int),
        latent=np.zeros(n + 1, int), belief=np.full((n + 1, K), 1.0 / K),
        human_action=np.ones(n, int), robot_action=np.zeros(n, int),
        robot_executed=np.zeros(n, int), reward=-np.ones(n), safety_stop=np.zeros(n, bool),
        said=-np.ones(n, int), belief_reset=np.zeros(n, bool), trials=np.full(n, 5),
        gap=np.zeros(n), decision_s=np.full(n, 0.01), reused_tree=np.zeros(n, bool),
        total_reward=-float(n), discounted_return=-2.5, done=True, meta={"who": "test"})


def _lists(*rows, type=None):  # noqa: A002
    return pa.array(list(rows), type=type)


# ---------------------------------------------------------------------- Parquet traces
S2, A2 = _lists([0, 1]), _lists([0, 1])
P_C = {b"adacorl.p_c": b"0.9"}

PARQUET_CASES = {
    # name: (columns, metadata, regex the message must match after the file name)
    "float index": ({"s": _lists([0, 0.5]), "a": A2}, None, r"column 's'.*0\.5, not an integer"),
    "huge float": ({"s": _lists([0, 1e300]), "a": A2}, None, r"column 's'.*1e\+300"),
    "nan index": ({"s": _lists([0, float("nan")]), "a": A2}, None, r"column 's'.*nan"),
    "booleans": ({"s": _lists([True, False]), "a": A2}, None, r"column 's'.*booleans"),
    "strings": ({"s": _lists(["0", "1"]), "a": A2}, None, r"column 's' holds string"),
    "not a list": ({"s": pa.array([0, 1]), "a": pa.array([0, 0])}, None,
                   r"column 's' has type int64, expected a list"),
    "null row in s": ({"s": _lists([0, 1], None), "a": _lists([0, 1], [1])}, None,
                      r"column 's', row 1: is null"),
    "null entry in a": ({"s": S2, "a": _lists([0, None])}, None,
                        r"column 'a', row 0: holds a null entry"),
    "missing a": ({"s": S2}, None, r"column 'a' is missing"),
    "foreign table": ({"q": pa.array([1, 2])}, None, r"column 's' is missing"),
    "beyond int64": ({"s": _lists([0, 2**63 + 5], type=pa.list_(pa.uint64())), "a": A2}, None,
                     r"column 's'.*beyond int64"),
    "negative state": ({"s": _lists([0, -1]), "a": A2}, None, r"column 's': row 0, step 1 is -1"),
    "a shorter": ({"s": S2, "a": _lists([0])}, None, r"column 'a', row 0: 1 actions but 2"),
    "zero length": ({"s": _lists([]), "a": _lists([])}, None, r"column 's', row 0: .*zero"),
    "x too short": ({"s": S2, "a": A2, "x": _lists([0])}, None, r"column 'x', row 0: 1 labels"),
    "x below -1": ({"s": S2, "a": A2, "x": _lists([0, -3])}, None, r"column 'x'.* -3"),
    "x floats": ({"s": S2, "a": A2, "x": _lists([0, 1.5])}, None, r"column 'x'.*1\.5"),
    "c out of range": ({"s": S2, "a": A2, "c": _lists([5])}, P_C, r"column 'c'.* 5, expected"),
    "c too long": ({"s": S2, "a": A2, "c": _lists([1, 1])}, P_C, r"column 'c', row 0: 2 change"),
    "c without p_c": ({"s": S2, "a": A2, "c": _lists([1])}, None,
                      r"column 'c' holds change-points but the metadata 'adacorl.p_c'"),
    "p_c not a number": ({"s": S2, "a": A2, "c": _lists([1])}, {b"adacorl.p_c": b"abc"},
                         r"metadata 'adacorl.p_c'.*b'abc'"),
    "p_c out of range": ({"s": S2, "a": A2, "c": _lists([1])}, {b"adacorl.p_c": b"0.3"},
                         r"metadata 'adacorl.p_c'.*0\.3"),
    "no rows": ({"s": pa.array([], type=pa.list_(pa.int32())),
                 "a": pa.array([], type=pa.list_(pa.int32()))}, None, r"holds no traces"),
}


@pytest.mark.parametrize("case", list(PARQUET_CASES))
@pytest.mark.parametrize("reader", ["read_parquet", "read_traces"])
def test_bad_parquet_traces_name_the_file_and_column(tmp_path, case, reader):
    cols, meta, pattern = PARQUET_CASES[case]
    table = pa.table(cols)
    if meta:
        table = table.replace_schema_metadata(meta)
    path = tmp_path / "traces.parquet"
    pq.write_table(table, path)
    read = Trajectories.read_parquet if reader == "read_parquet" else read_traces
    with pytest.raises(InvalidDataError, match=rf"traces\.parquet: .*{pattern}"):
        read(path)


def test_a_float_column_of_whole_numbers_is_read_exactly(tmp_path):
    pq.write_table(pa.table({"s": _lists([0.0, 3.0]), "a": _lists([1.0, 0.0])}),
                   tmp_path / "f.parquet")
    d = Trajectories.read_parquet(tmp_path / "f.parquet")
    assert d.s.tolist() == [0, 3] and d.a.tolist() == [1, 0] and d.s.dtype == np.int64


def test_null_label_rows_are_unlabelled_traces(tmp_path):
    table = pa.table({"s": _lists([0, 1], [1]), "a": _lists([0, 0], [1]),
                      "x": _lists([1, 0], None), "c": _lists([0], None)}
                     ).replace_schema_metadata(P_C)
    pq.write_table(table, tmp_path / "n.parquet")
    d = Trajectories.read_parquet(tmp_path / "n.parquet")
    assert d.x.tolist() == [1, 0, -1] and d.c.tolist() == [0, -1, -1] and d.p_c == 0.9


def _full_file(tmp_path) -> bytes:
    return Path(_traces().to_parquet(tmp_path / "good.parquet")).read_bytes()


@pytest.mark.parametrize("content,pattern", [
    (lambda raw: raw[: len(raw) // 2], "not a readable Parquet file"),
    (lambda raw: b"", "not a readable Parquet file"),
    (lambda raw: b"PAR1" + os.urandom(64) + b"PAR1", "not a readable Parquet file"),
    (lambda raw: b"hello, world\n" * 5, "not a readable Parquet file"),
])
def test_truncated_or_foreign_parquet_files(tmp_path, content, pattern):
    path = tmp_path / "broken.parquet"
    path.write_bytes(content(_full_file(tmp_path)))
    for read in (Trajectories.read_parquet, read_traces):
        with pytest.raises(InvalidDataError, match=rf"broken\.parquet.*{pattern}"):
            read(path)


@pytest.mark.parametrize("make,pattern", [
    (lambda p: p, r"path: no such file .*absent"),
    (lambda p: p.parent, r"path: .* is a folder"),
])
def test_missing_file_or_folder(tmp_path, make, pattern):
    for read in (Trajectories.read_parquet, read_traces, AgentMarkovModel.load, load_records):
        with pytest.raises(InvalidDataError, match=pattern):
            read(make(tmp_path / "absent"))


def test_parquet_round_trip_still_exact(tmp_path):
    d = _traces()
    back = read_traces(d.to_parquet(tmp_path / "d.parquet"))
    for name in ("s", "a", "x", "c", "offsets"):
        np.testing.assert_array_equal(getattr(back, name), getattr(d, name))
    assert back.p_c == 0.9


# ---------------------------------------------------------------------- CSV traces
CSV_CASES = {
    "no trace column": ("s,a\n0,1\n", r"column 'trace' is missing"),
    "no a column": ("trace,s\n0,1\n", r"column 'a' is missing"),
    "float state": ("trace,s,a\n0,0,1\n0,0.5,1\n", r"column 's': line 3 is 0\.5"),
    "empty state": ("trace,s,a\n0,0,1\n0,,1\n", r"column 's', line 3: is null"),
    "string action": ("trace,s,a\n0,0,left\n0,1,right\n", r"column 'a' has type string"),
    "boolean action": ("trace,s,a\n0,0,true\n0,1,false\n", r"column 'a' has type bool"),
    "negative state": ("trace,s,a\n0,0,1\n0,-4,1\n", r"column 's': line 3 is -4"),
    "empty trace id": ("trace,s,a\n0,0,1\n,1,1\n", r"column 'trace', line 3: is empty"),
    "trace split": ("trace,s,a\nA,0,1\nB,1,1\nA,2,0\n", r"line 4: trace 'A' continues"),
    "c on last step": ("trace,s,a,c\n0,0,1,1\n0,1,1,0\n", r"column 'c', line 3: the last step"),
    "c out of range": ("trace,s,a,c\n0,0,1,7\n0,1,1,\n", r"column 'c': line 2 is 7"),
    "x below -1": ("trace,s,a,x\n0,0,1,-2\n0,1,1,0\n", r"column 'x': line 2 is -2"),
    "header only": ("trace,s,a\n", r"holds no traces"),
    "ragged rows": ("trace,s,a\n0,0,1\n0,1\n", r"not a readable CSV file"),
    "empty file": ("", r"not a readable CSV file"),
}


@pytest.mark.parametrize("case", list(CSV_CASES))
def test_bad_csv_traces_name_the_file_and_column(tmp_path, case):
    text, pattern = CSV_CASES[case]
    path = tmp_path / "traces.csv"
    path.write_text(text)
    with pytest.raises(InvalidDataError, match=rf"traces\.csv: .*{pattern}"):
        read_traces(path, p_c=0.9)


def test_csv_change_points_need_p_c(tmp_path):
    path = tmp_path / "cp.csv"
    path.write_text("trace,s,a,c\n0,0,1,1\n0,1,1,\n")
    with pytest.raises(InvalidConfigError, match=r"cp\.csv: p_c: change-points are given"):
        read_traces(path)
    with pytest.raises(InvalidConfigError, match=r"^p_c: "):
        read_traces(path, p_c=2.0)


def test_csv_round_trip_and_string_trace_ids(tmp_path):
    d = _traces()
    back = read_traces(d.to_csv(tmp_path / "d.csv"), p_c=0.9)
    for name in ("s", "a", "x", "c", "offsets"):
        np.testing.assert_array_equal(getattr(back, name), getattr(d, name))
    path = tmp_path / "named.csv"
    path.write_text("trace,s,a,x\nalice,0,1,\nalice,1,1,0\nbob,2,0,1\n")
    named = read_traces(path)
    assert named.lengths.tolist() == [2, 1] and named.x.tolist() == [-1, 0, 1]


# ---------------------------------------------------------------------- from_lists
@pytest.mark.parametrize("kw,pattern", [
    (dict(s=[[0, 0.5]], a=[[0, 0]]), r"^s\[0\]: entry 1 is 0\.5, not an integer"),
    (dict(s=[[True, False]], a=[[0, 0]]), r"^s\[0\]: holds booleans"),
    (dict(s=[[0, 1]], a=[["l", "r"]]), r"^a\[0\]: holds <U1 values"),
    (dict(s=[[0, [1, 2]]], a=[[0, 0]]), r"^s\[0\]: cannot be read as a sequence"),
    (dict(s=[[0, 1]], a=[[0, 0]], x=[[0, 2.5]]), r"^x\[0\]: entry 1 is 2\.5"),
    (dict(s=[[0, 1]], a=[[0, 0]], c=[[0.5]], p_c=0.9), r"^c\[0\]: entry 0 is 0\.5"),
    (dict(s="01", a=[[0, 0]]), r"^s: expected one sequence per trace"),
    (dict(s=[5], a=[[0]]), r"^s\[0\]: expected a 1-D sequence"),
    (dict(s=[[0, 2**64]], a=[[0, 0]]), r"^s\[0\]: holds object values"),
])
def test_from_lists_refuses_what_is_not_an_index(kw, pattern):
    with pytest.raises(InvalidDataError, match=pattern):
        Trajectories.from_lists(**kw)


def test_flat_constructor_refuses_floats_and_booleans():
    with pytest.raises(InvalidDataError, match=r"^s: entry 1 is 0\.5"):
        Trajectories(np.array([0, 0.5]), np.array([0, 0]), np.array([0, 2]))
    with pytest.raises(InvalidDataError, match=r"^a: holds booleans"):
        Trajectories(np.array([0, 1]), np.array([True, False]), np.array([0, 2]))


# ---------------------------------------------------------------------- .npz models
def _npz_cases(tmp_path: Path, m: AgentMarkovModel) -> dict:
    good = Path(m.save(tmp_path / "good.npz")).read_bytes()
    flipped = bytearray(good)
    flipped[120] ^= 0xFF
    base = dict(b_x=m.b_x, T_x=m.T_x, T_s=m.T_s, pi=m.pi)
    return {
        "truncated": (good[: len(good) // 2], InvalidDataError, "not a readable .npz"),
        "random bytes": (b"\x00\x01junk" * 20, InvalidDataError, r"not an \.npz model file"),
        "empty": (b"", InvalidDataError, r"not an \.npz model file"),
        "pickle": (b"\x80\x04\x95\x05", InvalidDataError, r"not an \.npz model file"),
        "bad crc": (bytes(flipped), InvalidDataError, r"array 'b_x' cannot be read|not a read"),
        "missing pi": ({k: v for k, v in base.items() if k != "pi"}, InvalidDataError,
                       r"array 'pi' is missing"),
        "strings": ({**base, "b_x": np.array(["a", "b"])}, InvalidDataError,
                    r"array 'b_x' has dtype <U1"),
        "objects": ({**base, "T_s": np.array([{}, 1], dtype=object)}, InvalidDataError,
                    r"array 'T_s' holds Python objects"),
        "booleans": ({**base, "b_x": np.array([True, False])}, InvalidDataError,
                     r"array 'b_x' has dtype bool"),
        "row sums": ({**base, "b_x": np.array([0.5, 0.6])}, InvalidModelError,
                     r"b_x: row \(\) sums to 1\.1"),
        "wrong shape": ({**base, "pi": m.pi[:, :2]}, InvalidModelError, r"pi: expected shape"),
        "single array": ("npy", InvalidDataError, r"single \.npy array"),
    }


NPZ_CASES = ["truncated", "random bytes", "empty", "pickle", "bad crc", "missing pi", "strings",
             "objects", "booleans", "row sums", "wrong shape", "single array"]


@pytest.mark.parametrize("case", NPZ_CASES)
def test_bad_model_files_name_the_file_and_array(tmp_path, case):
    m = _model()
    content, error, pattern = _npz_cases(tmp_path, m)[case]
    path = tmp_path / "model.npz"
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content == "npy":
        with open(path, "wb") as fh:
            np.save(fh, m.b_x)
    else:
        with open(path, "wb") as fh:
            np.savez(fh, **content)
    with pytest.raises(error, match=rf"model\.npz: .*({pattern})"):
        AgentMarkovModel.load(path)


def test_model_round_trip_still_exact(tmp_path):
    m = _model()
    back = AgentMarkovModel.load(m.save(tmp_path / "m.npz"))
    for name in ("b_x", "T_x", "T_s", "pi"):
        np.testing.assert_array_equal(getattr(back, name), getattr(m, name))
    assert back.b_s is None


# ---------------------------------------------------------------------- SVI streaming
def _lw():
    from adacorl.domains.line_world import LineWorld

    return LineWorld()


def _svi():
    return StochasticAMMLearner(n_latent=2, batch_size=3, n_epochs=1, random_state=0)


@pytest.mark.parametrize("content,pattern", [
    (lambda good: good[:-30], r"not a readable Parquet file"),
    (lambda good: b"PAR1" + b"\x00" * 100 + b"PAR1", r"not a readable Parquet file"),
    (lambda good: b"PAR1" + os.urandom(200), r"not a readable Parquet file"),
])
def test_svi_corrupt_parquet_names_the_file(tmp_path, content, pattern):
    good = Path(_lw().generate(6, seed=0).to_parquet(tmp_path / "g.parquet")).read_bytes()
    path = tmp_path / "stream.parquet"
    path.write_bytes(content(good))
    with pytest.raises(InvalidDataError, match=rf"stream\.parquet.*{pattern}"):
        _svi().fit(path, _lw().T_s)


def test_svi_damaged_row_group_names_the_file(tmp_path):
    lw = _lw()
    path = lw.generate(6, seed=0).to_parquet(tmp_path / "g.parquet")
    raw = bytearray(Path(path).read_bytes())
    for i in range(8, 120):  # the first row group's pages; the footer stays intact
        raw[i] ^= 0x5A
    Path(path).write_bytes(bytes(raw))
    with pytest.raises(InvalidDataError, match=r"g\.parquet"):
        _svi().fit(path, lw.T_s)


def test_svi_bad_value_in_a_later_batch_names_its_row_in_the_file(tmp_path):
    lw = _lw()
    table = lw.generate(10, seed=0).to_table()
    s = table.column("s").to_pylist()
    s[7][2] = 0.5
    path = tmp_path / "late.parquet"
    pq.write_table(table.set_column(0, "s", pa.array(s)), path, row_group_size=4)
    with pytest.raises(InvalidDataError, match=r"late\.parquet: column 's': row 7, step 2 is 0\.5"):
        _svi().fit(path, lw.T_s)


def test_svi_foreign_parquet_names_the_missing_column(tmp_path):
    pq.write_table(pa.table({"q": [1, 2]}), tmp_path / "foreign.parquet")
    with pytest.raises(InvalidDataError, match=r"foreign\.parquet: column 's' is missing"):
        _svi().fit(tmp_path / "foreign.parquet", _lw().T_s)


# ---------------------------------------------------------------------- episode records
def _episode_file(tmp_path, edit) -> Path:
    table = pq.read_table(save_records([_record(), _record(2)], tmp_path / "ok.parquet"))
    table = edit(table)
    path = tmp_path / "episodes.parquet"
    pq.write_table(table, path)
    return path


def _meta(value: bytes):
    return lambda t: t.replace_schema_metadata({b"adacorl.episodes": value})


def _set(col, values, type=None):  # noqa: A002
    return lambda t: t.set_column(t.column_names.index(col), col, pa.array(values, type=type))


def _metas(edit):
    def f(t):
        metas = json.loads(t.schema.metadata[b"adacorl.episodes"])
        return t.replace_schema_metadata({b"adacorl.episodes": json.dumps(edit(metas)).encode()})
    return f


N_ROWS = 4 + 3  # two episodes of 3 and 2 steps
RECORD_CASES = {
    "metadata not JSON": (_meta(b"{not json"), r"metadata .adacorl.episodes. is not JSON"),
    "metadata not a list": (_meta(b'{"a": 1}'), r"episode metadata is \{'a': 1\}"),
    "metadata empty list": (_meta(b"[]"), r"episode metadata is \[\]"),
    "episode not an object": (_metas(lambda m: [m[0], 5]), r"episode 1: the episode metadata is int"),
    "total_reward missing": (_metas(lambda m: [{k: v for k, v in m[0].items()
                                                 if k != "total_reward"}, m[1]]),
                             r"episode 0: the episode metadata lacks 'total_reward'"),
    "done not a bool": (_metas(lambda m: [m[0], {**m[1], "done": "yes"}]),
                        r"episode 1: the episode metadata 'done' is 'yes'"),
    "null human": (_set("human", [None] + [0] * (N_ROWS - 1), pa.int32()),
                   r"episode 0: column 'human', row 0: is null"),
    "string reward": (_set("reward", ["x"] * N_ROWS), r"column 'reward' has type string"),
    "float human": (_set("human", [0.5] * N_ROWS), r"column 'human': row 0 is 0\.5"),
    "null mid-episode": (_set("trials", [1, None, 1, None, 1, 1, None], pa.int64()),
                         r"episode 0: column 'trials', row 1: is null"),
    "ragged belief": (_set("belief", [[0.5, 0.5]] * 6 + [[1.0]]),
                      r"episode 1: column 'belief', row 2: 1 entries"),
    "episode out of range": (_set("episode", [0] * 4 + [7] * 3, pa.int32()),
                             r"column 'episode': row 4 is 7"),
    "episode missing": (_set("episode", [0] * N_ROWS, pa.int32()),
                        r"column 'episode' has no rows for episode 1"),
    "column missing": (lambda t: t.drop(["gap"]), r"episode 0: column 'gap' is missing"),
    "not episodes": (lambda t: pa.table({"x": [1]}), r"not an adacorl episode file"),
}


@pytest.mark.parametrize("case", list(RECORD_CASES))
def test_bad_episode_records_name_the_file_and_column(tmp_path, case):
    edit, pattern = RECORD_CASES[case]
    path = _episode_file(tmp_path, edit)
    with pytest.raises(InvalidDataError, match=rf"episodes\.parquet.*{pattern}"):
        load_records(path)


def test_random_bytes_as_episode_file(tmp_path):
    path = tmp_path / "junk.parquet"
    path.write_bytes(b"PAR1" + os.urandom(100))
    with pytest.raises(InvalidDataError, match=r"junk\.parquet: not a readable Parquet file"):
        load_records(path)


def test_save_records_refuses_what_is_not_a_record(tmp_path):
    with pytest.raises(InvalidDataError, match=r"records\[1\]: expected an EpisodeRecord"):
        save_records([_record(), {"reward": 1}], tmp_path / "r.parquet")
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------- writers
def _no_files(folder: Path, keep=()) -> None:
    left = sorted(p.name for p in folder.iterdir() if p.name not in keep)
    assert left == [], f"left behind: {left}"


WRITERS = {
    "model.save": (lambda p: _model().save(p), "numpy.savez"),
    "to_parquet": (lambda p: _traces().to_parquet(p), "pyarrow.parquet.write_table"),
    "save_records": (lambda p: save_records([_record()], p), "pyarrow.parquet.write_table"),
    "to_csv": (lambda p: _traces().to_csv(p), None),
    "atomic_write_json": (lambda p: atomic_write_json(p, {"a": 1}), None),
}


def _half_then(exc):
    def fake(*args, **kwargs):
        target = args[1] if len(args) > 1 and isinstance(args[1], (str, Path)) else args[0]
        if hasattr(target, "write"):
            target.write(b"PK\x03\x04 half a file")
        else:
            Path(target).write_bytes(b"half a file")
        raise exc
    return fake


@pytest.mark.parametrize("exc", [RuntimeError("disk full"), KeyboardInterrupt()],
                         ids=["error", "ctrl-c"])
@pytest.mark.parametrize("writer", list(WRITERS))
def test_a_failed_write_leaves_no_partial_file(tmp_path, monkeypatch, writer, exc):
    write, serializer = WRITERS[writer]
    target = tmp_path / "out.file"
    target.write_text("the previous, complete version")
    if serializer is None:  # text writers: fail inside the file write
        import builtins

        real_open = builtins.open

        def failing_open(path, mode="r", *a, **k):
            fh = real_open(path, mode, *a, **k)
            if "w" in mode and ".tmp" in str(path):
                fh.write("half")
                fh.close()
                raise exc
            return fh

        monkeypatch.setattr(builtins, "open", failing_open)
    else:
        mod, name = serializer.rsplit(".", 1)
        import importlib

        monkeypatch.setattr(importlib.import_module(mod), name, _half_then(exc))
    with pytest.raises(type(exc)):
        write(target)
    monkeypatch.undo()
    assert target.read_text() == "the previous, complete version"
    _no_files(tmp_path, keep=("out.file",))


def test_write_parquet_stream_interrupted_midway_leaves_nothing(tmp_path):
    def chunks():
        yield _traces()
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_parquet_stream(tmp_path / "s.parquet", chunks())
    _no_files(tmp_path)


@pytest.mark.parametrize("writer", ["model.save", "to_parquet", "save_records", "to_csv"])
def test_writers_refuse_a_folder_or_a_path_under_a_file(tmp_path, writer):
    write = WRITERS[writer][0]
    (tmp_path / "folder").mkdir()
    with pytest.raises(InvalidConfigError, match=r"path: .*folder.* is a folder; give a file"):
        write(tmp_path / "folder")
    (tmp_path / "plain").write_text("x")
    with pytest.raises(InvalidConfigError, match=r"path: .*plain.* is a file, not a folder"):
        write(tmp_path / "plain" / "sub" / "f")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder", "plain"]


def test_atomic_write_refuses_a_non_path():
    with pytest.raises(InvalidConfigError, match=r"path: expected a file or folder path"):
        atomic_write(None, lambda tmp: None)


def test_check_output_dir(tmp_path):
    (tmp_path / "f").write_text("x")
    assert check_output_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # nothing is created
    with pytest.raises(InvalidConfigError, match=r"out: .*f' is a file, not a folder"):
        check_output_dir(tmp_path / "f")
    with pytest.raises(InvalidConfigError, match=r"out: .*cannot be created: .*f' is a file"):
        check_output_dir(tmp_path / "f" / "x")


# ---------------------------------------------------------------------- run folders
def test_unreadable_config_json_is_an_error_naming_it(tmp_path):
    from adacorl.experiments import closed_loop, table_6_1

    out = tmp_path / "run"
    out.mkdir()
    (out / "config.json").write_text('{"domain": "shared_wor')
    with pytest.raises(InvalidDataError, match=r"config\.json: not a readable JSON file"):
        closed_loop.run(closed_loop.Config(size="small"), out, slug="x", metric="m",
                        metric_name="m", thesis={}, verbose=0)
    with pytest.raises(InvalidDataError, match=r"config\.json: not a readable JSON file"):
        table_6_1.run(table_6_1.Config(), out=out, verbose=0)
    (out / "config.json").write_text("[1, 2]")
    with pytest.raises(InvalidDataError, match=r"config\.json: holds list"):
        table_6_1.run(table_6_1.Config(), out=out, verbose=0)
    assert sorted(p.name for p in out.iterdir()) == ["config.json"]


def test_run_functions_check_out_before_any_work(tmp_path, monkeypatch):
    from adacorl.experiments import _common, closed_loop, nonparametric, table_4_2, table_4_4

    def no_work(*a, **k):
        raise AssertionError("work started before the output folder was checked")

    monkeypatch.setattr(table_4_4, "run_trials", no_work)
    monkeypatch.setattr(nonparametric, "run_trials", no_work)
    monkeypatch.setattr(closed_loop, "learn_models", no_work)
    (tmp_path / "file").write_text("x")
    bad = tmp_path / "file"
    with pytest.raises(InvalidConfigError, match=r"^out: .*is a file"):
        table_4_4.run(n_trials=1, out=bad)
    with pytest.raises(InvalidConfigError, match=r"^out: .*is a file"):
        table_4_2.run(n_trials=1, out=bad)
    with pytest.raises(InvalidConfigError, match=r"^out: .*cannot be created"):
        closed_loop.run(closed_loop.Config(size="small"), bad / "sub", slug="x", metric="m",
                        metric_name="m", thesis={}, verbose=0)
    with pytest.raises(InvalidConfigError, match=r"^config: expected a closed_loop.Config"):
        closed_loop.run({"size": "small"}, tmp_path / "r", slug="x", metric="m",
                        metric_name="m", thesis={}, verbose=0)
    assert _common.cached_json(tmp_path / "none.json") is None


@pytest.mark.parametrize("raw", [b'{"reward": ', b"[1]", b'{"approach": "A"}', b"\xff\xfe"],
                         ids=["truncated", "not an object", "incomplete", "not utf-8"])
def test_a_damaged_cache_file_is_recomputed_with_a_warning(tmp_path, raw):
    from adacorl.experiments._common import cached_json

    path = tmp_path / "000.json"
    path.write_bytes(raw)
    with pytest.warns(RuntimeWarning, match=r"000\.json.*recomputing it"):
        assert cached_json(path, ("approach", "reward")) is None
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # warn=False: silent
        assert cached_json(path, ("approach", "reward"), warn=False) is None


def test_closed_loop_resume_recomputes_a_damaged_episode_and_model(tmp_path):
    from adacorl.experiments import table_5_1
    from adacorl.experiments.closed_loop import Config

    cfg = Config(size="small", approaches=("Hand-crafted",), n_models=1, n_train=4, n_test=2,
                 n_labelled=1, episodes=1, budget=None, max_trials=2, K=20, workers=1)
    out = tmp_path / "run"
    first = table_5_1.run(cfg, out=out, verbose=0)
    (out / "episodes" / "hand_crafted" / "000.json").write_text('{"approach": "Hand')
    (out / "models" / "hand_crafted.npz").write_bytes(b"PK\x03\x04 damaged")
    with pytest.warns(RuntimeWarning) as caught:
        again = table_5_1.run(cfg, out=out, verbose=0)
    said = " ".join(str(w.message) for w in caught)
    assert "000.json" in said and "hand_crafted.npz" in said
    assert again.rows == first.rows
    assert AgentMarkovModel.load(out / "models" / "hand_crafted.npz").n_latent > 0


def test_every_error_here_is_an_adacorl_value_error():
    for cls in (InvalidDataError, InvalidConfigError, InvalidModelError):
        assert issubclass(cls, AdacorlError) and issubclass(cls, ValueError)
