"""The Overcooked-AI human-human loader (issue 14) on hand-made games, and a small evaluation
run. No test needs the real data files: the fixture writes pickled DataFrames shaped like
the 2019 ones (pandas, the ``data`` extra, is needed to write and read them)."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest

from adacorl.amm import AMMLearner
from adacorl.amm.specs import PS1, compile_specs
from adacorl.datasets import overcooked as oc
from adacorl.errors import InvalidConfigError, InvalidDataError

CRAMPED = ("XXPXX", "O  2O", "X1  X", "XDXSX")
STRAIGHT = ("XXPXX", "O1 2S", "XXDXX")


def _player(pos, ori, held=None):
    p = {"position": list(pos), "orientation": list(ori)}
    if held:
        p["held_object"] = {"name": held, "position": list(pos)}
    return p


# ---------------------------------------------------------------------- encodings
def test_encoder_on_a_hand_made_two_step_game():
    states = [
        {"players": [_player((1, 1), (-1, 0)), _player((3, 1), (1, 0))], "objects": {}},
        {"players": [_player((1, 1), (-1, 0), "onion"), _player((3, 1), (1, 0))],
         "objects": {}},
    ]
    actions = [["INTERACT", [0, 0]], [[1, 0], [0, -1]]]
    s, a, x = oc.encode_game(STRAIGHT, states, actions, 0)
    # floor cells (1,1), (2,1), (3,1) are 0, 1, 2; west = 3, east = 2
    np.testing.assert_array_equal(s, [0 * 4 + 3, 0 * 4 + 3])
    np.testing.assert_array_equal(a, [5, 2])  # interact, east
    np.testing.assert_array_equal(x, [oc.GET_ONION, -1])
    s, a, x = oc.encode_game(STRAIGHT, states, actions, 0, held_object=True)
    np.testing.assert_array_equal(s, [(0 * 4 + 3) * 4 + 0, (0 * 4 + 3) * 4 + 1])
    s1, a1, x1 = oc.encode_game(STRAIGHT, states, actions, 1)
    np.testing.assert_array_equal(s1, [2 * 4 + 2, 2 * 4 + 2])
    np.testing.assert_array_equal(a1, [4, 0])  # stay, north
    np.testing.assert_array_equal(x1, [-1, -1])
    enc = oc.StateEncoder(STRAIGHT, held_object=True)
    assert enc.n_states == 3 * 4 * 4
    assert enc.decode(13) == ((1, 1), "west", "onion")
    assert oc.StateEncoder(CRAMPED).n_states == 6 * 4


def test_labels_come_from_the_future():
    held = [None, None, "onion", "onion", None, None, "dish", "soup", "soup", None, None]
    x = oc.subtask_labels(held)
    G, P, D, S_, V = oc.GET_ONION, oc.PUT_ONION, oc.GET_DISH, oc.GET_SOUP, oc.SERVE
    np.testing.assert_array_equal(x, [G, G, P, P, D, D, S_, V, V, -1, -1])
    # a dish put down on a counter (a hand-over) continues the get_dish segment
    np.testing.assert_array_equal(oc.subtask_labels([None, "dish", "dish", None, "soup", None]),
                                  [D, D, D, S_, V, -1])
    np.testing.assert_array_equal(oc.subtask_labels([None, None]), [-1, -1])
    with pytest.raises(InvalidDataError, match="step 0"):
        oc.subtask_labels(["onion", "dish"])
    with pytest.raises(InvalidDataError, match="tomato"):
        oc.subtask_labels([None, "tomato"])


def test_bad_game_data_names_the_step():
    st = {"players": [_player((0, 0), (1, 0)), _player((3, 1), (1, 0))]}
    with pytest.raises(InvalidDataError, match=r"step 0.*not a floor cell"):
        oc.encode_game(STRAIGHT, [st], [[[0, 0], [0, 0]]], 0)
    ok = {"players": [_player((1, 1), (1, 0)), _player((3, 1), (1, 0))]}
    with pytest.raises(InvalidDataError, match="unknown action"):
        oc.encode_game(STRAIGHT, [ok], [["JUMP", [0, 0]]], 0)
    with pytest.raises(InvalidDataError, match="orientation"):
        oc.encode_game(STRAIGHT, [{"players": [_player((1, 1), (1, 1)), ok["players"][1]]}],
                       [[[0, 0], [0, 0]]], 0)
    with pytest.raises(InvalidConfigError, match="player"):
        oc.encode_game(STRAIGHT, [ok], [[[0, 0], [0, 0]]], 2)
    assert oc.parse_action([0, 0]) == 4 and oc.parse_action("interact") == 5


def test_task_order_specs_compile_and_hold_for_the_labels():
    specs = oc.task_order_specs()
    assert all(isinstance(s, PS1) for s in specs)
    compiled = compile_specs(specs, 5, 24, 6)
    assert len(compiled.constraints) == 3 + 1 + 2 + 3 + 1
    # the order of every synthetic trace below respects them
    impossible = {s.i: set(s.targets) for s in specs}
    for held in _held_cycle(200, np.random.default_rng(0)):
        x = oc.subtask_labels(held)
        x = x[x >= 0]
        for t in np.flatnonzero(x[1:] != x[:-1]):
            assert x[t + 1] not in impossible[x[t]]


def test_estimate_T_s_smooths():
    from adacorl.amm.data import Trajectories

    d = Trajectories.from_lists([[0, 1, 1]], [[2, 0, 0]])
    T = oc.estimate_T_s(d, 3, 3, pseudocount=0.5)
    np.testing.assert_allclose(T.sum(axis=2), 1.0)
    np.testing.assert_allclose(T[0, 2], [0.5 / 2.5, 1.5 / 2.5, 0.5 / 2.5])
    np.testing.assert_allclose(T[2, 1], 1 / 3)
    with pytest.raises(InvalidConfigError, match="pseudocount"):
        oc.estimate_T_s(d, 3, 3, pseudocount=0)


# ---------------------------------------------------------------------- fixture files
def _held_cycle(n, rng):
    """Held objects of two players cooking in turn: nothing -> onion -> nothing -> dish ->
    soup -> nothing, each stage a few steps."""
    stages = [None, "onion", None, "dish", "soup"]
    out = []
    for _ in range(2):
        seq, k = [], int(rng.integers(5))
        while len(seq) < n:
            seq.extend([stages[k % 5]] * int(rng.integers(2, 6)))
            k += 1
        out.append(seq[:n])
    return out


def _game(grid, n, rng):
    cells = [(x, y) for y, r in enumerate(grid) for x, ch in enumerate(r) if ch in " 12"]
    dirs = [(0, -1), (0, 1), (1, 0), (-1, 0)]
    held = _held_cycle(n, rng)
    states, actions = [], []
    for t in range(n):
        players = [_player(cells[int(rng.integers(len(cells)))], dirs[int(rng.integers(4))],
                           held[p][t]) for p in range(2)]
        states.append(repr({"players": players, "objects": {}, "order_list": ["onion"]}))
        acts = [list(dirs[int(rng.integers(4))]) if rng.random() < 0.6 else
                ("INTERACT" if rng.random() < 0.5 else [0, 0]) for _ in range(2)]
        actions.append(repr(acts))
    return states, actions


def _frame(games, rng):
    import pandas as pd

    rows = []
    for name, grid, worker, rnd, n in games:
        states, actions = _game(grid, n, rng)
        for t in range(n):
            rows.append({"layout_name": name, "layout": repr(list(grid)), "state": states[t],
                         "joint_action": actions[t], "workerid_num": worker,
                         "round_num": float(rnd), "cur_gameloop": float(t), "reward": 0.0})
    return pd.DataFrame(rows).sample(frac=1.0, random_state=0)  # rows out of order


@pytest.fixture
def data_dir(tmp_path):
    pytest.importorskip("pandas")
    rng = np.random.default_rng(7)
    d = tmp_path / "human_data"
    d.mkdir()
    train = [("cramped_room", CRAMPED, w, 0, 40) for w in range(4)]
    train.append(("random0", oc_forced(), 9, 4, 30))  # the data's old name
    test = [("cramped_room", CRAMPED, w, 0, 36) for w in range(10, 12)]
    _frame(train, rng).to_pickle(d / "clean_train_trials.pickle")
    _frame(test, rng).to_pickle(d / "clean_test_trials.pickle")
    return d


def oc_forced():
    return ("XXXPX", "O X1P", "O2X X", "D X X", "XXXSX")


def test_loader_reads_caches_and_maps_old_names(data_dir, tmp_path):
    cache = tmp_path / "cache"
    lay = oc.load("cramped_room", "train", data_dir=data_dir, trust_data=True, cache_dir=cache)
    assert lay.split == "train" and lay.name == "cramped_room" and lay.grid == CRAMPED
    assert len(lay.traces) == 8 and lay.traces.n_steps == 8 * 40
    assert lay.games[:2] == ((0, 0, 0), (0, 0, 1))
    assert lay.n_states == 24 and lay.n_actions == 6 and lay.n_latent == 5
    lay.traces.check_against(lay.n_states, 6, 5)
    assert np.any(lay.traces.x >= 0) and np.any(lay.traces.x < 0)
    files = sorted(p.name for p in cache.iterdir())
    assert any(f.startswith("cramped_room-train-cell-") for f in files)
    assert any(f.startswith("forced_coordination-train-cell-") for f in files)
    again = oc.load("cramped_room", "train", data_dir=data_dir, trust_data=True, cache_dir=cache)  # cached
    np.testing.assert_array_equal(again.traces.s, lay.traces.s)
    np.testing.assert_array_equal(again.traces.x, lay.traces.x)
    assert again.games == lay.games
    forced = oc.load("random0", "train", data_dir=data_dir, trust_data=True, cache_dir=cache)
    assert forced.name == "forced_coordination" and len(forced.traces) == 2
    held = oc.load("cramped_room", "train", held_object=True, data_dir=data_dir, trust_data=True,
                   cache_dir=cache)
    assert held.n_states == 96
    np.testing.assert_array_equal(held.traces.s // 4, lay.traces.s)
    T_s = lay.T_s()
    np.testing.assert_allclose(T_s.sum(axis=2), 1.0)
    both = oc.load_layouts(("cramped_room", "random0"), "train", data_dir=data_dir, trust_data=True,
                           use_cache=False)
    assert list(both) == ["cramped_room", "forced_coordination"]


def test_damaged_cache_is_read_again(data_dir, tmp_path):
    cache = tmp_path / "cache"
    lay = oc.load("cramped_room", "test", data_dir=data_dir, trust_data=True, cache_dir=cache)
    (f,) = [p for p in cache.iterdir() if p.name.startswith("cramped_room-test")]
    f.write_bytes(b"PAR1 garbage")
    with pytest.warns(RuntimeWarning, match="reading the source again"):
        again = oc.load("cramped_room", "test", data_dir=data_dir, trust_data=True, cache_dir=cache)
    np.testing.assert_array_equal(again.traces.a, lay.traces.a)


def test_missing_files_say_how_to_get_them(tmp_path):
    with pytest.raises(InvalidDataError, match="pip install --no-deps overcooked-ai==1.1.0"):
        oc.load("cramped_room", data_dir=tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InvalidDataError, match=r"clean_train_trials\.pickle.*overcooked-ai"):
        oc.load("cramped_room", data_dir=tmp_path / "empty")
    with pytest.raises(InvalidConfigError, match="layout"):
        oc.load("kitchen_sink", data_dir=tmp_path)
    with pytest.raises(InvalidConfigError, match="split"):
        oc.load("cramped_room", "validation", data_dir=tmp_path)


def test_corrupt_files_are_named(tmp_path):
    pytest.importorskip("pandas")
    import pandas as pd

    d = tmp_path / "bad"
    d.mkdir()
    f = d / "clean_train_trials.pickle"
    f.write_bytes(b"\x80\x04 this is not a pickle")
    with pytest.raises(InvalidDataError, match=r"clean_train_trials\.pickle: cannot be read"):
        oc.load("cramped_room", data_dir=d, use_cache=False, trust_data=True)
    f.write_bytes(pickle.dumps([1, 2, 3]))
    with pytest.raises(InvalidDataError, match="holds a list"):
        oc.load("cramped_room", data_dir=d, use_cache=False, trust_data=True)
    pd.DataFrame({"layout_name": ["cramped_room"]}).to_pickle(f)
    with pytest.raises(InvalidDataError, match=r"lacks the column\(s\)"):
        oc.load("cramped_room", data_dir=d, use_cache=False, trust_data=True)
    df = _frame([("cramped_room", CRAMPED, 1, 0, 5)], np.random.default_rng(0))
    df.loc[df.index[0], "state"] = "{'players': [ broken"
    df.to_pickle(f)
    with pytest.raises(InvalidDataError, match=r"worker 1, round 0.*state: cannot be read"):
        oc.load("cramped_room", data_dir=d, use_cache=False, trust_data=True)
    df = _frame([("coordination_ring", CRAMPED, 1, 0, 5)], np.random.default_rng(0))
    df.to_pickle(f)
    with pytest.raises(InvalidDataError, match=r"no games of the layout\(s\) \['cramped_room'\]"):
        oc.load("cramped_room", data_dir=d, use_cache=False, trust_data=True)


# ---------------------------------------------------------------------- learners + evaluation
def test_learners_on_the_fixture(data_dir, tmp_path):
    lay = oc.load("cramped_room", data_dir=data_dir, trust_data=True, cache_dir=tmp_path / "c")
    learner = AMMLearner(5, constraints=lay.specs(), max_iter=5, random_state=0,
                         unlabelled_tail="infer").fit(lay.traces.keep_labels([0, 1]),
                                                      n_states=lay.n_states, n_actions=6)
    assert np.isfinite(learner.score(lay.traces, per_step=True))
    assert learner.predict(lay.traces, method="filter").shape == (lay.traces.n_steps,)


def test_small_evaluation_run_resumes(data_dir, tmp_path):
    from adacorl.experiments import overcooked as ex

    cfg = ex.Config(layouts=("cramped_room",), n_draws=2, max_iter=4, max_traces=4,
                    max_steps=30, data_dir=str(data_dir), cache_dir=str(tmp_path / "c"),
                    trust_data=True)
    out = tmp_path / "run"
    res = ex.run(cfg, out, verbose=0)
    for name in ("config.json", "overcooked.json", "overcooked.csv", "trials.csv",
                 "overcooked.md", "overcooked.png", "overcooked.svg"):
        assert (out / name).is_file(), name
    doc = json.loads((out / "overcooked.json").read_text())
    assert set(doc["summary"]["cramped_room"]) == set(ex.COLUMNS)
    s = res.summary["cramped_room"]
    assert s["BC"]["hamming"]["mean"] is None and s["Hybrid"]["hamming"]["n"] == 2
    assert all(-np.log(6) - 2 < s[c]["loglik"]["mean"] < 0 for c in ex.COLUMNS)
    assert set(res.goals()["cramped_room"]) == {"hybrid_near_sup", "hybrid_above_bc",
                                                 "specs_help_hamming"}
    n_records = len(list((out / "records").iterdir()))
    assert n_records == 2 + 3 * 2  # BC and Sup once, the others per draw
    again = ex.run(cfg, out, verbose=0)  # resumed: nothing refitted
    assert [r["fit_seconds"] for r in again.records] == [r["fit_seconds"] for r in res.records]
    with pytest.raises(InvalidConfigError, match="another configuration"):
        ex.run(ex.Config(layouts=("cramped_room",), n_draws=3, max_iter=4, max_traces=4,
                         max_steps=30, data_dir=str(data_dir), trust_data=True), out, verbose=0)
    with pytest.raises(InvalidConfigError, match="columns"):
        ex.Config(columns=("BC", "Oracle"))
    with pytest.raises(InvalidConfigError, match="labelled_fraction"):
        ex.Config(labelled_fraction=0)


def test_behaviour_cloning_is_smoothed_counts():
    from adacorl.amm.data import Trajectories
    from adacorl.experiments.overcooked import behaviour_cloning

    pi = behaviour_cloning(Trajectories.from_lists([[0, 0, 1]], [[1, 1, 0]]), 3, 2, rho=1.0)
    np.testing.assert_allclose(pi, [[1 / 4, 3 / 4], [2 / 3, 1 / 3], [1 / 2, 1 / 2]])


# ---------------------------------------------------------------------- untrusted pickles
def test_an_unknown_pickle_is_refused_before_it_is_unpickled(data_dir, tmp_path, monkeypatch):
    import hashlib

    import pandas as pd

    ran = []
    monkeypatch.setattr(pd, "read_pickle", lambda *a, **k: ran.append(a))
    with pytest.raises(InvalidDataError, match=r"clean_train_trials\.pickle: not the known 2019 "
                                               r"file \(its SHA-256 is [0-9a-f]{16}\.\.\., "
                                               r"overcooked-ai 1\.1\.0's 28659cfd09ee033d"
                                               r"\.\.\.\).*pass --trust-data"):
        oc.load("cramped_room", data_dir=data_dir, use_cache=False)
    assert ran == []  # nothing was unpickled
    monkeypatch.undo()
    # a file whose hash is the known one is read without being trusted by hand
    digest = hashlib.sha256((data_dir / "clean_train_trials.pickle").read_bytes()).hexdigest()
    monkeypatch.setitem(oc.KNOWN_SHA256, "clean_train_trials.pickle", digest)
    assert oc.load("cramped_room", data_dir=data_dir, use_cache=False).traces.n_traces > 0
    with pytest.raises(InvalidConfigError, match="trust_data: expected True or False"):
        oc.load("cramped_room", data_dir=data_dir, trust_data="yes")


def test_the_cli_names_its_options_as_typed(data_dir, tmp_path):
    from typer.testing import CliRunner

    from adacorl.cli import app

    run = CliRunner()
    base = ["evaluate", "overcooked", "--layouts", "cramped_room", "--out",
            str(tmp_path / "o"), "--quiet"]
    res = run.invoke(app, base + ["--data-dir", str(data_dir)])
    assert res.exit_code == 2 and "pass --trust-data" in res.output
    assert res.output.count("\n") == 1 and res.output.startswith("error: ")
    res = run.invoke(app, base + ["--data-dir", str(tmp_path / "nowhere")])
    assert res.exit_code == 2 and res.output.startswith("error: --data-dir: ")
    assert "point --data-dir (data_dir= from Python) at the folder" in res.output


def test_the_evaluation_on_two_processes_equals_the_serial_one(data_dir, tmp_path):
    from adacorl.experiments import overcooked as ex

    cfg = ex.Config(layouts=("cramped_room",), n_draws=2, max_iter=3, max_traces=3,
                    max_steps=20, columns=("BC", "Hybrid"), data_dir=str(data_dir),
                    cache_dir=str(tmp_path / "c"), trust_data=True)
    serial = ex.run(cfg, tmp_path / "a", verbose=0)
    pooled = ex.run(cfg, tmp_path / "b", verbose=0, workers=2)

    def strip(recs):
        return [{k: v for k, v in r.items() if k != "fit_seconds"} for r in recs]

    # Equal record by record; a float may differ in its last bits (the ELBO's sums run on
    # another number of threads in a worker process), so floats are compared to 1e-12.
    a, b = strip(pooled.records), strip(serial.records)
    assert len(b) == 3 and len(a) == len(b)
    for ra, rb in zip(a, b):
        assert ra.keys() == rb.keys()
        for k in ra:
            if isinstance(rb[k], float):
                assert ra[k] == pytest.approx(rb[k], rel=1e-12, abs=0), k
            else:
                assert ra[k] == rb[k], k
