"""Plans: a patient, an implant and activities; creating one starts its jobs (predictions first,
then the cup optimisation over all activities combined)."""

from __future__ import annotations

import logging
import uuid
from datetime import UTC, datetime

from fastapi import APIRouter, HTTPException, Request, Response
from fastapi.exceptions import RequestValidationError
from pydantic import ValidationError
from sqlalchemy import select

from backend.api.audit import audit
from backend.api.crud import get_owned
from backend.api.deps import CurrentPrincipal, SessionDep
from backend.api.etag import json_with_etag
from backend.api.pagination import Cursor, Limit, paginate
from backend.db.models import HipImplant, Job, JobArtifact, JobStatus, Patient, Plan, PlanStatus
from backend.jobs import inverse, predictive
from backend.jobs import plans as flow
from backend.jobs.cup_optimisation import patient_defaults, upload_fetcher
from backend.jobs.motions import MotionInput, MotionInputError, load_motions
from backend.jobs.dispatch import dispatch
from backend.jobs.lifecycle import job_finished, publish_jobs
from backend.schemas.common import Page
from backend.schemas.jobs import JobPublic
from backend.schemas.plans import PlanCreate, PlanPublic, PlanResult

router = APIRouter(prefix="/plans", tags=["plans"])
log = logging.getLogger(__name__)


def plan_public(session, plan: Plan) -> PlanPublic:  # noqa: ANN001
    jobs = flow.plan_jobs(session, plan.id)
    fraction, message = flow.progress(plan, jobs)
    return PlanPublic(id=plan.id, organisation_id=plan.organisation_id, patient_id=plan.patient_id,
                      hip_implant_id=plan.hip_implant_id, name=plan.name, status=plan.status, progress=fraction,
                      progress_message=message, specification=plan.specification,
                      jobs=[JobPublic.model_validate(j) for j in jobs], created_at=plan.created_at,
                      finished_at=plan.finished_at)


def _check_activity(index: int, check, params, session, principal, patient: Patient,  # noqa: ANN001
                    suffix: str = "") -> None:
    """A job kind's reference check for activity ``index``; its "field: message" refusal becomes a
    422 at ``activities.<index>.<field>``."""
    try:
        check(params, session, principal.organisation_id, patient.id)
    except (LookupError, ValueError) as exc:
        field, _, message = str(exc).strip("'\"").partition(": ")
        raise RequestValidationError([{"loc": ("body", "activities", index, field),
                                       "msg": (message or field) + suffix, "type": "value_error"}]) from exc


def _validate_activities(session, principal, spec: dict, patient: Patient) -> None:  # noqa: ANN001
    """Refuse now what a later step could not use: unknown conditions, unreadable uploads."""
    uploaded: list[tuple[int, MotionInput]] = []
    for index, activity in enumerate(spec["activities"]):
        if activity["type"] == "predicted":
            try:
                params = flow.prediction_parameters(activity, patient)
            except ValidationError as exc:
                raise RequestValidationError([{**e, "loc": ("body", "activities", index, *e["loc"])}
                                              for e in exc.errors(include_url=False)]) from exc
            # the seat defaults to the patient's chair: say so when that is what the model refuses
            source = "" if activity.get("chair_height_m") is not None else " (the patient's chair height)"
            _check_activity(index, predictive.check_references, params, session, principal, patient, source)
        elif activity["type"] == "recorded":
            _check_activity(index, inverse.check_references, flow.inverse_parameters(activity), session,
                            principal, patient)
        else:
            fields = {k: v for k, v in activity.items() if k != "type"} | {"name": flow.activity_name(activity)}
            uploaded.append((index, MotionInput.model_validate(fields)))
    if uploaded:
        side, body_weight_N = patient_defaults(session, patient.id)
        try:
            load_motions([m for _, m in uploaded], upload_fetcher(session, principal.organisation_id), side,
                         body_weight_N, loc=("activities",), indices=[i for i, _ in uploaded])
        except MotionInputError as exc:
            raise RequestValidationError([{"loc": ("body", *exc.loc), "msg": str(exc), "type": "value_error"}]) from exc


@router.post("", response_model=PlanPublic, status_code=202)
def create_plan(*, session: SessionDep, principal: CurrentPrincipal, request: Request, body: PlanCreate):
    """Create a plan and start its jobs; follow it with GET /plans/{id}."""
    patient = get_owned(session, Patient, body.patient_id, principal, "Patient")
    if body.hip_implant_id is not None:
        get_owned(session, HipImplant, body.hip_implant_id, principal, "Hip implant")
    plan = Plan(organisation_id=principal.organisation_id, patient_id=patient.id, hip_implant_id=body.hip_implant_id,
                name=body.name or f"{patient.external_id} {datetime.now(UTC):%Y-%m-%d}",
                specification=body.model_dump(mode="json"), owner_user_id=principal.user_id,
                owner_api_key_id=principal.api_key_id, status=PlanStatus.running)
    _validate_activities(session, principal, plan.specification, patient)
    session.add(plan)
    session.flush()
    jobs = flow.first_jobs(session, plan, patient)
    session.add_all(jobs)
    audit(session, principal, "create", "plan", plan.id, request, detail=f"patient {patient.external_id}")
    session.commit()  # workers must find the rows before the messages
    try:
        for job in jobs:
            dispatch(job)
    except Exception as exc:  # noqa: BLE001
        log.exception("could not publish the jobs of plan %s", plan.id)
        for job in jobs:
            if job.status == JobStatus.queued:
                job.status, job.finished_at = JobStatus.failed, datetime.now(UTC)
                job.error = "The job queue could not be reached, so the plan was not started."
        plan.status, plan.finished_at = PlanStatus.failed, datetime.now(UTC)
        session.commit()
        raise HTTPException(503, detail="broker: the job queue is unavailable; the plan was not started") from exc
    return plan_public(session, plan)


@router.get("", response_model=Page[PlanPublic])
def list_plans(*, session: SessionDep, principal: CurrentPrincipal, limit: Limit = 20, cursor: Cursor = None,
               patient_id: uuid.UUID | None = None, status: PlanStatus | None = None):
    """Plans, newest first."""
    stmt = select(Plan).where(Plan.organisation_id == principal.organisation_id)
    if patient_id:
        stmt = stmt.where(Plan.patient_id == patient_id)
    if status:
        stmt = stmt.where(Plan.status == status)
    rows, count, next_cursor = paginate(session, stmt, Plan, limit, cursor)
    return Page(data=[plan_public(session, p) for p in rows], count=count, next_cursor=next_cursor)


@router.get("/{plan_id}", response_model=PlanPublic)
def read_plan(*, session: SessionDep, principal: CurrentPrincipal, request: Request, plan_id: uuid.UUID):
    """A plan with its jobs, overall status and progress."""
    plan = get_owned(session, Plan, plan_id, principal, "Plan")
    audit(session, principal, "view", "plan", plan.id, request)
    return plan_public(session, plan)


@router.post("/{plan_id}/cancel", response_model=PlanPublic)
def cancel_plan(*, session: SessionDep, principal: CurrentPrincipal, request: Request, plan_id: uuid.UUID):
    """Cancel a running plan and its unfinished jobs."""
    plan = get_owned(session, Plan, plan_id, principal, "Plan")
    if plan.status != PlanStatus.running:
        raise HTTPException(409, detail=f"status: the plan has already {plan.status.value}")
    now = datetime.now(UTC)
    cancelled = [j for j in flow.plan_jobs(session, plan.id) if not j.status.terminal]
    for job in cancelled:
        job.status, job.finished_at, job.progress_message = JobStatus.cancelled, now, "Cancelled by " + principal.label
    audit(session, principal, "cancel", "plan", plan.id, request)
    session.commit()
    for job in cancelled:
        job_finished(job.id)
    session.refresh(plan)
    return plan_public(session, plan)


@router.post("/{plan_id}/retry", response_model=PlanPublic, status_code=202)
def retry_plan(*, session: SessionDep, principal: CurrentPrincipal, request: Request, plan_id: uuid.UUID):
    """Resume a failed or cancelled plan: steps that did not succeed run again, the rest are reused."""
    plan = get_owned(session, Plan, plan_id, principal, "Plan")
    if plan.status not in (PlanStatus.failed, PlanStatus.cancelled):
        raise HTTPException(409, detail=f"status: only failed or cancelled plans can be retried, not {plan.status.value}")
    jobs = flow.retry(session, plan)
    audit(session, principal, "retry", "plan", plan.id, request)
    session.commit()
    publish_jobs(jobs)
    session.refresh(plan)
    return plan_public(session, plan)


def _succeeded_plan(session, principal, plan_id: uuid.UUID) -> tuple[Plan, list[Job]]:  # noqa: ANN001
    plan = get_owned(session, Plan, plan_id, principal, "Plan")
    if plan.status != PlanStatus.succeeded:
        raise HTTPException(409, detail=f"status: the plan is {plan.status.value}; results exist once it has succeeded")
    return plan, flow.plan_jobs(session, plan.id)


def plan_result(session, plan: Plan, jobs: list[Job]) -> PlanResult:  # noqa: ANN001
    cup = next(j for j in jobs if j.plan_step == flow.CUP_STEP)
    predicted = {}
    for job in jobs:
        if job.plan_step and job.plan_step.startswith(flow.PREDICT_PREFIX) and job.result:  # not recorded ones
            predicted[job.plan_step.removeprefix(flow.PREDICT_PREFIX)] = {
                "job_id": str(job.id), **{k: v for k, v in job.result.items() if k != "frames"}}
    names = session.scalars(select(JobArtifact.name).where(JobArtifact.job_id == cup.id)).all()
    return PlanResult(plan_id=plan.id, status=plan.status, optima_table=cup.result["optima_table"],
                      cup={"job_id": str(cup.id), **cup.result}, predicted_motions=predicted,
                      artifacts=[f"jobs/{cup.id}/artifacts/{n}" for n in names])


@router.get("/{plan_id}/result", response_model=PlanResult, responses={304: {"description": "Not modified"}})
def read_plan_result(*, session: SessionDep, principal: CurrentPrincipal, request: Request, plan_id: uuid.UUID):
    """Optima table, grids, tilt study and predicted motions of a succeeded plan (``ETag`` aware)."""
    plan, jobs = _succeeded_plan(session, principal, plan_id)
    audit(session, principal, "view", "plan-result", plan.id, request)
    return json_with_etag(request, plan_result(session, plan, jobs))


@router.get("/{plan_id}/report.pdf", response_class=Response, responses={200: {"content": {"application/pdf": {}}}})
def read_plan_report(*, session: SessionDep, principal: CurrentPrincipal, request: Request, plan_id: uuid.UUID):
    """The planning report for the record (PDF): patient, implant, activities, maps, table, assumptions."""
    from backend.reports import plan_report_pdf

    plan, jobs = _succeeded_plan(session, principal, plan_id)
    patient = session.get(Patient, plan.patient_id)
    result = plan_result(session, plan, jobs)
    cup = next(j for j in jobs if j.plan_step == flow.CUP_STEP)
    images = {a.name: a.content for a in session.scalars(select(JobArtifact).where(JobArtifact.job_id == cup.id))
              if a.name.endswith(".png")}
    pdf = plan_report_pdf(plan, patient, result, images, generated_by=principal.label)
    audit(session, principal, "export", "plan", plan.id, request, detail="report.pdf")
    filename = f"arthroplan-{patient.external_id}-{plan.created_at:%Y%m%d}.pdf"
    return Response(pdf, media_type="application/pdf", headers={"Content-Disposition": f'attachment; filename="{filename}"'})
