"""The study server over its websocket (in process): a whole session committed, resuming
after a reconnect and after a new server on the same database, hostile messages refused
without effect, capacity, the admin secret, export loadable by `adacorl learn`."""

from __future__ import annotations

import json
import time

import pytest
from fastapi.testclient import TestClient

from adacorl.study import load_study
from adacorl.study.db import open_database
from adacorl.study.server import build

from _study_helpers import LIKERT, answer, play, tiny_toml


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    return load_study(tiny_toml(tmp_path_factory.mktemp("st") / "s.toml"))


def _client(study, db, **kw):
    app, server = build(study, str(db), admin_secret="sesame", **kw)
    return TestClient(app), server


def _join(c) -> str:
    r = c.get("/join", follow_redirects=False)
    assert r.status_code == 303
    return r.headers["location"].rsplit("/", 1)[1]


def _counts(db):
    return {t: len(db.table(t)) for t in ("sessions", "episodes", "steps", "responses")}


def test_whole_session_is_committed_and_exported(study, tmp_path):
    from adacorl.amm.data import read_traces
    from adacorl.sim import load_records
    from adacorl.study.export import export

    c, server = _client(study, tmp_path / "db.sqlite")
    token = _join(c)
    assert len(token) >= 32
    headers = c.get(f"/s/{token}").headers
    assert "default-src 'self'" in headers["content-security-policy"]
    assert headers["x-frame-options"] == "DENY"
    with c.websocket_connect(f"/ws/{token}") as ws:
        seen = play(ws)
    assert seen[-1]["kind"] == "done"
    db = server.db
    sess = db.session(token)
    assert sess.status == "done" and sess.finished_at is not None
    eps = db.table("episodes")
    assert [e.repetition for e in eps] == [-1, 0, 0] and all(e.ended_at for e in eps)
    for e in eps:  # steps 0..n-1 once each, chained state to state
        st = db.steps_of(e.id)
        assert [s.step for s in st] == list(range(len(st)))
        assert len(st) == (2 if e.repetition < 0 else 4) or st[-1].terminal
        init = json.loads(e.initial_json)
        prev = tuple(init)
        for s in st:
            assert (s.human, s.robot, s.env) == prev
            prev = (s.next_human, s.next_robot, s.next_env)
            assert s.shown_at <= s.received_at <= s.committed_at
    resp = db.table("responses")
    likert = [r for r in resp if r.kind == "likert"]
    assert len(likert) == 18 and {r.condition for r in likert} == {"Silent", "Hand-crafted"}
    assert {r.item: json.loads(r.value) for r in likert if r.condition == "Silent"} == LIKERT
    paths = export(db, study, tmp_path / "out")
    recs = load_records(paths["episodes"])
    assert [r.steps for r in recs] == [len(db.steps_of(e.id)) for e in eps]
    assert recs[1].meta["condition"] == eps[1].condition
    tr = read_traces(paths["traces"])
    assert tr.n_traces == 3 and tr.s.size == sum(r.steps for r in recs)
    # `adacorl learn` fits the human model from the study's traces.
    from typer.testing import CliRunner

    from adacorl.cli import app

    res = CliRunner().invoke(app, ["learn", paths["traces"], "--latent", "2", "--quiet",
                                   "-o", str(tmp_path / "learn")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "learn" / "model.npz").is_file()


def _to_episode(ws) -> dict:
    ws.send_text(json.dumps({"type": "hello", "stage": 0}))
    while True:
        msg = json.loads(ws.receive_text())
        if msg["type"] == "state":
            return msg
        reply = answer(msg)
        if reply is not None:
            ws.send_text(json.dumps(reply))


def _move(ws, state, action="up") -> dict:
    ws.send_text(json.dumps({"type": "move", "stage": state["stage"], "t": state["t"],
                             "action": action, "said": None}))
    return json.loads(ws.receive_text())


def test_reconnect_and_new_server_resume_the_same_step(study, tmp_path):
    db_path = tmp_path / "db.sqlite"
    c, server = _client(study, db_path)
    token = _join(c)
    with c.websocket_connect(f"/ws/{token}") as ws:
        s0 = _to_episode(ws)
        s1 = _move(ws, s0)
        assert s1["t"] == s0["t"] + 1
    with c.websocket_connect(f"/ws/{token}") as ws:  # a reload: same step
        s1b = _to_episode(ws)
        assert (s1b["stage"], s1b["t"], s1b["human"]) == (s1["stage"], s1["t"], s1["human"])
    # A new server (a restart) on the same database resumes from what was committed.
    c2, server2 = _client(study, db_path)
    with c2.websocket_connect(f"/ws/{token}") as ws:
        s1c = _to_episode(ws)
        assert (s1c["stage"], s1c["t"], s1c["human"], s1c["arm"]) == \
            (s1["stage"], s1["t"], s1["human"], s1["arm"])
        s2 = _move(ws, s1c)
        assert s2["type"] in ("state", "stage")
    ep = server2.db.table("episodes")[0]
    assert [s.step for s in server2.db.steps_of(ep.id)] == [0, 1]


HOSTILE = [
    ("{not json", "malformed JSON"),
    ("x" * 100_000, "oversized message"),
    ("[1, 2]", "not an object"),
    (json.dumps({"type": "move", "stage": 2, "t": 0, "action": "fly", "said": None}),
     "bad action"),
    (json.dumps({"type": "move", "stage": 2, "t": 0, "action": "up", "said": None,
                 "token": "someone-else"}), "unknown field"),
    (json.dumps({"type": "move", "stage": 2, "t": 0, "action": "up", "said": NaN_})
     if (NaN_ := float("nan")) else "", "bad number"),
    (json.dumps({"type": "likert", "stage": 2, "answers": LIKERT}), "out-of-order likert"),
    (json.dumps({"type": "consent", "stage": 0, "agree": True}), "replayed stage"),
    (json.dumps({"type": "move", "stage": 2, "t": 0, "action": "up", "said": 99}), "bad said"),
]


def test_hostile_messages_are_refused_without_effect(study, tmp_path):
    c, server = _client(study, tmp_path / "db.sqlite")
    token, other = _join(c), _join(c)
    with c.websocket_connect(f"/ws/{token}") as ws:
        s0 = _to_episode(ws)
        s1 = _move(ws, s0)
        before = _counts(server.db)
        stage_before = server.db.session(token).stage
        hostile = HOSTILE + [
            (json.dumps({"type": "move", "stage": s1["stage"], "t": 0, "action": "up",
                         "said": None}), "replayed step"),
            (json.dumps({"type": "move", "stage": s1["stage"], "t": 7, "action": "up",
                         "said": None}), "out-of-order step")]
        for text, reason in hostile:
            ws.send_text(text)
            msg = json.loads(ws.receive_text())
            assert msg == {"type": "refused", "reason": reason}, text[:80]
        ws.send_bytes(b"\x00" * 10)
        assert json.loads(ws.receive_text())["type"] == "refused"
        assert _counts(server.db) == before
        assert server.db.session(token).stage == stage_before
        s2 = _move(ws, s1)  # the game goes on at the right step (here its last)
        assert s2["type"] == "stage" and s2["stage"] == s1["stage"] + 1
        ep = server.db.table("episodes")[0]
        assert [s.step for s in server.db.steps_of(ep.id)] == [0, 1]
    # Another participant's session was never touched; the refusals were logged without
    # their content.
    assert server.db.session(other).stage == 0
    ev = server.db.table("events")
    assert len(ev) == len(hostile) + 1 and all(e.kind == "refused" for e in ev)
    assert not any("someone-else" in e.detail or "x" * 50 in e.detail for e in ev)


def test_unknown_token_admin_secret_and_capacity(study, tmp_path):
    c, server = _client(study, tmp_path / "db.sqlite", capacity=1)
    assert c.get("/s/not-a-token").status_code == 404
    from starlette.websockets import WebSocketDisconnect

    with pytest.raises(WebSocketDisconnect):
        with c.websocket_connect("/ws/not-a-token") as ws:
            ws.receive_text()
    assert c.get("/admin").status_code == 403
    assert c.get("/admin?key=wrong").status_code == 403
    _join(c)
    full = c.get("/join", follow_redirects=False)
    assert full.status_code == 503 and "come back later" in full.text.lower()
    ok = c.get("/admin?key=sesame")
    assert ok.status_code == 200 and "capacity 1" in ok.text


def test_least_filled_cell_ignores_abandoned_sessions(study, tmp_path):
    db = open_database(str(tmp_path / "db.sqlite"))
    sid = db.study_id(study.name, study.digest)
    db.new_session(sid, "a" * 32, 0, ["Silent", "Hand-crafted"])
    assert db.cell_counts(sid, 2, 3600) == [1, 0]
    old = time.time() - 7200
    db.run(lambda conn: conn.execute(
        __import__("adacorl.study.db", fromlist=["sessions"]).sessions.update().values(
            last_seen=old)))
    assert db.cell_counts(sid, 2, 3600) == [0, 0]  # abandoned: its cell is free again


def test_a_changed_study_is_refused_on_the_same_database(study, tmp_path):
    from dataclasses import replace

    from adacorl.errors import InvalidConfigError

    db = open_database(str(tmp_path / "db.sqlite"))
    db.study_id(study.name, study.digest)
    with pytest.raises(InvalidConfigError, match="other settings"):
        db.study_id(study.name, replace(study, _digest="different").digest)


def test_handover_study_and_its_tables(tmp_path):
    """The handover task (Ch. 5): conditions differ by the robot's human model (the
    hand-crafted one and an AMM file); analyze gives Tables 5.4/5.5 with handovers."""
    import tomli_w

    from adacorl.study.analyze import analyze
    from adacorl.study.robots import kitchen_of

    p = tmp_path / "h.toml"
    base = {"study": {"name": "handover", "task": "handover", "size": "tiny",
                      "step_seconds": 0.05, "budget": 0.02, "max_steps": 3, "repetitions": 1,
                      "K": 50},
            "training": {"max_steps": 1},
            "conditions": [{"name": "Hand-crafted"},
                           {"name": "Learned", "model": "learned.npz"}]}
    p.write_text(tomli_w.dumps(base))
    st = load_study(p)
    kitchen_of(st).hand_crafted().save(tmp_path / "learned.npz")
    c, server = _client(st, tmp_path / "db.sqlite")
    for _ in range(2):
        with c.websocket_connect(f"/ws/{_join(c)}") as ws:
            assert play(ws)[-1]["kind"] == "done"
    a = analyze(server.db, st)
    assert a.participants == 2 and a.titles[0].startswith("Table 5.4")
    assert set(a.objective) == {"reward", "handovers"}
    rows = [r for r in server.db.table("episodes") if r.repetition >= 0]
    assert len(rows) == 4
    assert "Handovers" in a.text() and "<table>" in a.html()
    # The Likert medians are the scripted answers (the same for every participant).
    assert all(a.subjective[k][c_] == v for k, v in LIKERT.items()
               for c_ in ("Hand-crafted", "Learned"))


def test_analysis_tests_on_known_differences(study, tmp_path):
    """Friedman and Wilcoxon as scipy computes them on the per-participant means."""
    from scipy import stats

    from adacorl.study.analyze import _tests

    import numpy as np

    per = {"A": np.array([1.0, 2, 3, 4, 5, 6]), "B": np.array([2.0, 3, 4, 5, 6, 8]),
           "C": np.array([5.0, 6, 7, 9, 9, 12])}
    t = _tests(per, ["A", "B", "C"])
    chi2, p = stats.friedmanchisquare(per["A"], per["B"], per["C"])
    assert t["friedman"] == {"chi2": float(chi2), "p": float(p)} and chi2 == 12.0
    assert t["wilcoxon"]["C vs A"] == float(stats.wilcoxon(per["C"], per["A"]).pvalue)
    assert set(t["wilcoxon"]) == {"C vs A", "C vs B"}


def test_a_version_1_database_is_migrated(tmp_path):
    import sqlalchemy as sa

    from adacorl.study import db as dbm

    path = tmp_path / "old.sqlite"
    eng = sa.create_engine(f"sqlite:///{path}")
    with eng.begin() as conn:  # the schema as version 1 made it: steps without search_s
        dbm.schema_version.create(conn)
        conn.execute(dbm.schema_version.insert().values(version=1))
        dbm.meta.create_all(conn, tables=[t for t in dbm.meta.sorted_tables
                                          if t.name not in ("steps", "schema_version")])
        conn.execute(sa.text("CREATE TABLE steps (id INTEGER PRIMARY KEY, episode_id INTEGER, "
                             "step INTEGER)"))
    eng.dispose()
    d = open_database(str(path))
    cols = {c["name"] for c in sa.inspect(d.engine).get_columns("steps")}
    assert "search_s" in cols
    assert d.run(lambda c: c.execute(sa.select(dbm.schema_version.c.version)).scalar_one()) \
        == dbm.SCHEMA_VERSION == 2
    newer = tmp_path / "newer.sqlite"
    d2 = open_database(str(newer))
    d2.run(lambda c: c.execute(dbm.schema_version.update().values(version=99)))
    from adacorl.errors import InvalidConfigError

    with pytest.raises(InvalidConfigError, match="schema version 99 is newer"):
        open_database(str(newer))


def test_a_crash_between_the_last_step_and_the_episodes_end(study, tmp_path):
    """The last step committed, the server gone before the episode's end: the next page
    load ends the episode and goes on (nothing stuck, nothing doubled)."""
    from sqlalchemy.exc import OperationalError

    db_path = tmp_path / "db.sqlite"
    c, server = _client(study, db_path)
    token = _join(c)
    real = server.db.end_episode

    def crash(*a, **k):
        raise OperationalError("end_episode", {}, Exception("the server died here"))
    server.db.end_episode = crash
    with pytest.raises(Exception):
        with c.websocket_connect(f"/ws/{token}") as ws:
            s = _to_episode(ws)
            while True:  # the training trial's steps, the last one's end failing
                s = _move(ws, s)
    server.db.end_episode = real
    ep = server.db.table("episodes")[0]
    assert ep.ended_at is None and len(server.db.steps_of(ep.id)) == 2
    c2, server2 = _client(study, db_path)
    with c2.websocket_connect(f"/ws/{token}") as ws:
        ws.send_text(json.dumps({"type": "hello", "stage": 0}))
        page = json.loads(ws.receive_text())
        assert page["type"] == "stage" and page["stage"] == ep.stage + 1
    assert server2.db.table("episodes")[0].ended_at is not None
    assert len(server2.db.steps_of(ep.id)) == 2
