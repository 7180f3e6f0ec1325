"""The study in the system's Chromium (Playwright): a whole short session from consent to
the last page, then the database and the export; a server killed with SIGKILL in the middle
of an episode and restarted, the page reconnecting and resuming with no step lost or
doubled; a reload resuming too. Screenshots land in docs/img when STUDY_SCREENSHOTS=1."""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import pytest

from adacorl.study.db import open_database

from _study_helpers import tiny_toml
from _study_server_proc import ServerProc, free_port

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DOCS_IMG = Path(__file__).resolve().parents[1] / "docs" / "img"


@pytest.fixture()
def browser():
    assert CHROMIUM is not None, "the system's chromium is missing: `make test` installs it"
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        try:
            yield b
        finally:
            b.close()


def _shot(page, tmp_path, name):
    p = tmp_path / f"study-{name}.png"
    page.screenshot(path=str(p))
    if os.environ.get("STUDY_SCREENSHOTS") == "1":
        DOCS_IMG.mkdir(parents=True, exist_ok=True)
        shutil.copy(p, DOCS_IMG / p.name)


def _kind(page, kind, timeout=60_000):
    page.wait_for_selector(f"body[data-kind={kind}]", state="attached", timeout=timeout)


def _attr(page, name):
    v = page.get_attribute("body", f"data-{name}")
    return None if v is None else (int(v) if v.lstrip("-").isdigit() else v)


def _until(page, pred, timeout=60.0):
    """Poll the page's data attributes (the page's CSP forbids evaluating strings)."""
    end = time.time() + timeout
    while time.time() < end:
        if pred():
            return
        page.wait_for_timeout(50)
    raise AssertionError("the page did not get there in time")


def _questionnaire(page, tmp_path, shots):
    _kind(page, "likert")
    if shots:
        _shot(page, tmp_path, "likert")
    for i in range(1, 10):
        page.check(f"input[name=Q{i}][value='{(i % 7) + 1}']")
    page.click("#submit")


def _consent_and_demographics(page, tmp_path, shots):
    _kind(page, "consent")
    if shots:
        _shot(page, tmp_path, "consent")
    page.click("#agree")
    _kind(page, "demographics")
    page.fill("#d-age", "31")
    page.fill("#d-gender", "male")
    page.select_option("#d-robot_experience", "yes")
    page.click("#submit")


def _huge_frame_is_cut_off(srv, token, db):
    """Over the real server (uvicorn) a frame past its limit closes the socket, nothing
    else changes, and the page's next connection is served."""
    import json

    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    before = len(open_database(db).table("steps"))
    url = srv.url.replace("http://", "ws://") + f"/ws/{token}"
    with connect(url) as ws:
        ws.send("x" * 1_000_000)
        with pytest.raises(ConnectionClosed) as info:
            ws.recv(timeout=10)
        assert info.value.rcvd is not None and info.value.rcvd.code == 1009  # too big
    with connect(url) as ws:
        ws.send(json.dumps({"type": "hello", "stage": 0}))
        assert json.loads(ws.recv(timeout=10))["kind"] == "done"
    assert len(open_database(db).table("steps")) == before


def test_whole_session_in_chromium(browser, tmp_path):
    from adacorl.sim import load_records
    from adacorl.study import load_study
    from adacorl.study.export import export

    study = tiny_toml(tmp_path / "s.toml", step_seconds=0.1, max_steps=6)
    db = str(tmp_path / "db.sqlite")
    srv = ServerProc(study, db, free_port(), tmp_path / "server.log").start()
    try:
        page = browser.new_page(viewport={"width": 800, "height": 760})
        errors: list = []  # a CSP violation or a script error would land here
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(srv.url + "/join")
        _consent_and_demographics(page, tmp_path, True)
        _kind(page, "episode")
        _until(page, lambda: (_attr(page, "t") or 0) >= 1)
        page.keyboard.press("ArrowUp")
        _shot(page, tmp_path, "game")
        for _ in range(2):  # each condition: its one repetition, then the questionnaire
            _questionnaire(page, tmp_path, _ == 0)
        _kind(page, "open")
        page.fill("#o0", "the second robot talked to me")
        page.click("#submit")
        _kind(page, "done")
        assert "Thank you" in page.inner_text("#thanks")
        assert errors == []
        _shot(page, tmp_path, "done")
        _huge_frame_is_cut_off(srv, page.url.rsplit("/", 1)[1], db)
        admin = browser.new_page()
        admin.goto(srv.url + "/admin?key=sesame")
        assert "done: 1" in admin.inner_text("#progress")
        _shot(admin, tmp_path, "admin")
    finally:
        srv.stop()
    d = open_database(db)
    (sess,) = d.table("sessions")
    assert sess.status == "done"
    eps = d.table("episodes")
    assert len(eps) == 3 and all(e.ended_at is not None for e in eps)
    for e in eps:
        assert [s.step for s in d.steps_of(e.id)] == list(range(len(d.steps_of(e.id))))
    demo = {r.item: r.value for r in d.table("responses") if r.kind == "demographics"}
    assert demo == {"age": "31", "gender": '"male"', "robot_experience": '"yes"'}
    assert sum(r.kind == "likert" for r in d.table("responses")) == 18
    paths = export(d, load_study(study), tmp_path / "export")
    recs = load_records(paths["episodes"])
    assert sum(r.steps for r in recs) == len(d.table("steps"))


def _steps(db_path):
    d = open_database(db_path)
    return {e.id: [s.step for s in d.steps_of(e.id)] for e in d.table("episodes")}


def test_kill9_mid_episode_then_restart_and_reload_resume(browser, tmp_path):
    study = tiny_toml(tmp_path / "s.toml", step_seconds=0.1, max_steps=40)
    db = str(tmp_path / "db.sqlite")
    port = free_port()
    srv = ServerProc(study, db, port, tmp_path / "server.log").start()
    try:
        page = browser.new_page()
        page.goto(srv.url + "/join")
        _consent_and_demographics(page, tmp_path, False)
        _kind(page, "episode")  # the training trial (2 steps), then trial 1 (40 steps)
        _until(page, lambda: _attr(page, "stage") == 3 and (_attr(page, "t") or 0) >= 5)
        srv.kill9()
        t_killed = _attr(page, "t")
        _until(page, lambda: _attr(page, "connected") == "no", timeout=10)
        srv.start()
        _until(page, lambda: _attr(page, "t") >= t_killed + 3)
        t_before = _attr(page, "t")
        page.reload()
        _kind(page, "episode")
        _until(page, lambda: _attr(page, "t") is not None, timeout=30)
        assert _attr(page, "stage") == 3
        assert _attr(page, "t") >= t_before
        _until(page, lambda: _attr(page, "t") >= t_before + 2)
        page.close()
        time.sleep(0.3)
    finally:
        srv.stop()
    steps = _steps(db)
    for ep, ts in steps.items():  # none lost, none doubled
        assert ts == list(range(len(ts))), (ep, ts)
    assert max(len(ts) for ts in steps.values()) >= t_before + 2
