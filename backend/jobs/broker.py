"""The Celery application as configured for ArthroPlan, for both sides: the API publishes with
``publisher()``; the worker (``worker.celery_app``) builds its app with ``make_celery`` and its
task modules. Tasks carry only a job id; the job row is the source of truth."""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

from celery import Celery
from kombu import Exchange, Queue

from backend.core.config import Settings, get_settings
from backend.jobs.filesystem_transport import TRANSPORT as WHOLE_MESSAGE_FILESYSTEM
from backend.jobs.queues import DEFAULT_QUEUE, QUEUES

#: hard ceiling for one job; the longest predictive solve is minutes, not hours
JOB_TIME_LIMIT_S = 30 * 60


def make_celery(settings: Settings, include: Sequence[str] = ()) -> Celery:
    app = Celery("arthroplan", broker=settings.broker_url, include=list(include))
    transport_options: dict = {}
    if settings.embedded_broker:
        folder = settings.broker_dir
        for sub in ("queue", "processed", "control"):
            (folder / sub).mkdir(parents=True, exist_ok=True)
        transport_options = {
            "data_folder_in": str(folder / "queue"),
            "data_folder_out": str(folder / "queue"),
            "processed_folder": str(folder / "processed"),
            "control_folder": str(folder / "control"),
            "store_processed": False,
            # the queue folder is polled (kombu's default: every 1 s); listing it 10 times a second
            # costs nothing
            "polling_interval": 0.1,
        }
    else:
        # Redelivery of an unacknowledged message only after the longest job could have finished.
        transport_options = {"visibility_timeout": 2 * JOB_TIME_LIMIT_S}
    app.conf.update(
        # the filesystem transport with whole-message writes (backend.jobs.filesystem_transport)
        broker_transport=WHOLE_MESSAGE_FILESYSTEM if settings.embedded_broker else None,
        broker_transport_options=transport_options,
        broker_connection_retry_on_startup=True,
        task_ignore_result=True,
        task_acks_late=True,
        task_reject_on_worker_lost=True,
        # Redis: one message per pool process, so a busy worker never sits on a job another could
        # run. The filesystem transport has no event loop: Celery's blocking loop acknowledges a
        # finished late-acked job only when its 2 s drain times out, and with a window of one the
        # next job waits for that tick; a window of two lets the next job in while that
        # acknowledgement is pending (docs/validation.md, "Jobs").
        worker_prefetch_multiplier=2 if settings.embedded_broker else 1,
        task_time_limit=JOB_TIME_LIMIT_S + 60,
        task_soft_time_limit=JOB_TIME_LIMIT_S,
        task_default_queue=DEFAULT_QUEUE,
        task_queues=[Queue(name, Exchange(name, type="direct"), routing_key=name) for name in QUEUES],
        task_serializer="json",
        accept_content=["json"],
        # The filesystem transport has no fanout exchange, so no remote control there; the
        # database heartbeat (worker.heartbeat) tells the API which workers are alive.
        worker_enable_remote_control=not settings.embedded_broker,
        worker_send_task_events=False,
        worker_hijack_root_logger=False,
    )
    return app


@lru_cache
def _publisher_for(broker_url: str, var_dir: str) -> Celery:
    return make_celery(get_settings())


def publisher() -> Celery:
    """The Celery app for the current settings (the API publishes with it; tests switch brokers)."""
    settings = get_settings()
    return _publisher_for(settings.broker_url, str(settings.var_dir))
