"""Online workers and their queues (admins)."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

from fastapi import APIRouter
from sqlalchemy import select

from backend.api.deps import AdminPrincipal, SessionDep
from backend.core.config import get_settings
from backend.db.models import WorkerHeartbeat
from backend.schemas.common import ORMModel

router = APIRouter(prefix="/workers", tags=["workers"])


class WorkerPublic(ORMModel):
    hostname: str
    queues: list[str]
    pid: int
    concurrency: int
    code_version: str
    started_at: datetime
    last_seen: datetime
    online: bool


@router.get("", response_model=list[WorkerPublic])
def list_workers(*, session: SessionDep, admin: AdminPrincipal):
    """Workers that reported a heartbeat recently; ``online`` is false for stale ones."""
    cutoff = datetime.now(UTC) - timedelta(seconds=get_settings().worker_stale_after_s)
    rows = session.scalars(select(WorkerHeartbeat).order_by(WorkerHeartbeat.hostname))
    return [
        WorkerPublic(hostname=w.hostname, queues=[q for q in w.queues.split(",") if q], pid=w.pid,
                     concurrency=w.concurrency, code_version=w.code_version, started_at=w.started_at,
                     last_seen=w.last_seen, online=w.last_seen >= cutoff)
        for w in rows
    ]
