"""Hand a stored job to the Celery workers. Only the job id travels; the row holds everything."""

from __future__ import annotations

from backend.db.models import Job

#: the one Celery task name of the protocol between API and workers (tested as such)
RUN_JOB_TASK = "arthroplan.run_job"


def dispatch(job: Job) -> None:
    """Publish the job's id on its queue. Raises when the broker cannot be reached."""
    from worker.celery_app import publisher  # the Celery app only; no task or engine code is imported

    publisher().send_task(RUN_JOB_TASK, args=[str(job.id)], queue=job.queue, retry=True,
                  retry_policy={"max_retries": 2, "interval_start": 0.2, "interval_step": 0.5})
