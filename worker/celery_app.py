"""The Celery application. Start a worker with::

    celery -A worker.celery_app worker -Q default,simulations --concurrency 1

The broker is Redis (``BROKER_URL=redis://…``) or, by default, kombu's filesystem transport under
``var/broker`` (no server). Results are not stored by Celery: the job row in the database is the
source of truth, and tasks carry only the job id.
"""

from __future__ import annotations

from functools import lru_cache

from celery import Celery
from kombu import Exchange, Queue

from backend.core.config import Settings, get_settings
from backend.jobs.kinds import DEFAULT_QUEUE, SIMULATION_QUEUE

#: hard ceiling for one job; the longest predictive solve is minutes, not hours
JOB_TIME_LIMIT_S = 30 * 60


def make_celery(settings: Settings) -> Celery:
    app = Celery("arthroplan", broker=settings.broker_url, include=["worker.tasks"])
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
        broker_transport_options=transport_options,
        broker_connection_retry_on_startup=True,
        task_ignore_result=True,
        task_acks_late=True,
        task_reject_on_worker_lost=True,
        # Redis: one message per pool process, so a busy worker never sits on a job another could
        # run. The filesystem transport has no event loop: Celery's blocking loop acknowledges a
        # finished late-acked job only when its 2 s drain times out, and with a window of one the
        # next job waits for that (measured: a plan of two 0.2-0.3 s predictions and a 1 s cup
        # optimisation took 5.9 s end to end, every job starting on a 2 s tick); a window of two
        # lets the next job in while that acknowledgement is pending.
        worker_prefetch_multiplier=2 if settings.embedded_broker else 1,
        task_time_limit=JOB_TIME_LIMIT_S + 60,
        task_soft_time_limit=JOB_TIME_LIMIT_S,
        task_default_queue=DEFAULT_QUEUE,
        task_queues=[Queue(name, Exchange(name, type="direct"), routing_key=name)
                     for name in (DEFAULT_QUEUE, SIMULATION_QUEUE)],
        task_serializer="json",
        accept_content=["json"],
        # The filesystem transport has no fanout exchange, so no remote control there; the
        # database heartbeat (worker.heartbeat) tells the API which workers are alive.
        worker_enable_remote_control=not settings.embedded_broker,
        worker_send_task_events=False,
        worker_hijack_root_logger=False,
    )
    return app


app = make_celery(get_settings())


@lru_cache
def _publisher_for(broker_url: str, var_dir: str) -> Celery:
    return make_celery(get_settings())


def publisher() -> Celery:
    """The Celery app for the current settings (the API publishes with it; tests switch brokers)."""
    settings = get_settings()
    return _publisher_for(settings.broker_url, str(settings.var_dir))
