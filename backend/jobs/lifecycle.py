"""What follows a job's end, wherever it ended (in a worker, or cancelled through the API):
its ``job.finished`` webhooks, and the next step of its plan."""

from __future__ import annotations

import logging
import uuid
from datetime import UTC, datetime

from backend.db.models import Job, JobStatus
from backend.db.session import session_scope
from backend.jobs.dispatch import dispatch
from backend.jobs.plans import advance
from backend.webhooks import emit, job_payload, plan_payload, publish

log = logging.getLogger(__name__)


def job_finished(job_id: uuid.UUID) -> None:
    """Record the consequences in one transaction, then publish them."""
    with session_scope() as session:
        job = session.get(Job, job_id)
        if job is None or not job.status.terminal:
            return
        deliveries = emit(session, job.organisation_id, "job.finished", job_payload(job))
        next_jobs, finished_plan = advance(session, job.plan_id) if job.plan_id else ([], None)
        if finished_plan is not None:
            deliveries += emit(session, finished_plan.organisation_id, "plan.finished", plan_payload(finished_plan))
    publish_jobs(next_jobs)
    publish(deliveries)


def publish_jobs(jobs: list[Job]) -> None:
    """Publish committed jobs; one the broker refuses fails (and so does its plan) instead of
    staying queued with nobody to run it."""
    for job in jobs:
        try:
            dispatch(job)
        except Exception:  # noqa: BLE001
            log.exception("could not publish job %s", job.id)
            with session_scope() as session:
                stuck = session.get(Job, job.id)
                stuck.status, stuck.finished_at = JobStatus.failed, datetime.now(UTC)
                stuck.error = "The job queue could not be reached, so this step was not started. Please retry."
            job_finished(job.id)
