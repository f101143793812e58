"""Plans: a patient and a hip part (an implant and activities), a knee part, or both; creating one
starts its jobs (hip: predictions first, then the cup optimisation over all activities combined;
knee: the co-simulated evaluation, then the sensitivity and the placement optimisation)."""

from __future__ import annotations

import logging
import uuid
from datetime import UTC, datetime
from typing import Literal

from fastapi import APIRouter, Query, Request, Response
from fastapi.exceptions import RequestValidationError
from pydantic import ValidationError
from sqlalchemy import select

from backend.api.audit import audit
from backend.api.crud import get_owned
from backend.api.deps import CurrentPrincipal, SessionDep
from backend.api.etag import json_with_etag
from backend.api.pagination import Cursor, Limit, paginate
from backend.core.errors import FieldError
from backend.db.models import HipImplant, Job, JobArtifact, Patient, Plan, PlanStatus
from backend.jobs import plans as flow
from backend.jobs import state
from backend.jobs.contract import CheckContext
from backend.jobs.kinds import JOB_KINDS
from backend.jobs.kinds.cup_optimisation import patient_defaults, upload_fetcher
from backend.jobs.kinds.knee_evaluation import ROTATION_DOFS
from backend.jobs.motions import MotionInput, load_motions
from backend.schemas.common import Page
from backend.schemas.jobs import JobPublic
from backend.schemas.plans import (
    DisplacementRow,
    KneeSummary,
    PlanCreate,
    PlanKneeResult,
    PlanPublic,
    PlanResult,
    PlanResultSummary,
    PredictedMotionSummary,
    RecordedMotion,
)
from engine.knee.recommendation import recommend

router = APIRouter(prefix="/plans", tags=["plans"])
log = logging.getLogger(__name__)


def plan_public(session, plan: Plan) -> PlanPublic:
    jobs = flow.plan_jobs(session, plan.id)
    fraction, message, left_s = flow.progress(plan, jobs, flow.step_costs_s(session, plan.created_at))
    return PlanPublic(id=plan.id, organisation_id=plan.organisation_id, patient_id=plan.patient_id,
                      hip_implant_id=plan.hip_implant_id, name=plan.name, status=plan.status, progress=fraction,
                      progress_message=message, specification=plan.specification,
                      jobs=[JobPublic.model_validate(j) for j in jobs], created_at=plan.created_at,
                      finished_at=plan.finished_at, review_reason=plan.review_reason,
                      estimated_remaining_s=left_s)


def _check_activity(index: int, kind: str, params, ctx: CheckContext, suffix: str = "") -> None:
    """A job kind's check for activity ``index``; its refusal is a 422 at ``activities.<index>.<field>``."""
    try:
        JOB_KINDS[kind].check(params, ctx)
    except FieldError as exc:
        raise FieldError(exc.loc, exc.msg + suffix).within("body", "activities", index) from exc


def _validation_error(exc: ValidationError, *prefix: str | int) -> RequestValidationError:
    return RequestValidationError([{**e, "loc": (*prefix, *e["loc"])} for e in exc.errors(include_url=False)])


def _validate_activities(session, principal, plan: Plan, patient: Patient) -> None:
    """Refuse now what a later step could not use: unknown conditions, unreadable uploads, and
    cup parameters the cup job would refuse once the predictions are done."""
    ctx = CheckContext(session, principal.organisation_id, patient.id)
    uploaded: list[tuple[int, MotionInput]] = []
    for index, activity in enumerate(plan.specification["activities"]):
        if activity["type"] == "predicted":
            try:
                params = flow.prediction_parameters(activity, patient)
            except ValidationError as exc:
                raise _validation_error(exc, "body", "activities", index) from exc
            # the seat defaults to the patient's chair: say so when that is what the model refuses
            source = "" if activity.get("chair_height_m") is not None else " (the patient's chair height)"
            _check_activity(index, "predictive_simulation", params, ctx, source)
        elif activity["type"] == "recorded":
            _check_activity(index, "hip_inverse_dynamics", flow.inverse_parameters(activity), ctx)
        else:
            fields = {k: v for k, v in activity.items() if k != "type"} | {"name": flow.activity_name(activity)}
            uploaded.append((index, MotionInput.model_validate(fields)))
    if uploaded:
        side, body_weight_N = patient_defaults(session, patient.id)
        try:
            load_motions([m for _, m in uploaded], upload_fetcher(session, principal.organisation_id), side,
                         body_weight_N, loc=("activities",), indices=[i for i, _ in uploaded])
        except FieldError as exc:
            raise exc.within("body") from exc
    if not flow.has_hip(plan.specification):
        return
    # the cup step's parameters, with stand-ins for the jobs that will produce the frames
    stand_ins = {flow.step_of(a): uuid.uuid4() for a in plan.specification["activities"] if a["type"] in flow.PREREQUISITES}
    try:
        flow.cup_parameters(plan, stand_ins)
    except ValidationError as exc:
        raise _validation_error(exc, "body") from exc


def _validate_knee(session, principal, plan: Plan, patient: Patient) -> None:
    """The knee steps' parameters and the evaluation's checks (422 at ``body.knee.<field>``)."""
    if not flow.has_knee(plan.specification):
        return
    stand_in = uuid.uuid4()  # the evaluation job that will produce the loads
    for step in flow.KNEE_STEPS:
        try:
            flow.knee_parameters(plan.specification, step, None if step == flow.KNEE_EVALUATION_STEP
                                          else stand_in)
        except ValidationError as exc:
            raise _validation_error(exc, "body", "knee") from exc
    try:
        JOB_KINDS["knee_evaluation"].check(flow.knee_parameters(plan.specification, flow.KNEE_EVALUATION_STEP),
                                           CheckContext(session, principal.organisation_id, patient.id))
    except FieldError as exc:
        raise exc.within("body", "knee") from exc


@router.post("", response_model=PlanPublic, status_code=202)
def create_plan(*, session: SessionDep, principal: CurrentPrincipal, request: Request, body: PlanCreate):
    """Create a plan and start its jobs; follow it with GET /plans/{id}."""
    patient = get_owned(session, Patient, body.patient_id, principal, "Patient")
    if body.hip_implant_id is not None:
        get_owned(session, HipImplant, body.hip_implant_id, principal, "Hip implant")
    plan = Plan(organisation_id=principal.organisation_id, patient_id=patient.id, hip_implant_id=body.hip_implant_id,
                name=body.name or f"{patient.external_id} {datetime.now(UTC):%Y-%m-%d}",
                specification=body.model_dump(mode="json"), patient_profile=patient.profile(),
                owner_user_id=principal.user_id,
                owner_api_key_id=principal.api_key_id, status=PlanStatus.running)
    _validate_activities(session, principal, plan, patient)
    _validate_knee(session, principal, plan, patient)
    session.add(plan)
    session.flush()
    jobs = flow.first_jobs(session, plan, patient)
    session.add_all(jobs)
    audit(session, principal, "create", "plan", plan.id, request, detail=f"patient {patient.external_id}")
    session.commit()  # workers must find the rows before the messages
    if state.publish_jobs(jobs):
        session.refresh(plan)
        raise FieldError("broker", "the job queue is unavailable; the plan was not started", 503)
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
        raise FieldError("status", f"the plan has already {plan.status.value}", 409)
    cancelled = [j for j in flow.plan_jobs(session, plan.id) if not j.status.terminal]
    audit(session, principal, "cancel", "plan", plan.id, request)
    state.cancel_and_follow(session, cancelled, "Cancelled by " + principal.label)
    session.refresh(plan)
    return plan_public(session, plan)


@router.post("/{plan_id}/retry", response_model=PlanPublic, status_code=202)
def retry_plan(*, session: SessionDep, principal: CurrentPrincipal, request: Request, plan_id: uuid.UUID):
    """Resume a failed or cancelled plan: steps that did not succeed run again, the rest are reused."""
    plan = get_owned(session, Plan, plan_id, principal, "Plan")
    if plan.status not in (PlanStatus.failed, PlanStatus.cancelled):
        raise FieldError("status", f"only failed or cancelled plans can be retried, not {plan.status.value}", 409)
    jobs = flow.retry(session, plan)
    audit(session, principal, "retry", "plan", plan.id, request)
    session.commit()
    state.publish_jobs(jobs)
    session.refresh(plan)
    return plan_public(session, plan)


def _succeeded_plan(session, principal, plan_id: uuid.UUID) -> tuple[Plan, list[Job]]:
    plan = get_owned(session, Plan, plan_id, principal, "Plan")
    if plan.status not in flow.RESULT_STATUSES:
        raise FieldError("status", f"the plan is {plan.status.value}; results exist once it has succeeded "
                                   "(or finished needing review)", 409)
    return plan, flow.plan_jobs(session, plan.id)


def plan_result(session, plan: Plan, jobs: list[Job]) -> PlanResult:
    cup = next((j for j in jobs if j.plan_step == flow.CUP_STEP), None)
    predicted, recorded = {}, {}
    for job in jobs:
        if job.plan_step and job.plan_step.startswith(flow.PREDICT_PREFIX) and job.result:
            predicted[job.plan_step.removeprefix(flow.PREDICT_PREFIX)] = {
                "job_id": job.id, **{k: v for k, v in job.result.items() if k not in ("frames", "join_frames")}}
        elif job.plan_step and job.plan_step.startswith(flow.INVERSE_PREFIX) and job.result:
            recorded[job.plan_step.removeprefix(flow.INVERSE_PREFIX)] = recorded_motion(job)
    names = [] if cup is None else session.scalars(select(JobArtifact.name).where(JobArtifact.job_id == cup.id)).all()
    try:
        return PlanResult(plan_id=plan.id, status=plan.status, review_reason=plan.review_reason,
                          recommendation=cup.result.get("recommendation") if cup else None,
                          optima_table=cup.result["optima_table"] if cup else [],
                          cup={"job_id": cup.id, **cup.result} if cup else None, predicted_motions=predicted,
                          recorded_motions=recorded, knee=knee_result({j.plan_step: j for j in jobs if j.plan_step in flow.KNEE_STEPS},
                                           (plan.patient_profile or {}).get("operated_side", "right")),
                          artifacts=[f"jobs/{cup.id}/artifacts/{n}" for n in names])
    except ValidationError as exc:  # stored before the kinds' result models changed
        raise FieldError("status", "this plan's results were stored in an older format; retry the plan's steps "
                                   "to recompute them", 409) from exc


def recorded_motion(job: Job) -> RecordedMotion:
    """A recorded activity's ``hip_inverse_dynamics`` result cut to what the page and the report read."""
    result = job.result
    return RecordedMotion(job_id=job.id, grf_source=result["grf_source"], **{
        k: result["summary"][k] for k in ("n_frames", "peak_hip_force_bw", "peak_time_s",
                                          "static_optimisation_converged")},
        **{k: result[k] for k in ("reactions", "hip_load_check", "hip_load_limitation")})


def knee_result(jobs: dict[str, Job], side: str) -> PlanKneeResult | None:
    """The knee part's recommendation in the surgeon's terms, from its three jobs' results, for the
    operated ``side`` (the engine's right knee, mirrored for a left one)."""
    if not jobs:
        return None
    evaluation, sensitivity, placement = (jobs[s] for s in flow.KNEE_STEPS)
    optimum = placement.result
    limits = {"mm": optimum["bounds_mm"], "deg": optimum["bounds_deg"]}
    rows = []
    for component in ("femoral", "tibial"):
        for dof, value in optimum["displacement"][component].items():
            unit = "deg" if dof in ROTATION_DOFS else "mm"
            rows.append(DisplacementRow(component=component, dof=dof, value=value, unit=unit,
                                        at_bound=abs(abs(value) - limits[unit]) < 1e-6))
    weights, targets = optimum["weights"], optimum["targets"]
    recommendation = recommend(optimum, (weights["w_LD"], weights["w_LB"], weights["w_VV"]),
                               (targets["I_LD"], targets["I_LB"], targets["alpha_VV_deg"]), sensitivity.result)
    return PlanKneeResult(
        converged=optimum["converged"] and sensitivity.result["converged"] and evaluation.result["converged"],
        side=side, recommendation=recommendation, recommended_displacement=rows, bands_before=optimum["bands_before"], bands_after=optimum["bands_after"],
        cost_before=optimum["cost_before"], cost_after=optimum["cost_after"], evaluation_job_id=evaluation.id,
        sensitivity_job_id=sensitivity.id, placement_job_id=placement.id, evaluation=evaluation.result,
        sensitivity=sensitivity.result, placement=optimum)


@router.get("/{plan_id}/result", response_model=PlanResult | PlanResultSummary,
            responses={304: {"description": "Not modified"}})
def read_plan_result(*, session: SessionDep, principal: CurrentPrincipal, request: Request, plan_id: uuid.UUID,
                     view: Literal["full", "summary"] = Query("full", description="summary: the recommendation, "
                                                              "optima table, knee displacement and band means "
                                                              "only (under 20 kB; schema PlanResultSummary)")):
    """Optima table, grids, tilt study and predicted motions of a finished plan (``ETag`` aware);
    ``view=summary`` for the few fields a hospital system keeps."""
    plan, jobs = _succeeded_plan(session, principal, plan_id)
    audit(session, principal, "view", "plan-result", plan.id, request)
    result = plan_result(session, plan, jobs)
    return json_with_etag(request, result_summary(result) if view == "summary" else result)


def result_summary(result: PlanResult) -> PlanResultSummary:
    """The full result cut to what an integrator keeps (``PlanResultSummary``)."""
    knee = result.knee
    return PlanResultSummary(
        plan_id=result.plan_id, status=result.status, review_reason=result.review_reason,
        recommendation=result.recommendation, optima_table=result.optima_table,
        mobility_effect=None if result.cup is None else result.cup.mobility_effect,
        predicted_motions={name: PredictedMotionSummary(**m.model_dump(include=set(PredictedMotionSummary.model_fields)))
                           for name, m in result.predicted_motions.items()},
        recorded_motions=result.recorded_motions,
        knee=None if knee is None else KneeSummary(
            converged=knee.converged, co_simulation=knee.evaluation.co_simulation,
            unconverged_frames=len(knee.evaluation.unconverged_frames), side=knee.side,
            recommendation=knee.recommendation, recommended_displacement=knee.recommended_displacement, bands_before=knee.bands_before,
            bands_after=knee.bands_after, evaluation_job_id=knee.evaluation_job_id,
            sensitivity_job_id=knee.sensitivity_job_id, placement_job_id=knee.placement_job_id),
        artifacts=result.artifacts)


def report_filename(plan: Plan) -> str:
    """The report's file name: the plan id and date, no patient identifier (the UI uses the same)."""
    return f"arthroplan-plan-{plan.id}-{plan.created_at:%Y%m%d}.pdf"


@router.get("/{plan_id}/report.pdf", response_class=Response, responses={200: {"content": {"application/pdf": {}}}})
def read_plan_report(*, session: SessionDep, principal: CurrentPrincipal, request: Request, plan_id: uuid.UUID):
    """The planning report for the record (PDF): patient, implant, activities, maps, table, assumptions."""
    from backend.reports import plan_report_pdf

    plan, jobs = _succeeded_plan(session, principal, plan_id)
    patient = session.get(Patient, plan.patient_id)
    result = plan_result(session, plan, jobs)
    drawn = [j.id for j in jobs if j.plan_step in (flow.CUP_STEP, "knee:placement")]
    images = {a.name: a.content for a in session.scalars(select(JobArtifact).where(JobArtifact.job_id.in_(drawn)))
              if a.name.endswith(".png")}
    # each predicted motion's plot, keyed by its activity name (the report shows it under the activities)
    predicted = {j.id: j.plan_step.removeprefix(flow.PREDICT_PREFIX) for j in jobs
                 if j.plan_step and j.plan_step.startswith(flow.PREDICT_PREFIX)}
    for artifact in session.scalars(select(JobArtifact).where(JobArtifact.job_id.in_(predicted),
                                                              JobArtifact.name == "motion.png")):
        images[f"motion:{predicted[artifact.job_id]}"] = artifact.content
    pdf = plan_report_pdf(plan, patient, result, images, generated_by=principal.label)
    audit(session, principal, "export", "plan", plan.id, request, detail="report.pdf")
    filename = report_filename(plan)
    return Response(pdf, media_type="application/pdf", headers={"Content-Disposition": f'attachment; filename="{filename}"'})
