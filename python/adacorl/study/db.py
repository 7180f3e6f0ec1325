"""The study's database: one data layer (SQLAlchemy Core) over SQLite in WAL mode (the
embedded default, one file a study) or PostgreSQL (``postgresql://...``).

Durability rules: every write is its own short transaction, committed before the server
answers the page (a step, an answer, a questionnaire response); rows are only inserted or
their stage advanced, never rewritten whole; a step is unique per (episode, t) and a
response per (session, stage, item), so a replayed write cannot double anything. A locked
or dropped connection is retried with exponential backoff.

Migrations: the table ``schema_version`` holds the version; :data:`MIGRATIONS` lists the
steps from each version to the next, applied in order on opening.
"""

from __future__ import annotations

import json
import logging
import time
from datetime import datetime, timezone
from typing import Any, Callable

import sqlalchemy as sa
from sqlalchemy.exc import IntegrityError, OperationalError

from ..errors import InvalidConfigError

__all__ = ["Database", "open_database", "MIGRATIONS", "SCHEMA_VERSION", "now"]

log = logging.getLogger("adacorl.study")

meta = sa.MetaData()

schema_version = sa.Table("schema_version", meta, sa.Column("version", sa.Integer,
                                                            nullable=False))
studies = sa.Table(
    "studies", meta,
    sa.Column("id", sa.Integer, primary_key=True),
    sa.Column("name", sa.String(80), nullable=False, unique=True),
    sa.Column("digest", sa.String(32), nullable=False),
    sa.Column("created_at", sa.Float, nullable=False))
sessions = sa.Table(
    "sessions", meta,
    sa.Column("id", sa.Integer, primary_key=True),
    sa.Column("token", sa.String(64), nullable=False, unique=True),
    sa.Column("study_id", sa.Integer, sa.ForeignKey("studies.id"), nullable=False),
    sa.Column("cell", sa.Integer, nullable=False),
    sa.Column("order_json", sa.Text, nullable=False),
    sa.Column("stage", sa.Integer, nullable=False, default=0),
    sa.Column("status", sa.String(16), nullable=False, default="active"),
    sa.Column("created_at", sa.Float, nullable=False),
    sa.Column("last_seen", sa.Float, nullable=False),
    sa.Column("finished_at", sa.Float))
episodes = sa.Table(
    "episodes", meta,
    sa.Column("id", sa.Integer, primary_key=True),
    sa.Column("session_id", sa.Integer, sa.ForeignKey("sessions.id"), nullable=False),
    sa.Column("stage", sa.Integer, nullable=False),
    sa.Column("condition", sa.String(60), nullable=False),
    sa.Column("repetition", sa.Integer, nullable=False),  # -1: the training trial
    sa.Column("seed", sa.BigInteger, nullable=False),
    sa.Column("initial_json", sa.Text, nullable=False),
    sa.Column("started_at", sa.Float, nullable=False),
    sa.Column("ended_at", sa.Float),
    sa.Column("done", sa.Boolean),
    sa.UniqueConstraint("session_id", "stage"))
steps = sa.Table(
    "steps", meta,
    sa.Column("id", sa.Integer, primary_key=True),
    sa.Column("episode_id", sa.Integer, sa.ForeignKey("episodes.id"), nullable=False),
    sa.Column("step", sa.Integer, nullable=False),  # t (Row.t is taken)
    sa.Column("human", sa.Integer, nullable=False),
    sa.Column("robot", sa.Integer, nullable=False),
    sa.Column("env", sa.Integer, nullable=False),
    sa.Column("human_action", sa.Integer, nullable=False),
    sa.Column("robot_action", sa.Integer, nullable=False),
    sa.Column("executed", sa.Integer, nullable=False),
    sa.Column("stopped", sa.Boolean, nullable=False),
    sa.Column("said", sa.Integer),
    sa.Column("message", sa.String(60)),
    sa.Column("reward", sa.Float, nullable=False),
    sa.Column("terminal", sa.Boolean, nullable=False),
    sa.Column("next_human", sa.Integer, nullable=False),
    sa.Column("next_robot", sa.Integer, nullable=False),
    sa.Column("next_env", sa.Integer, nullable=False),
    sa.Column("belief_json", sa.Text, nullable=False),
    sa.Column("decision_s", sa.Float, nullable=False),  # the robot's decision (the call)
    sa.Column("trials", sa.Integer, nullable=False),
    sa.Column("search_s", sa.Float),  # the planner's own time of it (schema version 2)
    sa.Column("shown_at", sa.Float, nullable=False),
    sa.Column("received_at", sa.Float, nullable=False),
    sa.Column("committed_at", sa.Float, nullable=False),
    sa.UniqueConstraint("episode_id", "step"))
responses = sa.Table(
    "responses", meta,
    sa.Column("id", sa.Integer, primary_key=True),
    sa.Column("session_id", sa.Integer, sa.ForeignKey("sessions.id"), nullable=False),
    sa.Column("stage", sa.Integer, nullable=False),
    sa.Column("kind", sa.String(16), nullable=False),
    sa.Column("condition", sa.String(60)),
    sa.Column("item", sa.String(40), nullable=False),
    sa.Column("value", sa.Text, nullable=False),
    sa.Column("shown_at", sa.Float),
    sa.Column("at", sa.Float, nullable=False),
    sa.UniqueConstraint("session_id", "stage", "item"))
events = sa.Table(
    "events", meta,
    sa.Column("id", sa.Integer, primary_key=True),
    sa.Column("session_id", sa.Integer),
    sa.Column("at", sa.Float, nullable=False),
    sa.Column("kind", sa.String(24), nullable=False),
    sa.Column("detail", sa.String(200), nullable=False))


def _v1(conn) -> None:
    meta.create_all(conn, tables=[studies, sessions, episodes, steps, responses, events])


def _v2(conn) -> None:
    """Each step's planner time beside the decision's (a database made by version 1 lacks
    the column; one made now has it from ``_v1``'s tables)."""
    cols = {c["name"] for c in sa.inspect(conn).get_columns("steps")}
    if "search_s" not in cols:
        conn.execute(sa.text("ALTER TABLE steps ADD COLUMN search_s FLOAT"))


#: ``MIGRATIONS[i]`` takes the schema from version ``i`` to ``i + 1``.
MIGRATIONS: list[Callable] = [_v1, _v2]
SCHEMA_VERSION = len(MIGRATIONS)


def now() -> float:
    return time.time()


def _url(db: str) -> str:
    if db.startswith("postgresql://"):
        return "postgresql+psycopg://" + db[len("postgresql://"):]
    if db.startswith(("postgresql+", "sqlite:")):
        return db
    return f"sqlite:///{db}"


class Database:
    """The study's tables over one engine (module docs)."""

    def __init__(self, engine: sa.Engine, *, retries: int = 6):
        self.engine = engine
        self.retries = retries
        self.is_sqlite = engine.dialect.name == "sqlite"

    # ------------------------------------------------------------------ plumbing
    def run(self, fn: Callable[[sa.Connection], Any]) -> Any:
        """``fn(conn)`` in one transaction, retried with backoff on a locked or dropped
        connection (an :class:`IntegrityError` is not retried: it is the caller's)."""
        delay = 0.02
        for attempt in range(self.retries + 1):
            try:
                with self.engine.begin() as conn:
                    return fn(conn)
            except OperationalError as exc:
                if attempt == self.retries:
                    raise
                log.warning("database busy (%s); retry %d in %.2f s",
                            type(exc.orig).__name__, attempt + 1, delay)
                time.sleep(delay)
                delay = min(delay * 2, 1.0)

    def migrate(self) -> int:
        def go(conn):
            if not sa.inspect(conn).has_table("schema_version"):
                schema_version.create(conn)
                conn.execute(schema_version.insert().values(version=0))
            v = conn.execute(sa.select(schema_version.c.version)).scalar_one()
            if v > SCHEMA_VERSION:
                raise InvalidConfigError(f"db: schema version {v} is newer than this adacorl "
                                         f"({SCHEMA_VERSION}); upgrade adacorl")
            for i in range(v, SCHEMA_VERSION):
                MIGRATIONS[i](conn)
                conn.execute(schema_version.update().values(version=i + 1))
            return SCHEMA_VERSION
        return self.run(go)

    # ------------------------------------------------------------------ study
    def study_id(self, name: str, digest: str) -> int:
        def go(conn):
            row = conn.execute(sa.select(studies).where(studies.c.name == name)).first()
            if row is None:
                return conn.execute(studies.insert().values(
                    name=name, digest=digest, created_at=now())).inserted_primary_key[0]
            if row.digest != digest:
                raise InvalidConfigError(
                    f"STUDY: the database already holds study {name!r} with other settings "
                    "(a study's file may not change once participants have data); use a new "
                    "study name or a new database")
            return row.id
        return self.run(go)

    # ------------------------------------------------------------------ sessions
    def cell_counts(self, study_id: int, n_cells: int, abandon_s: float) -> list[int]:
        """Sessions per cell, not counting those unfinished and idle for ``abandon_s``."""
        cutoff = now() - abandon_s

        def go(conn):
            q = sa.select(sessions.c.cell, sa.func.count()).where(
                sessions.c.study_id == study_id,
                sa.or_(sessions.c.status == "done", sessions.c.last_seen >= cutoff)
            ).group_by(sessions.c.cell)
            out = [0] * n_cells
            for cell, n in conn.execute(q):
                if 0 <= cell < n_cells:
                    out[cell] = n
            return out
        return self.run(go)

    def new_session(self, study_id: int, token: str, cell: int, order: list[str]) -> int:
        t = now()
        return self.run(lambda c: c.execute(sessions.insert().values(
            token=token, study_id=study_id, cell=cell, order_json=json.dumps(order), stage=0,
            status="active", created_at=t, last_seen=t)).inserted_primary_key[0])

    def session(self, token: str):
        return self.run(lambda c: c.execute(
            sa.select(sessions).where(sessions.c.token == token)).first())

    def touch(self, session_id: int) -> None:
        self.run(lambda c: c.execute(sessions.update().where(
            sessions.c.id == session_id).values(last_seen=now())))

    def finish(self, session_id: int) -> None:
        """Mark the session done (its last page is then shown)."""
        t = now()
        self.run(lambda c: c.execute(sessions.update().where(
            sessions.c.id == session_id).values(status="done", finished_at=t, last_seen=t)))

    # ------------------------------------------------------------------ responses
    def add_responses(self, session_id: int, stage: int, kind: str, condition: str | None,
                      answers: dict, shown_at: float | None) -> None:
        """All answers of one page and the stage's advance, in one transaction."""
        t = now()

        def go(conn):
            for item, value in answers.items():
                conn.execute(responses.insert().values(
                    session_id=session_id, stage=stage, kind=kind, condition=condition,
                    item=str(item), value=json.dumps(value), shown_at=shown_at, at=t))
            r = conn.execute(sessions.update().where(
                sessions.c.id == session_id, sessions.c.stage == stage).values(
                stage=stage + 1, last_seen=t))
            if r.rowcount != 1:
                raise IntegrityError("stage moved on", None, Exception("stage"))
        self.run(go)

    # ------------------------------------------------------------------ episodes
    def episode(self, session_id: int, stage: int):
        return self.run(lambda c: c.execute(sa.select(episodes).where(
            episodes.c.session_id == session_id, episodes.c.stage == stage)).first())

    def new_episode(self, session_id: int, stage: int, condition: str, repetition: int,
                    seed: int, initial) -> int:
        def go(conn):
            row = conn.execute(sa.select(episodes.c.id).where(
                episodes.c.session_id == session_id, episodes.c.stage == stage)).first()
            if row is not None:
                return row.id
            return conn.execute(episodes.insert().values(
                session_id=session_id, stage=stage, condition=condition,
                repetition=repetition, seed=seed, initial_json=json.dumps(list(initial)),
                started_at=now())).inserted_primary_key[0]
        return self.run(go)

    def steps_of(self, episode_id: int) -> list:
        return self.run(lambda c: list(c.execute(sa.select(steps).where(
            steps.c.episode_id == episode_id).order_by(steps.c.step))))

    def add_step(self, row: dict) -> None:
        """One step, committed (unique per episode and step)."""
        row = dict(row, committed_at=now())
        self.run(lambda c: c.execute(steps.insert().values(**row)))

    def end_episode(self, session_id: int, stage: int, episode_id: int, done: bool) -> None:
        t = now()

        def go(conn):
            conn.execute(episodes.update().where(episodes.c.id == episode_id).values(
                ended_at=t, done=done))
            conn.execute(sessions.update().where(
                sessions.c.id == session_id, sessions.c.stage == stage).values(
                stage=stage + 1, last_seen=t))
        self.run(go)

    # ------------------------------------------------------------------ events
    def log_event(self, session_id: int | None, kind: str, detail: str) -> None:
        try:
            self.run(lambda c: c.execute(events.insert().values(
                session_id=session_id, at=now(), kind=kind[:24], detail=detail[:200])))
        except Exception:  # an event log must never take the server down
            log.exception("could not log event %s", kind)

    # ------------------------------------------------------------------ reading
    def table(self, name: str) -> list:
        t = meta.tables[name]
        return self.run(lambda c: list(c.execute(sa.select(t).order_by(t.c[t.primary_key
                                                                           .columns.keys()[0]]
                                                                      if t.primary_key.columns
                                                                      else sa.text("1")))))

    def progress(self, study_id: int) -> dict:
        def go(conn):
            by = {s: n for s, n in conn.execute(sa.select(
                sessions.c.status, sa.func.count()).where(
                sessions.c.study_id == study_id).group_by(sessions.c.status))}
            n_steps = conn.execute(sa.select(sa.func.count()).select_from(steps)).scalar_one()
            return {"sessions": by, "steps": n_steps}
        return self.run(go)


def open_database(db: str) -> Database:
    """Open (creating and migrating) the database ``db``: a file path or ``sqlite:///...``
    (SQLite in WAL mode) or ``postgresql://user@host/name``."""
    if not isinstance(db, str) or not db:
        raise InvalidConfigError(f"--db: expected a file path or a postgresql:// URL, got {db!r}")
    url = _url(db)
    try:
        if url.startswith("sqlite"):
            engine = sa.create_engine(url, connect_args={"timeout": 30,
                                                         "check_same_thread": False})

            @sa.event.listens_for(engine, "connect")
            def _pragmas(dbapi_conn, _record):  # WAL: readers never block the writer
                cur = dbapi_conn.cursor()
                cur.execute("PRAGMA journal_mode=WAL")
                cur.execute("PRAGMA synchronous=FULL")  # a commit survives power loss
                cur.execute("PRAGMA foreign_keys=ON")
                cur.close()
        else:
            engine = sa.create_engine(url, pool_pre_ping=True, pool_size=10, max_overflow=20)
    except (sa.exc.ArgumentError, ImportError) as exc:
        raise InvalidConfigError(f"--db: cannot use {db!r} ({exc})") from None
    d = Database(engine)
    try:
        with engine.connect():  # fail at once on a server that is not there
            pass
        d.migrate()
    except OperationalError as exc:
        raise InvalidConfigError(f"--db: cannot open {db!r} "
                                 f"({str(exc.orig).strip().splitlines()[0]})") from None
    return d
