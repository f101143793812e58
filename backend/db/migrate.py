"""Wait for the database, then ``alembic upgrade head`` (used by make run, docker and tests)."""

from __future__ import annotations

import time
from pathlib import Path

from alembic import command
from alembic.config import Config
from sqlalchemy import text

from backend.db.session import get_engine

ALEMBIC_INI = Path(__file__).resolve().parents[1] / "alembic.ini"


def wait_for_database(timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            with get_engine().connect() as conn:
                conn.execute(text("SELECT 1"))
            return
        except Exception:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)


def upgrade_head() -> None:
    wait_for_database()
    command.upgrade(Config(str(ALEMBIC_INI)), "head")


if __name__ == "__main__":
    upgrade_head()
