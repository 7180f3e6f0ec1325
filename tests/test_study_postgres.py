"""The study's PostgreSQL path against a real server this test starts (the system's
PostgreSQL; `make test` installs Debian's `postgresql` where missing): migrations, a whole
session committed, resuming from the database, and the Dask planners (a local cluster of
2 workers) with the web tier over PostgreSQL."""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient

from adacorl.study import load_study
from adacorl.study.db import SCHEMA_VERSION, open_database
from adacorl.study.server import build

from _study_helpers import play, tiny_toml
from _study_postgres import Postgres, pg_bin
from _study_server_proc import free_port


@pytest.fixture(scope="module")
def pg():
    if pg_bin() is None:
        pytest.skip("PostgreSQL is not installed and could not be: install the system "
                    "package 'postgresql' (make postgres)")
    server = Postgres(free_port()).start()
    try:
        yield server
    finally:
        server.stop()


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    return load_study(tiny_toml(tmp_path_factory.mktemp("st") / "s.toml"))


def _play_one(app) -> str:
    c = TestClient(app)
    token = c.get("/join", follow_redirects=False).headers["location"].rsplit("/", 1)[1]
    with c.websocket_connect(f"/ws/{token}") as ws:
        seen = play(ws)
    assert seen[-1]["kind"] == "done"
    return token


def _check(db, token) -> None:
    sess = db.session(token)
    assert sess.status == "done"
    eps = [e for e in db.table("episodes") if e.session_id == sess.id]
    assert len(eps) == 3
    for e in eps:
        ts = [s.step for s in db.steps_of(e.id)]
        assert ts == list(range(len(ts))) and ts
    assert sum(r.kind == "likert" and r.session_id == sess.id
               for r in db.table("responses")) == 18


def test_postgres_session_migrations_and_reopen(pg, study):
    db = open_database(pg.url)
    assert db.engine.dialect.name == "postgresql"
    assert db.migrate() == SCHEMA_VERSION  # idempotent
    app, server = build(study, pg.url, admin_secret="x")
    token = _play_one(app)
    _check(server.db, token)
    again = open_database(pg.url)  # a restart finds everything
    _check(again, token)


def test_dask_planners_over_postgres(pg, study):
    app, server = build(study, pg.url, planners="local:2", admin_secret="x")
    try:
        assert len(server.planners.workers()) == 2
        token = _play_one(app)
        _check(server.db, token)
        # The games ran on the cluster's workers, not in this (the web tier's) process.
        import os

        pids = server.planners.pids
        assert pids and pids <= server.planners.worker_pids() and os.getpid() not in pids
    finally:
        server.planners.close()
