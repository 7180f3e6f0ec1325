"""The study's web server (FastAPI / Starlette over uvicorn): the server owns every state,
the page only shows it and sends the person's inputs over a websocket.

Routes: ``/`` and ``/join`` (a new participant: an unguessable token, a cell of the
balanced Latin square, then ``/s/TOKEN``; past capacity a "come back later" page),
``/s/TOKEN`` (the page), ``/ws/TOKEN`` (its websocket), ``/admin?key=SECRET`` (progress),
``/static/...``.

Each answer the page sends is committed before the server shows the next page; each step
is committed before the next step's state is sent. The robot plans the coming step in a
worker while the person plays the current one, so the page does not wait on the planner.
A reconnect (a reload, a dropped network, a restarted server) finds the session's stage
and step in the database and resumes there.
"""

from __future__ import annotations

import asyncio
import hmac
import json
import logging
import secrets
import time
from dataclasses import dataclass, field
from pathlib import Path

from fastapi import Request, WebSocket

from .assign import balanced_latin_square, least_filled
from .db import Database
from .protocol import MAX_BYTES, Refused, check_answers, parse
from .robots import HUMAN_ACTIONS, derive_seed, layout_of
from .stages import Stage, stages_of
from .studyfile import DEMOGRAPHICS, Study
from .view import message_text, state_view

__all__ = ["StudyServer", "create_app"]

log = logging.getLogger("adacorl.study")
STATIC = Path(__file__).parent / "static"
#: The page loads only its own script and style and talks only to its own server.
PAGE_HEADERS = {"Cache-Control": "no-store", "X-Frame-Options": "DENY",
                "Referrer-Policy": "no-referrer",
                "Content-Security-Policy": "default-src 'self'; connect-src 'self'; "
                                           "frame-ancestors 'none'"}


@dataclass
class LiveGame:
    game: object
    episode_id: int
    stage: int
    t: int
    plan: asyncio.Task | None = None
    shown_at: float = 0.0
    terminal: bool = False  # the last committed step ended the task


@dataclass
class _Live:
    """A session's in-memory side (rebuilt from the database when missing)."""

    lock: asyncio.Lock = field(default_factory=asyncio.Lock)
    game: LiveGame | None = None
    socket: object = None
    shown_at: float = 0.0
    last_active: float = 0.0
    done: bool = False  # at the last page: no longer needs a robot


class StudyServer:
    def __init__(self, study: Study, db: Database, planners, *, admin_secret: str,
                 capacity: int):
        self.study, self.db, self.planners = study, db, planners
        self.admin_secret = admin_secret
        self.capacity = capacity
        self.study_id = db.study_id(study.name, study.digest)
        self.orders = [[study.conditions[i].name for i in row]
                       for row in balanced_latin_square(len(study.conditions))]
        self.layout = layout_of(study).to_dict()
        self.live: dict[int, _Live] = {}
        self.refused = 0
        from .robots import world_task_of

        self._world_task = world_task_of(study)

    # ------------------------------------------------------------------ helpers
    async def _db(self, fn, *args):
        return await asyncio.get_running_loop().run_in_executor(None, fn, *args)

    def active(self) -> int:
        """Sessions live now: an open page or a step within the last two minutes."""
        t = time.time()
        return sum(1 for lv in self.live.values() if not lv.done and (
            lv.socket is not None or t - lv.last_active < 120))

    async def join(self) -> str | None:
        """A new session's token, or None past capacity."""
        if self.active() >= self.capacity:
            return None
        counts = await self._db(self.db.cell_counts, self.study_id, len(self.orders),
                                self.study.abandon_minutes * 60)
        cell = least_filled(counts)
        token = secrets.token_urlsafe(24)
        sid = await self._db(self.db.new_session, self.study_id, token, cell,
                             self.orders[cell])
        self.live[sid] = _Live(last_active=time.time())
        log.info("session %s: joined, cell %d", token, cell)
        return token

    def stages(self, row) -> list[Stage]:
        return stages_of(self.study, json.loads(row.order_json))

    # ------------------------------------------------------------------ pages
    def _page(self, row, stage: int) -> dict:
        st = self.stages(row)[stage]
        msg: dict = {"type": "stage", "stage": stage, "kind": st.kind,
                     "of": len(self.stages(row))}
        if st.kind == "consent":
            msg["text"] = self.study.consent
        elif st.kind == "demographics":
            msg["questions"] = [{"id": i, "text": q, "kind": k} for i, q, k in DEMOGRAPHICS]
        elif st.kind == "likert":
            msg["scale"] = self.study.scale
            msg["items"] = [{"id": it.id, "text": it.text, "group": it.group}
                            for it in self.study.items]
        elif st.kind == "open":
            msg["questions"] = list(self.study.open_questions)
        elif st.kind == "episode":
            msg["training"] = st.repetition < 0
            msg["trial"] = st.number
            msg["layout"] = self.layout
            msg["step_ms"] = int(self.study.step_seconds * 1000)
            msg["actions"] = list(HUMAN_ACTIONS)
        return msg

    async def _game(self, row, stage: int, lv: _Live) -> LiveGame:
        """The live game of ``stage``, rebuilt from the database when not in memory."""
        if lv.game is not None and lv.game.stage == stage:
            return lv.game
        st = self.stages(row)[stage]
        seed = derive_seed(self.study.seed, row.id, stage)
        max_steps = self.study.training_steps if st.repetition < 0 else self.study.max_steps
        ep = await self._db(self.db.episode, row.id, stage)
        committed = [] if ep is None else await self._db(self.db.steps_of, ep.id)
        steps = [{"executed": s.executed, "stopped": s.stopped, "human_action": s.human_action,
                  "said": s.said, "reward": s.reward, "terminal": s.terminal,
                  "next": (s.next_human, s.next_robot, s.next_env)} for s in committed]
        game = await self.planners.open(self.study, st.condition, seed, max_steps, steps)
        if ep is None:
            snap = await game.snapshot()
            eid = await self._db(self.db.new_episode, row.id, stage, st.condition,
                                 st.repetition, seed, snap["state"])
        else:
            eid = ep.id
        lv.game = LiveGame(game, eid, stage, len(steps),
                           terminal=bool(steps) and bool(steps[-1]["terminal"]))
        lv.game.plan = asyncio.ensure_future(game.plan())
        return lv.game

    async def _state_msg(self, row, lv: _Live, g: LiveGame, extra: dict | None = None) -> dict:
        snap = await g.game.snapshot()
        view = state_view(self.study, self._world_task, snap["state"])
        g.shown_at = time.time()
        msg = {"type": "state", "stage": g.stage, "t": snap["t"], **view}
        if extra:
            msg.update(extra)
        return msg

    async def show(self, ws, row, lv: _Live) -> None:
        """Send the session's current page (and the game's state on an episode)."""
        page = self._page(row, row.stage)
        g = None
        if page["kind"] == "episode":
            g = await self._game(row, row.stage, lv)
            if (await g.game.snapshot())["done"]:
                # The last step was committed but not the episode's end (a crash between
                # the two): end it now and show what follows.
                row = await self._end_episode(row, lv, g, g.terminal)
                await self.show(ws, row, lv)
                return
        lv.shown_at = time.time()
        lv.done = page["kind"] == "done"
        await ws.send_text(json.dumps(page))
        if g is not None:
            await ws.send_text(json.dumps(await self._state_msg(row, lv, g)))

    async def _end_episode(self, row, lv: _Live, g: LiveGame, terminal: bool):
        await self._db(self.db.end_episode, row.id, row.stage, g.episode_id, terminal)
        await g.game.close()
        lv.game = None
        return await self._db(self.db.session, row.token)

    # ------------------------------------------------------------------ messages
    async def handle(self, ws, token: str, text) -> None:
        row = await self._db(self.db.session, token)
        lv = self.live.setdefault(row.id, _Live())
        async with lv.lock:
            row = await self._db(self.db.session, token)  # the stage as committed now
            lv.last_active = time.time()
            try:
                msg = parse(text)
                await self._dispatch(ws, row, lv, msg)
            except Refused as exc:
                self.refused += 1
                log.warning("session %s: refused a message (%s)", token, exc.reason)
                await self._db(self.db.log_event, row.id, "refused", exc.reason)
                await ws.send_text(json.dumps({"type": "refused", "reason": exc.reason}))

    async def _dispatch(self, ws, row, lv: _Live, msg: dict) -> None:
        stages = self.stages(row)
        if msg["type"] == "hello":
            await self.show(ws, row, lv)
            return
        if msg["stage"] != row.stage:
            raise Refused("replayed stage" if msg["stage"] < row.stage else "out-of-order stage")
        st = stages[row.stage]
        kind = msg["type"]
        if kind == "move":
            if st.kind != "episode":
                raise Refused("out-of-order move")
            await self._move(ws, row, lv, msg)
            return
        if kind != st.kind:
            raise Refused(f"out-of-order {kind}")
        if kind == "consent":
            answers = {"agree": True}
        else:
            answers = check_answers(kind, msg["answers"], items=self.study.items,
                                    scale=self.study.scale,
                                    n_open=len(self.study.open_questions),
                                    demographics=DEMOGRAPHICS)
        await self._db(self.db.add_responses, row.id, row.stage, kind, st.condition, answers,
                       lv.shown_at)
        if stages[row.stage + 1].kind == "done":
            await self._db(self.db.finish, row.id)
        row = await self._db(self.db.session, row.token)
        await self.show(ws, row, lv)

    async def _move(self, ws, row, lv: _Live, msg: dict) -> None:
        g = await self._game(row, row.stage, lv)
        if msg["t"] != g.t:
            raise Refused("replayed step" if msg["t"] < g.t else "out-of-order step")
        K = len(self.layout["intents"])
        said = msg.get("said")
        if said is not None and said >= K:
            raise Refused("bad said")
        received = time.time()
        if g.plan is not None:
            try:
                await g.plan  # normally done: it ran while the person played the step
            except Exception:  # the step below plans again
                log.exception("session %s: planning failed; planning again", row.token)
        try:
            out = await g.game.step(HUMAN_ACTIONS.index(msg["action"]), said)
            h, r, e = out["before"]
            h2, r2, e2 = out["state"]
            await self._db(self.db.add_step, {
                "episode_id": g.episode_id, "step": out["t"], "human": h, "robot": r, "env": e,
                "human_action": out["human_action"], "robot_action": out["planned"],
                "executed": out["executed"], "stopped": out["stopped"], "said": out["said"],
                "message": out["message"], "reward": out["reward"],
                "terminal": out["terminal"], "next_human": h2, "next_robot": r2,
                "next_env": e2, "belief_json": json.dumps(out["belief"]),
                "decision_s": out["decision_s"], "search_s": out["search_s"],
                "trials": out["trials"],
                "shown_at": g.shown_at, "received_at": received, "committed_at": 0.0})
        except Exception:
            # The game ran ahead of the database: drop it, the next message rebuilds it
            # from what was committed.
            lv.game = None
            log.exception("session %s: a step could not be committed", row.token)
            raise Refused("step not committed; resend")
        g.t += 1
        g.terminal = bool(out["terminal"])
        if out["done"]:
            row = await self._end_episode(row, lv, g, g.terminal)
            await self.show(ws, row, lv)
            return
        g.plan = asyncio.ensure_future(g.game.plan())
        extra = {"message": None}
        if out["message"]:
            name = out["message"]
            extra["message"] = {"name": name, "text": message_text(self.study, name,
                                                                   self.layout),
                                "ask": name.startswith("ask")}
        await ws.send_text(json.dumps(await self._state_msg(row, lv, g, extra)))


# ---------------------------------------------------------------------- the app
def _html(title: str, body: str, status: int = 200):
    from fastapi.responses import HTMLResponse

    return HTMLResponse(f"<!doctype html><html><head><meta charset='utf-8'><title>{title}"
                        "</title><link rel='stylesheet' href='/static/study.css'></head>"
                        f"<body><main class='page'>{body}</main></body></html>",
                        status_code=status)


def create_app(server: StudyServer):
    from fastapi import FastAPI, WebSocketDisconnect
    from fastapi.responses import FileResponse, RedirectResponse
    from fastapi.staticfiles import StaticFiles

    app = FastAPI(title=f"adacorl study {server.study.name}", docs_url=None, redoc_url=None,
                  openapi_url=None)
    app.mount("/static", StaticFiles(directory=str(STATIC)), name="static")
    app.state.server = server

    @app.get("/")
    async def index():
        return _html("Study", f"<h1>{server.study.name}</h1><p>Welcome. "
                              "<a id='join' href='/join'>Start the study</a></p>")

    @app.get("/favicon.ico")
    async def favicon():
        from fastapi.responses import Response

        return Response(status_code=204)

    @app.get("/join")
    async def join():
        token = await server.join()
        if token is None:
            return _html("Come back later",
                         "<h1>Please come back later</h1><p id='full'>All our robots are busy "
                         "with other participants right now. Please try again in a few "
                         "minutes.</p>", 503)
        return RedirectResponse(f"/s/{token}", status_code=303)

    @app.get("/s/{token}")
    async def page(token: str):
        row = await server._db(server.db.session, token) if len(token) <= 64 else None
        if row is None:
            return _html("Not found", "<h1>This link is not valid</h1>", 404)
        return FileResponse(STATIC / "index.html", headers=PAGE_HEADERS)

    @app.get("/admin")
    async def admin(request: Request, key: str = ""):
        if not hmac.compare_digest(key.encode(), server.admin_secret.encode()):
            log.warning("admin: refused a request without the secret")
            return _html("Forbidden", "<h1>Forbidden</h1>", 403)
        p = await server._db(server.db.progress, server.study_id)
        counts = await server._db(server.db.cell_counts, server.study_id, len(server.orders),
                                  server.study.abandon_minutes * 60)
        rows = "".join(f"<tr><td>{i}</td><td>{' → '.join(o)}</td><td>{counts[i]}</td></tr>"
                       for i, o in enumerate(server.orders))
        sess = ", ".join(f"{k}: {v}" for k, v in sorted(p["sessions"].items())) or "none"
        return _html("Admin", f"<h1>{server.study.name}: progress</h1>"
                     f"<p id='progress'>Sessions {sess}; steps committed {p['steps']}; live "
                     f"now {server.active()} of capacity {server.capacity}; refused messages "
                     f"{server.refused}.</p><table><tr><th>cell</th><th>order</th>"
                     f"<th>sessions</th></tr>{rows}</table><p>Export with "
                     "<code>adacorl study export</code>.</p>")

    @app.websocket("/ws/{token}")
    async def ws_endpoint(ws: WebSocket, token: str):
        row = await server._db(server.db.session, token) if len(token) <= 64 else None
        if row is None:
            log.warning("websocket: refused an unknown token")
            await ws.close(code=4403)
            return
        await ws.accept()
        lv = server.live.setdefault(row.id, _Live())
        old, lv.socket = lv.socket, ws
        if old is not None:  # a reload: the newer page wins
            try:
                await old.close(code=4000)
            except Exception:
                pass
        try:
            while True:
                data = await ws.receive()
                if data.get("type") == "websocket.disconnect":
                    break
                text = data.get("text")
                if text is None:
                    text = data.get("bytes")
                if text is not None and not isinstance(text, str) and len(text) > MAX_BYTES:
                    text = "x" * (MAX_BYTES + 1)
                await server.handle(ws, token, text)
        except WebSocketDisconnect:
            pass
        finally:
            if lv.socket is ws:
                lv.socket = None

    return app


def build(study: Study, db: str, *, planners: str = "local", admin_secret: str | None = None,
          capacity: int | None = None):
    """The app and its server for ``study`` over database ``db``; ``planners`` is
    ``"local"`` (threads here), ``"local:N"`` (a local Dask cluster of N workers) or a Dask
    scheduler address. Capacity defaults to ``per_core`` live participants per core of the
    planners."""
    from .db import open_database
    from .pool import DaskPlanners, LocalPlanners, cores

    database = open_database(db)
    if planners == "local":
        pool = LocalPlanners(threads=max(4, int(cores() * study.per_core) + 2))
        n_cores = cores()
    else:
        pool = DaskPlanners(planners)
        n_cores = pool.cores()
    pool.warm(study)
    cap = capacity if capacity is not None else max(1, int(n_cores * study.per_core))
    server = StudyServer(study, database, pool, admin_secret=admin_secret or
                         secrets.token_urlsafe(16), capacity=cap)
    return create_app(server), server
