"""Celery tasks. There is one: run the job whose id the message carries.

The job row is claimed with a conditional UPDATE (only a ``queued`` job, or a ``running`` one whose
worker has died, can be claimed), so a redelivered message does nothing to a job that is finished or
alive elsewhere. Cancellation is a status change that the runner observes at its next progress report.
"""

from __future__ import annotations

import logging
import time
import traceback
import uuid
from datetime import UTC, datetime

from celery.exceptions import SoftTimeLimitExceeded
from sqlalchemy import delete, or_, update

from backend import webhooks
from backend.core.config import get_settings
from backend.core.errors import FieldError
from backend.db.models import Job, JobArtifact, JobStatus
from backend.db.session import session_scope
from backend.jobs.kinds import JOB_KINDS
from backend.jobs.queues import RUN_JOB_TASK
from backend.jobs.state import job_finished
from backend.version import code_version
from backend.webhooks import DELIVER_TASK
from worker import heartbeat, lease, reaper, warmup  # noqa: F401 - heartbeat, reaper and warmup register signal handlers
from worker.celery_app import app
from worker.db_retry import CONNECTION_ERRORS, waited_note, waiting_out_outages
from worker.runners import RUNNERS, JobCancelled, JobContext, JobFailed

log = logging.getLogger(__name__)


def claim(job_id: uuid.UUID, hostname: str) -> Job | None:
    """Mark the job running on this worker; None if someone else owns it or it is terminal."""
    now = datetime.now(UTC)
    with session_scope() as session:
        job = session.get(Job, job_id)
        if job is None:
            log.warning("job %s does not exist; message dropped", job_id)
            return None
        claimable = [Job.status == JobStatus.queued]
        if job.status == JobStatus.running and _lease_expired(job, now):
            claimable.append(Job.status == JobStatus.running)  # redelivered after its worker died
        return lease.claimed(session, job, update(Job).where(Job.id == job_id, or_(*claimable)).values(
            status=JobStatus.running, started_at=now, worker_host=hostname, code_version=code_version(),
            attempts=Job.attempts + 1, progress=0.0, progress_message="Started", lease_expires_at=lease.lease_until(),
        ))


def _lease_expired(job: Job, now: datetime) -> bool:
    """The process running it stopped renewing its lease (``worker.lease``)."""
    return job.lease_expires_at is None or job.lease_expires_at < now


def finish(job_id: uuid.UUID, status: JobStatus, *, started: float, result=None, error: str | None = None,  # noqa: ANN001
           message: str = "", artifacts: dict[str, tuple[str, bytes]] | None = None, attempt: int | None = None,
           database_wait_s: float = 0.0) -> str:
    """Write the outcome (and a succeeded job's artifacts) in one transaction, unless the job left
    ``running`` meanwhile (e.g. it was cancelled). The write waits out a database outage
    (``worker.db_retry``); a job that waited for the database (``database_wait_s`` while it ran, or
    this write) says so in its final message."""
    duration_s = time.perf_counter() - started

    def write(waited_s: float) -> str:
        values = {"status": status, "finished_at": datetime.now(UTC), "duration_s": duration_s,
                  "result": result, "error": error, "lease_expires_at": None}
        text = message or ("Done" if status == JobStatus.succeeded else "")
        if database_wait_s + waited_s >= 1.0:
            text = f"{text or status.value.capitalize()} ({waited_note(database_wait_s + waited_s)})"
        if status == JobStatus.succeeded:
            values["progress"] = 1.0
        if text:
            values["progress_message"] = text[:500]
        with session_scope() as session:
            mine = [Job.attempts == attempt] if attempt is not None else []  # not a re-run started after a lost lease
            won = session.execute(update(Job).where(Job.id == job_id, Job.status == JobStatus.running, *mine)
                                  .values(**values)).rowcount
            if won and artifacts:
                session.execute(delete(JobArtifact).where(JobArtifact.job_id == job_id))
                session.add_all(JobArtifact(job_id=job_id, name=name, media_type=media_type, content=content)
                                for name, (media_type, content) in artifacts.items())
            session.execute(  # record how long a cancelled job ran
                update(Job).where(Job.id == job_id, Job.status == JobStatus.cancelled, Job.duration_s.is_(None))
                .values(duration_s=duration_s)
            )
        return status.value if won else "already-finished"

    return waiting_out_outages(write, f"the outcome of job {job_id}")


def failure_message(exc: Exception) -> str:
    """The job's error in words: the runner's verdict or the input problem as it was phrased;
    anything else is a fault of ours, whose details stay in the worker log."""
    if isinstance(exc, (JobFailed, FieldError, ValueError, LookupError)):
        return str(exc)
    if isinstance(exc, CONNECTION_ERRORS):
        return (f"The database did not answer for more than {get_settings().db_outage_retry_s:.0f} s while the job "
                "ran, so it was stopped. Please retry.")
    return (f"An internal error stopped the job ({type(exc).__name__}); the details are in the worker's log. "
            "Please retry, and contact support if it happens again.")


def stored_result(kind_name: str, output: object) -> dict:
    """The JSON stored for a runner's ``output``, which must be an instance of its kind's result
    model (a runner returning anything else is a bug of ours, not the user's input)."""
    model = JOB_KINDS[kind_name].result
    if not isinstance(output, model):
        raise TypeError(f"the {kind_name} runner returned {type(output).__name__}, not {model.__name__}")
    return output.model_dump(mode="json")


@app.task(name=RUN_JOB_TASK, bind=True, Request="worker.lease:LeaseReleasingRequest")
def run_job(self, job_id: str) -> str:  # noqa: ANN001
    job = claim(uuid.UUID(job_id), self.request.hostname or "unknown")
    if job is None:
        return "skipped"
    started = time.perf_counter()
    ctx = JobContext(job_id=job.id, organisation_id=job.organisation_id, patient_id=job.patient_id)
    try:
        kind = JOB_KINDS[job.kind]
        params = kind.parameters.model_validate(job.parameters)
        with lease.held(job.id):
            output = RUNNERS[job.kind](params, ctx)
        # the stored result is the kind's result model (and so what the OpenAPI spec says)
        result = stored_result(job.kind, output)
    except JobCancelled:
        outcome = finish(job.id, JobStatus.cancelled, started=started, attempt=job.attempts, message="Cancelled")
    except SoftTimeLimitExceeded:
        outcome = finish(job.id, JobStatus.failed, started=started, attempt=job.attempts,
                         error="The job took longer than the time limit and was stopped.")
    except Exception as exc:  # noqa: BLE001 - every failure is recorded on the row, never swallowed
        log.error("job %s (%s) failed:\n%s", job.id, job.kind, traceback.format_exc())
        outcome = finish(job.id, JobStatus.failed, started=started, attempt=job.attempts, error=failure_message(exc),
                         database_wait_s=ctx.database_wait_s)
    else:
        outcome = finish(job.id, JobStatus.succeeded, started=started, attempt=job.attempts, result=result,
                         artifacts=ctx.artifacts, database_wait_s=ctx.database_wait_s)
    if outcome != "already-finished":  # else whoever ended it (e.g. a cancel) has run the follow-up
        waiting_out_outages(lambda _waited_s: job_finished(job.id), f"the follow-up of job {job.id}")
    return outcome


@app.task(name=DELIVER_TASK, bind=True)
def deliver_webhook(self, delivery_id: str, only_if_waiting: bool = False) -> str:  # noqa: ANN001
    """One attempt at a webhook delivery (``backend.webhooks.deliver``)."""
    return webhooks.deliver(uuid.UUID(delivery_id), only_if_waiting=only_if_waiting)
