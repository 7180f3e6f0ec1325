"""Export to .pomdp / .pomdpx and our readers: round trips to identical tables (random
tabular models with hypothesis, the reference problems, a compiled robot POMDP), the size
guard, the CLI, and one test per bad input of the readers."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from adacorl.errors import InvalidConfigError, InvalidDataError
from adacorl.planning import rock_sample, tabular_pomdp, tag, tiger, value_iteration
from adacorl.planning.pomdp_io import (export_pomdp, model_tables, read_pomdp_tables,
                                       read_pomdpx_tables)

READERS = {"pomdp": read_pomdp_tables, "pomdpx": read_pomdpx_tables}


def same_tables(a, b):
    """Exactly equal tables (values compared bit for bit)."""
    assert a.sizes == b.sizes
    for x, y in ((a.T, b.T), (a.O, b.O)):
        x, y = sp.csr_array(x), sp.csr_array(y)
        x.sort_indices(), y.sort_indices()
        assert np.array_equal(x.indptr, y.indptr) and np.array_equal(x.indices, y.indices)
        assert np.array_equal(x.data, y.data)
    assert np.array_equal(a.R, b.R) and np.array_equal(a.b0, b.b0)
    assert a.discount == b.discount


def _rows(draw, n_rows, width):
    """Random probability rows with some exact zeros and awkward floats."""
    m = np.array(draw(st.lists(st.lists(st.floats(0, 1), min_size=width, max_size=width),
                               min_size=n_rows, max_size=n_rows)))
    m[m < 0.3] = 0.0
    m[np.arange(n_rows), draw(st.integers(0, width - 1))] += 1e-3  # no empty row
    return m / m.sum(axis=1, keepdims=True)


@st.composite
def tabular(draw):
    S, A, O = (draw(st.integers(1, n)) for n in (5, 3, 4))
    T = _rows(draw, S * A, S).reshape(S, A, S)
    Ob = _rows(draw, A * S, O).reshape(A, S, O)
    R = np.array(draw(st.lists(st.floats(-1e6, 1e6), min_size=S * A, max_size=S * A)))
    b0 = _rows(draw, 1, S)[0]
    gamma = draw(st.floats(0.01, 1.0))
    return tabular_pomdp(T, Ob, R.reshape(S, A), b0, gamma), (T, Ob, R.reshape(S, A), b0, gamma)


@settings(max_examples=40, deadline=None)
@given(tabular(), st.sampled_from(sorted(READERS)))
def test_random_tabular_models_round_trip_to_identical_tables(tmp_path_factory, mt, fmt):
    model, (T, Ob, R, b0, gamma) = mt
    S, A, O = Ob.shape[1], Ob.shape[0], Ob.shape[2]
    path = export_pomdp(model, tmp_path_factory.mktemp("x") / f"m.{fmt}")
    back = READERS[fmt](path)
    same_tables(back, model_tables(model))
    # ... which are the arrays the model was built from, bit for bit.
    assert np.array_equal(back.T.toarray().reshape(S, A, S), T)
    assert np.array_equal(back.O.toarray().reshape(A, S, O), Ob)
    assert np.array_equal(back.R, R) and np.array_equal(back.b0, b0) and back.discount == gamma
    # The model read back writes the same file again.
    assert back.to_model().to_pomdp() == model.to_pomdp()


@pytest.mark.parametrize("fmt", sorted(READERS))
@pytest.mark.parametrize("make", [tiger, tag, lambda: rock_sample(4, 3)], ids=["tiger", "tag", "rs43"])
def test_reference_problems_round_trip(tmp_path, make, fmt):
    m = make()
    tables = model_tables(m)
    same_tables(READERS[fmt](export_pomdp(m, tmp_path / f"m.{fmt}")), tables)
    # The tables are the model's: rows of the explicit part, terminal states absorbing.
    S, A, _ = tables.sizes
    rng = np.random.default_rng(0)
    for s in rng.integers(S, size=30):
        for a in range(A):
            row = tables.T[[int(s) * A + a]].toarray()[0]
            if m.is_terminal(int(s)):
                assert row[s] == 1.0 and tables.R[s, a] == 0.0
            else:
                nxt, p = m.transitions(int(s), a)
                dense = np.zeros(S)
                np.add.at(dense, nxt.astype(np.int64), p)
                assert np.array_equal(row, dense) and tables.R[s, a] == m.reward(int(s), a)
    # Value iteration on the model read back agrees with the original's.
    v0 = value_iteration(m, tolerance=1e-9).values
    v1 = value_iteration(tables.to_model(), tolerance=1e-9).values
    live = ~np.array([m.is_terminal(s) for s in range(S)])
    assert np.allclose(v0[live], v1[live], atol=1e-6)


def test_robot_pomdp_round_trips_with_its_latent_prior(tmp_path):
    from adacorl.domains.kitchen import SharedWorkspace
    from adacorl.robot.compile import compile as compile_robot

    k = SharedWorkspace.small(joints=(4, 3, 1), n_cups=2, pour_steps=2, refill_steps=1)
    m = compile_robot(k.task, k.hand_crafted())
    t = model_tables(m)
    assert t.sizes == (m.num_states, m.num_actions, m.num_observations)
    assert t.b0.sum() == pytest.approx(1.0)
    # b0 is the task's initial state times the latent prior b_x.
    K = m.num_hidden
    obs_part = np.flatnonzero(t.b0.reshape(-1, K).sum(axis=1))
    assert np.allclose(t.b0.reshape(-1, K)[obs_part].sum(axis=0), k.hand_crafted().b_x)
    same_tables(read_pomdp_tables(export_pomdp(m, tmp_path / "k.pomdp")), t)


def test_the_size_guard_refuses_before_writing(tmp_path):
    out = tmp_path / "rs.pomdpx"
    with pytest.raises(InvalidConfigError, match=r"max_bytes: .*at least .*over the limit of "
                       r"1\.0 MB \(1000000 bytes\); nothing was written"):
        export_pomdp(rock_sample(7, 8), out, max_bytes=1_000_000)
    assert not out.exists() and list(tmp_path.iterdir()) == []
    text = tiger().to_pomdp(max_bytes=None)
    with pytest.raises(InvalidConfigError, match=rf"\({len(text)} bytes\) as a file, over the "
                       rf"limit of .*\({len(text) - 1} bytes\)"):
        tiger().to_pomdp(max_bytes=len(text) - 1)
    assert tiger().to_pomdp(max_bytes=len(text)) == text
    with pytest.raises(InvalidConfigError, match="max_bytes: must be >= 0, got -1"):
        tiger().to_pomdpx(max_bytes=-1)


def test_models_without_tables_are_refused():
    from adacorl.planning import laser_tag

    with pytest.raises(ValueError, match="model: LaserTag does not bound its observations"):
        laser_tag().to_pomdpx()


def test_export_names_a_bad_format_or_path(tmp_path):
    with pytest.raises(InvalidConfigError, match="format: expected one of"):
        export_pomdp(tiger(), tmp_path / "a.pomdp", format="xml")
    with pytest.raises(InvalidConfigError, match=r"path: cannot tell the format.*a\.txt'"):
        export_pomdp(tiger(), str(tmp_path / "a.txt"))
    with pytest.raises(InvalidConfigError, match="model: expected a Pomdp, got int"):
        export_pomdp(3, tmp_path / "a.pomdp")


BAD_POMDP = [
    ("discount: 0.9\nstates: 2\nactions: 1\nobservations: 1\nT: 0 : * : 0 1\n", r":5: the wildcard"),
    ("discount: 0.9\nstates: 2\nactions: 1\nobservations: 1\nT: 0 : 0 : 7 1\n", r":5: unknown state '7'"),
    ("discount: 0.9\nstates: 2\nactions: 1\nobservations: 1\nT: 0 : 0 : 1 x\n", r":5: expected a number, got 'x'"),
    ("discount: 0.9\nstates: 2\nactions: 1\nobservations: 1\nT: 0 : 0\n1 0\n", r":6: expected 'key: value', got '1 0' \(matrix"),
    ("discount: 0.9\nstates: 2\nactions: 1\nobservations: 1\nT: 0 : 0 : 1\n", r":5: expected 'T: a : x : y"),
    ("discount: 0.9\nstates: 2\nactions: 1\nobservations: 1\nfoo: 1\n", r":5: unknown key 'foo'"),
    ("states: 2\nactions: 1\nobservations: 1\n", r"no 'discount:' line"),
    ("discount: 0.9\nstates: 2\nactions: 1\nobservations: 1\nstart: 1\n", r":5: 'start:' lists 1 probabilities for 2 states"),
    ("discount: 0.9\nvalues: cost\nstates: 2\nactions: 1\nobservations: 1\n", r":2: only 'values: reward'"),
]


@pytest.mark.parametrize("text,msg", BAD_POMDP)
def test_pomdp_reader_names_the_bad_line(tmp_path, text, msg):
    p = tmp_path / "bad.pomdp"
    p.write_text(text)
    with pytest.raises(InvalidDataError, match=msg):
        read_pomdp_tables(p)


def test_pomdpx_reader_refuses_what_it_cannot_read(tmp_path):
    good = tiger().to_pomdpx()
    cases = [
        (good.replace("</pomdpx>", ""), "not well-formed XML"),
        (good.replace("a0 s0 s0", "* s0 s0"), r"unknown action '\*' \(wildcards are not read\)"),
        (good.replace("<StateVar", '<StateVar vnamePrev="x0" vnameCurr="x1" fullyObs="true">'
                      "<NumValues>2</NumValues></StateVar><StateVar", 1),
         "only flat models .* 2 state variables"),
        (good.replace("<Parent>action state_0</Parent>", "<Parent>state_0</Parent>", 1),
         "StateTransitionFunction: expected Var state_1 given action state_0"),
    ]
    for text, msg in cases:
        p = tmp_path / "bad.pomdpx"
        p.write_text(text)
        with pytest.raises(InvalidDataError, match=msg):
            read_pomdpx_tables(p)
    with pytest.raises(InvalidDataError, match="cannot be read"):
        read_pomdpx_tables(tmp_path / "missing.pomdpx")


def test_unnormalised_files_are_refused_by_the_model_check(tmp_path):
    p = tmp_path / "u.pomdp"
    p.write_text("discount: 0.9\nstates: 1\nactions: 1\nobservations: 1\n"
                 "T: 0 : 0 : 0 0.5\nO: 0 : 0 : 0 1\n")
    t = read_pomdp_tables(p)
    with pytest.raises(ValueError, match="T: row 0 sums to 0.5"):
        t.to_model()


def test_cli_export_pomdp(tmp_path, capsys):
    from adacorl.cli import app

    out = tmp_path / "tiger.pomdpx"
    with pytest.raises(SystemExit) as e:
        app(["export-pomdp", "tiger", "--out", str(out)])
    assert e.value.code == 0
    same_tables(read_pomdpx_tables(out), model_tables(tiger()))
    assert "3 states" in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:
        app(["export-pomdp", "rock_sample:7,8", "--out", str(tmp_path / "rs.pomdp"),
             "--max-bytes", "1000"])
    assert e.value.code == 2
    assert "error: --max-bytes: " in capsys.readouterr().err and not (tmp_path / "rs.pomdp").exists()
    with pytest.raises(SystemExit) as e:
        app(["export-pomdp", "chess", "--out", str(tmp_path / "c.pomdp")])
    assert e.value.code == 2
    assert "model: unknown model 'chess'" in capsys.readouterr().err
