"""Jobs: create (validated per kind), follow, cancel, retry, read results."""

from __future__ import annotations

import logging
import uuid

from collections.abc import Callable, Coroutine
from typing import Any

from fastapi import APIRouter, Request, Response
from fastapi.exceptions import RequestValidationError
from fastapi.routing import APIRoute
from pydantic import ValidationError
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.api.audit import audit
from backend.api.crud import get_owned
from backend.api.deps import CurrentPrincipal, Principal, SessionDep
from backend.api.etag import json_with_etag
from backend.api.pagination import Cursor, Limit, paginate
from backend.core.errors import FieldError
from backend.core.fields import IsoDatetime
from backend.db.models import Job, JobArtifact, JobStatus, Patient
from backend.jobs import state
from backend.jobs.contract import CheckContext, JobParameters
from backend.jobs.kinds import JOB_KINDS
from backend.schemas.common import Page
from backend.schemas.knee_scene import KneeScene
from backend.schemas.jobs import (
    JOB_RESULT_TYPES,
    ConditionPublic,
    JobCreate,
    JobKindPublic,
    JobPublic,
    JobResult,
    job_create_errors,
    unknown_kind_error,
)
from engine.condition_names import CONDITION_NAMES, PROFILE_CONDITIONS
from engine.knee.constants import SCENE_FILE



class _JobCreateRoute(APIRoute):
    """A route whose body is ``JobCreate`` (a union told apart by ``kind``) answers its 422s with the
    API's locs (``body.parameters.steps``, ``body.kind``), not pydantic's (``body.diagnostic.…``)."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()

        async def route_handler(request: Request) -> Response:
            try:
                return await handler(request)
            except RequestValidationError as exc:
                raise RequestValidationError(job_create_errors(list(exc.errors())), body=exc.body,
                                             endpoint_ctx=exc.endpoint_ctx) from exc

        return route_handler


router = APIRouter(prefix="/jobs", tags=["jobs"], route_class=_JobCreateRoute)
log = logging.getLogger(__name__)


@router.get("/kinds", response_model=list[JobKindPublic])
def list_job_kinds(*, principal: CurrentPrincipal):
    """The job kinds this server runs, with the JSON schemas of their parameters and results."""
    implied_by = {name: flag for flag, name in PROFILE_CONDITIONS.items()}
    conditions = [ConditionPublic(name=n, implied_by_profile_flag=implied_by.get(n)) for n in CONDITION_NAMES]
    return [
        JobKindPublic(name=k.name, queue=k.queue, description=k.description,
                      parameters_schema=k.parameters.model_json_schema(), result_schema=k.result.model_json_schema(),
                      conditions=conditions if k.name == "predictive_simulation" else None)
        for k in JOB_KINDS.values()
    ]


def validate_parameters(kind_name: str, parameters: dict) -> JobParameters:
    """The parameters validated against the kind's schema; 422 naming the field otherwise."""
    kind = JOB_KINDS.get(kind_name)
    if kind is None:
        raise RequestValidationError([unknown_kind_error(kind_name)])
    try:
        return kind.parameters.model_validate(parameters)
    except ValidationError as exc:
        raise RequestValidationError([
            {**err, "loc": ("body", "parameters", *err["loc"])} for err in exc.errors(include_url=False)
        ]) from exc


def check_references(kind: str, params: JobParameters, session: Session, organisation_id: uuid.UUID,
                     patient_id: uuid.UUID | None) -> None:
    """Referenced records and files must exist in the caller's organisation and be readable."""
    check = JOB_KINDS[kind].check
    if check is None:
        return
    try:
        check(params, CheckContext(session, organisation_id, patient_id))
    except FieldError as exc:
        raise exc.within("body", "parameters") from exc


def submit_job(session: SessionDep, principal: Principal, kind: str, params: JobParameters,
               patient_id: uuid.UUID | None) -> Job:
    """Store a job whose parameters are validated, commit it, then publish it; a broker failure marks
    it failed (503)."""
    patient = None if patient_id is None else get_owned(session, Patient, patient_id, principal, "Patient")
    check_references(kind, params, session, principal.organisation_id, patient_id)
    job = Job(
        organisation_id=principal.organisation_id, owner_user_id=principal.user_id,
        owner_api_key_id=principal.api_key_id, patient_id=patient_id, kind=kind,
        parameters=params.model_dump(mode="json"), patient_profile=None if patient is None else patient.profile(),
        queue=JOB_KINDS[kind].queue, status=JobStatus.queued,
    )
    session.add(job)
    session.commit()  # the worker must find the row before it gets the message
    if state.publish_jobs([job]):
        session.refresh(job)
        raise FieldError("broker", "the job queue is unavailable; the job was not started", 503)
    return job


@router.post("", response_model=JobPublic, status_code=202)
def create_job(*, session: SessionDep, principal: CurrentPrincipal, body: JobCreate):
    """Queue a job; follow it with GET /jobs/{id}."""
    job = body.root
    return submit_job(session, principal, job.kind, job.parameters, job.patient_id)


@router.get("", response_model=Page[JobPublic])
def list_jobs(
    *, session: SessionDep, principal: CurrentPrincipal, limit: Limit = 50, cursor: Cursor = None,
    status: JobStatus | None = None, kind: str | None = None, patient_id: uuid.UUID | None = None,
    created_after: IsoDatetime | None = None,
):
    """Jobs of the caller's organisation, newest first, with optional filters."""
    stmt = where_equal(select(Job).where(Job.organisation_id == principal.organisation_id),
                       (Job.status, status), (Job.kind, kind), (Job.patient_id, patient_id))
    if created_after:
        stmt = stmt.where(Job.created_at >= created_after)
    rows, count, next_cursor = paginate(session, stmt, Job, limit, cursor)
    return Page(data=rows, count=count, next_cursor=next_cursor)


@router.get("/{job_id}", response_model=JobPublic)
def read_job(*, session: SessionDep, principal: CurrentPrincipal, job_id: uuid.UUID):
    """One job: status, progress and provenance."""
    return get_owned(session, Job, job_id, principal, "Job")


@router.post("/{job_id}/cancel", response_model=JobPublic)
def cancel_job(*, session: SessionDep, principal: CurrentPrincipal, job_id: uuid.UUID):
    """Cancel a queued or running job; a running job stops at its next progress report."""
    return cancel(session, get_owned(session, Job, job_id, principal, "Job"), principal)


def where_equal(stmt, *conditions):  # noqa: ANN001, ANN201
    """``stmt`` filtered by each (column, value) whose value was given."""
    for column, value in conditions:
        if value is not None:
            stmt = stmt.where(column == value)
    return stmt


def cancel(session: Session, job: Job, principal: Principal, detail: str = "") -> Job:
    """Cancel a queued or running job (409 if it has finished); a running one stops at its next
    progress report. Its webhooks fire and its plan stops."""
    if job.status.terminal:
        raise FieldError("status", f"the job has already {job.status.value}", 409)
    audit(session, principal, "cancel", "job", job.id, detail=detail)
    state.cancel_and_follow(session, [job], "Cancelled by " + principal.label)
    session.refresh(job)
    return job


@router.post("/{job_id}/retry", response_model=JobPublic, status_code=202)
def retry_job(*, session: SessionDep, principal: CurrentPrincipal, job_id: uuid.UUID):
    """Start a new job with the same kind and parameters as a failed or cancelled one."""
    job = get_owned(session, Job, job_id, principal, "Job")
    if job.status not in (JobStatus.failed, JobStatus.cancelled):
        raise FieldError("status", f"only failed or cancelled jobs can be retried, not {job.status.value}", 409)
    return submit_job(session, principal, job.kind, validate_parameters(job.kind, job.parameters), job.patient_id)


@router.get("/{job_id}/result", response_model=JobResult, responses={304: {"description": "Not modified"}})
def read_job_result(*, session: SessionDep, principal: CurrentPrincipal, request: Request, job_id: uuid.UUID):
    """The stored result of a succeeded job (409 while it is not); ``ETag`` / ``If-None-Match``."""
    job = get_owned(session, Job, job_id, principal, "Job")
    if job.status != JobStatus.succeeded or job.result is None:
        reason = f": {job.error}" if job.error else ""
        raise FieldError("status", f"the job is {job.status.value}, no result{reason}", 409)
    try:
        typed = JOB_RESULT_TYPES[job.kind](job_id=job.id, kind=job.kind, result=job.result)
    except ValidationError as exc:  # stored before the kind's result model changed
        raise FieldError("status", "this result was stored in an older format; retry the job to recompute it",
                         409) from exc
    return json_with_etag(request, typed)


@router.get("/{job_id}/artifacts/" + SCENE_FILE, response_model=KneeScene,
            responses={404: {"description": "Not a knee job, or one stored before the 3D view existed"}})
def read_knee_scene(*, session: SessionDep, principal: CurrentPrincipal, job_id: uuid.UUID):
    """A knee job's 3D scene (component meshes, contact spheres, ligament lines per frame), as the
    worker validated and stored it; the file ``read_job_artifact`` also serves."""
    return _artifact_response(session, principal, job_id, SCENE_FILE)


@router.get("/{job_id}/artifacts/{name}", response_class=Response,
            responses={200: {"content": {"image/png": {}, "image/svg+xml": {}, "application/json": {}}}})
def read_job_artifact(*, session: SessionDep, principal: CurrentPrincipal, job_id: uuid.UUID, name: str):
    """A file the job produced, e.g. ``contours.png``/``.svg``, ``tilt-sweep.png``/``.svg`` or a knee
    job's ``knee-scene.json`` (the 3D view, typed by ``read_knee_scene``)."""
    return _artifact_response(session, principal, job_id, name)


def _artifact_response(session: Session, principal: Principal, job_id: uuid.UUID, name: str) -> Response:
    """The stored bytes as they are (a scene is not parsed and re-serialised on the way out)."""
    job = get_owned(session, Job, job_id, principal, "Job")
    artifact = session.get(JobArtifact, (job.id, name))
    if artifact is None:
        names = session.scalars(select(JobArtifact.name).where(JobArtifact.job_id == job.id)).all()
        raise FieldError(("path", "name"), f"no artifact {name!r}; this job has {', '.join(names) or 'none'}", 404)
    return Response(artifact.content, media_type=artifact.media_type,
                    headers={"Cache-Control": "private, max-age=3600"})
