"""Database engine and sessions, created lazily per process (Celery forks workers after import)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from functools import lru_cache

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.ext.asyncio import AsyncEngine, create_async_engine
from sqlalchemy.orm import Session, sessionmaker

from backend.core.config import get_settings


def make_engine(url: str) -> Engine:
    if url.startswith("sqlite"):
        path = url.split("///", 1)[-1]
        if path and path != ":memory:":
            os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        settings = get_settings()
        # a file database gets the same pool as a server (an in-memory one has a pool of its own kind)
        pool = ({"pool_size": settings.db_pool_size, "max_overflow": settings.db_max_overflow}
                if path and path != ":memory:" else {})
        engine = create_engine(url, connect_args={"timeout": 30, "check_same_thread": False}, **pool)

        @event.listens_for(engine, "connect")
        def _sqlite_pragmas(dbapi_connection, _record):  # noqa: ANN001
            # WAL lets the API read while a worker writes progress; FKs are off by default in SQLite.
            cursor = dbapi_connection.cursor()
            cursor.execute("PRAGMA journal_mode=WAL")
            cursor.execute("PRAGMA foreign_keys=ON")
            cursor.execute("PRAGMA busy_timeout=30000")
            cursor.close()

        return engine
    return create_engine(url, **_server_engine_options(url))


def _server_engine_options(url: str) -> dict:
    """Pool and connection options of a database server's engine (sync or async)."""
    # Unreachable or hung server: fail within seconds (the API answers 503) instead of tying up a thread.
    settings = get_settings()
    connect_args: dict = {}
    if url.startswith("postgresql"):
        connect_args = {"connect_timeout": settings.db_connect_timeout_s,
                        "options": f"-c statement_timeout={int(settings.db_statement_timeout_s * 1000)}",
                        # a server that stops answering mid-query is noticed by TCP keepalive
                        "keepalives": 1, "keepalives_idle": 5, "keepalives_interval": 2, "keepalives_count": 2}
    return {"pool_pre_ping": True, "pool_size": settings.db_pool_size, "max_overflow": settings.db_max_overflow,
            "pool_timeout": settings.db_pool_timeout_s, "connect_args": connect_args}


@lru_cache
def _engine_for(url: str, pid: int) -> Engine:
    return make_engine(url)


def get_engine() -> Engine:
    return _engine_for(get_settings().database_url, os.getpid())


@lru_cache
def _read_engine_for(url: str, pid: int) -> AsyncEngine | None:
    if not url.startswith("postgresql+psycopg"):
        return None
    return create_async_engine(url, isolation_level="AUTOCOMMIT", **_server_engine_options(url))


def get_read_engine() -> AsyncEngine | None:
    """On PostgreSQL, this process's asynchronous engine for read-only requests served on the event loop
    (no thread hand-offs); its connections are in autocommit (no BEGIN/COMMIT round trips), so it is for
    statements that need no transaction around them. None on SQLite (no asynchronous driver installed)."""
    return _read_engine_for(get_settings().database_url, os.getpid())


@lru_cache
def _sessionmaker_for(url: str, pid: int) -> sessionmaker[Session]:
    return sessionmaker(bind=_engine_for(url, pid), expire_on_commit=False)


def new_session() -> Session:
    return _sessionmaker_for(get_settings().database_url, os.getpid())()


@contextmanager
def session_scope() -> Iterator[Session]:
    """A transaction: committed when the block succeeds, rolled back on any error."""
    session = new_session()
    try:
        yield session
        session.commit()
    except BaseException:
        session.rollback()
        raise
    finally:
        session.close()
