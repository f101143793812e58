"""Worker heartbeats in the database: which workers are alive and which queues they serve.

Independent of the broker, so the health endpoint and the admin monitor work the same on the
filesystem broker and on Redis.
"""

from __future__ import annotations

import logging
import os
import threading
from datetime import UTC, datetime

from celery.signals import worker_ready, worker_shutdown
from sqlalchemy import delete

from backend.core.config import get_settings
from backend.db.models import WorkerHeartbeat
from backend.db.session import session_scope
from backend.version import code_version

log = logging.getLogger(__name__)
_stop = threading.Event()


def _beat(hostname: str, queues: str, concurrency: int, pid: int) -> None:
    with session_scope() as session:
        row = session.get(WorkerHeartbeat, hostname)
        if row is None:
            row = WorkerHeartbeat(hostname=hostname, pid=pid, started_at=datetime.now(UTC))
            session.add(row)
        row.queues, row.concurrency, row.pid = queues, concurrency, pid
        row.code_version, row.last_seen = code_version(), datetime.now(UTC)


@worker_ready.connect
def start_heartbeat(sender, **_kwargs) -> None:  # noqa: ANN001
    consumer = sender
    hostname = consumer.hostname
    queues = ",".join(sorted(q.name for q in consumer.task_consumer.queues)) if consumer.task_consumer else ""
    concurrency = getattr(consumer.pool, "limit", None) or consumer.app.conf.worker_concurrency or 1
    pid = os.getpid()
    period = get_settings().worker_heartbeat_s

    def loop() -> None:
        while not _stop.is_set():
            try:
                _beat(hostname, queues, int(concurrency), pid)
            except Exception:  # noqa: BLE001 - a missed beat is logged, the next one retries
                log.exception("heartbeat failed")
            _stop.wait(period)

    threading.Thread(target=loop, name="arthroplan-heartbeat", daemon=True).start()


@worker_shutdown.connect
def stop_heartbeat(sender=None, **_kwargs) -> None:  # noqa: ANN001
    _stop.set()
    hostname = getattr(sender, "hostname", None)
    if hostname:
        try:
            with session_scope() as session:
                session.execute(delete(WorkerHeartbeat).where(WorkerHeartbeat.hostname == hostname))
        except Exception:  # noqa: BLE001
            log.exception("could not remove heartbeat")
