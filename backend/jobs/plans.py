"""The planning workflow: a plan's jobs and how it advances.

Hip part: creating a plan queues one ``predictive_simulation`` job per predicted activity (step
``predict:<name>``) and one ``hip_inverse_dynamics`` job per recorded one (``inverse:<name>``);
when all of them have succeeded, the worker that finished the last one queues the
``cup_optimisation`` over all activities combined (step ``cup``).

Knee part: a ``knee_evaluation`` at the reference placement (step ``knee:evaluation``: the
co-simulated sit-to-stand, whose loads it stores); when it has succeeded, ``knee_sensitivity``
(``knee:sensitivity``) and ``knee_placement`` (``knee:placement``) on those loads, side by side.

The plan succeeds when every part's last steps have, and fails (or is cancelled) as soon as one of
its jobs does, cancelling the rest. Status and progress derive from the jobs; ``uq_job_plan_step``
makes each step happen once.
"""

from __future__ import annotations

import uuid
from datetime import UTC, datetime
from typing import Any

from pydantic import ValidationError
from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from backend.core.errors import FieldError
from backend.db.models import Job, JobStatus, Patient, Plan, PlanStatus
from backend.jobs.contract import CheckContext
from backend.jobs.kinds import JOB_KINDS
from backend.jobs.kinds.cup_optimisation import CupOptimisationParameters
from backend.jobs.kinds.hip_inverse_dynamics import HipInverseDynamicsParameters
from backend.jobs.kinds.knee_evaluation import KneeCalibrationFields, KneeEvaluationParameters
from backend.jobs.kinds.knee_placement import KneePlacementParameters
from backend.jobs.kinds.knee_sensitivity import KneeSensitivityParameters
from backend.jobs.kinds.predictive_simulation import PredictiveSimulationParameters, conditions_from_patient
from backend.jobs.transitions import fail

CUP_STEP = "cup"
PREDICT_PREFIX = "predict:"
INVERSE_PREFIX = "inverse:"
#: activity type -> (step prefix, job kind) of the job that must produce its frames first
PREREQUISITES = {"predicted": (PREDICT_PREFIX, "predictive_simulation"),
                 "recorded": (INVERSE_PREFIX, "hip_inverse_dynamics")}
KNEE_EVALUATION_STEP = "knee:evaluation"
#: the knee steps that follow the evaluation, and their kinds' parameter models
KNEE_FOLLOW_UPS = {"knee:sensitivity": KneeSensitivityParameters, "knee:placement": KneePlacementParameters}
KNEE_STEPS = (KNEE_EVALUATION_STEP, *KNEE_FOLLOW_UPS)
KNEE_KINDS = {KNEE_EVALUATION_STEP: "knee_evaluation", "knee:sensitivity": "knee_sensitivity",
              "knee:placement": "knee_placement"}


def has_hip(spec: dict[str, Any]) -> bool:
    return bool(spec.get("activities"))


def has_knee(spec: dict[str, Any]) -> bool:
    return spec.get("knee") is not None


def knee_parameters(spec: dict[str, Any], step: str, loads_job_id: uuid.UUID | None = None):
    """A knee step's job parameters from the plan's knee part (its model keeps the fields it knows)."""
    model = KNEE_FOLLOW_UPS.get(step, KneeEvaluationParameters)
    # the follow-ups reuse the evaluation's loads and, when it calibrated them, its ligaments
    own = set(model.model_fields) - ({"loads_job_id"} | (set(KneeCalibrationFields.model_fields)
                                                          if step in KNEE_FOLLOW_UPS else set()))
    part = {k: v for k, v in spec["knee"].items() if k in own}
    if loads_job_id is not None:
        part["loads_job_id"] = str(loads_job_id)
    return model.model_validate(part)


def activity_name(activity: dict[str, Any]) -> str:
    return activity.get("name") or activity["activity"]


def prediction_parameters(activity: dict[str, Any], patient: Patient) -> PredictiveSimulationParameters:
    """A predicted activity's job parameters, conditions defaulting to the patient profile."""
    conditions = activity.get("conditions")
    chair = activity.get("chair_height_m")
    if chair is None and activity["activity"] == "sit-to-stand":
        chair = patient.chair_height_m
    return PredictiveSimulationParameters(
        activity=activity["activity"],
        conditions=conditions_from_patient(patient) if conditions is None else conditions,
        chair_height_m=chair if activity["activity"] == "sit-to-stand" else None,
        strength_scale=activity.get("strength_scale"),
        use_pelvic_tilts=activity.get("use_pelvic_tilts", True),
    )


def inverse_parameters(activity: dict[str, Any]) -> HipInverseDynamicsParameters:
    return HipInverseDynamicsParameters.model_validate({k: v for k, v in activity.items() if k not in ("type", "name")})


def step_of(activity: dict[str, Any]) -> str:
    return PREREQUISITES[activity["type"]][0] + activity_name(activity)


def cup_parameters(plan: Plan, frames_jobs: dict[str, uuid.UUID]) -> CupOptimisationParameters:
    """The cup optimisation over every activity of the plan (predicted and recorded ones by the
    jobs that produced their frames, keyed by step)."""
    spec = plan.specification
    motions = []
    for activity in spec["activities"]:
        name = activity_name(activity)
        if activity["type"] in PREREQUISITES:
            motions.append({"name": name, "frames_job_id": str(frames_jobs[step_of(activity)])})
        else:
            motions.append({k: v for k, v in activity.items() if k != "type" and v is not None} | {"name": name})
    return CupOptimisationParameters.model_validate({
        "motions": motions, "hip_implant_id": spec.get("hip_implant_id"), "implant": spec.get("implant"),
        "threshold_aid_deg": spec["threshold_aid_deg"], "threshold_aed_deg": spec["threshold_aed_deg"],
        "pelvic_tilt_deg": spec["pelvic_tilt_deg"], "tilt_offsets_deg": spec["tilt_offsets_deg"],
        **{k: spec[k] for k in ("criterion", "placement_error", "grid") if k in spec},
    })


def job_fields(plan: Plan, kind: str, step: str) -> dict[str, Any]:
    """The columns a plan's job takes from its plan."""
    return {"organisation_id": plan.organisation_id, "owner_user_id": plan.owner_user_id,
            "owner_api_key_id": plan.owner_api_key_id, "patient_id": plan.patient_id, "plan_id": plan.id,
            "plan_step": step, "kind": kind, "queue": JOB_KINDS[kind].queue,
            "patient_profile": plan.patient_profile}


def new_job(plan: Plan, kind: str, step: str, params) -> Job:
    return Job(**job_fields(plan, kind, step), parameters=params.model_dump(mode="json"))


def first_jobs(session: Session, plan: Plan, patient: Patient) -> list[Job]:
    """The jobs a new plan starts with: predictions and inverse dynamics, or the cup optimisation;
    the knee evaluation."""
    jobs = []
    spec = plan.specification
    if has_hip(spec):
        for activity in spec["activities"]:
            if activity["type"] == "predicted":
                jobs.append(new_job(plan, "predictive_simulation", step_of(activity),
                                    prediction_parameters(activity, patient)))
            elif activity["type"] == "recorded":
                jobs.append(new_job(plan, "hip_inverse_dynamics", step_of(activity), inverse_parameters(activity)))
        jobs = jobs or [new_job(plan, "cup_optimisation", CUP_STEP, cup_parameters(plan, {}))]
    if has_knee(spec):
        jobs.append(new_job(plan, "knee_evaluation", KNEE_EVALUATION_STEP, knee_parameters(spec, KNEE_EVALUATION_STEP)))
    return jobs


#: a retried step's failed job stays as history under ``<step>@<job id prefix>``
HISTORY_MARK = "@"


def plan_jobs(session: Session, plan_id: uuid.UUID, *, history: bool = False) -> list[Job]:
    """The plan's jobs in creation order; without ``history``, only each step's current job."""
    jobs = session.scalars(select(Job).where(Job.plan_id == plan_id).order_by(Job.created_at))
    return [j for j in jobs if history or HISTORY_MARK not in (j.plan_step or "")]


#: as the plan page's step titles (frontend ``stepTitle``)
KNEE_STEP_WORDS = {KNEE_EVALUATION_STEP: "Knee: predicting the sit-to-stand and the knee's loads",
                   "knee:sensitivity": "Knee: effect of each placement change (24 cases)",
                   "knee:placement": "Knee: finding the component placement"}


def step_words(step: str | None) -> str:
    """A plan step in words for progress messages: 'predict:sit-to-stand' → 'Predicting the sit-to-stand motion'."""
    step = (step or "").split(HISTORY_MARK)[0]
    if step.startswith(PREDICT_PREFIX):
        return f"Predicting the {step.removeprefix(PREDICT_PREFIX)} motion"
    if step.startswith(INVERSE_PREFIX):
        return f"Hip forces from the recorded {step.removeprefix(INVERSE_PREFIX)}"
    return "Finding the cup orientation" if step == CUP_STEP else KNEE_STEP_WORDS.get(step, step)


#: a job kind's typical duration, s, until the installation has finished jobs of that kind to measure
#: (docs/validation.md's figures on the shared 2-core machine): the weights of a plan's steps
DEFAULT_COST_S = {"predictive_simulation": 20.0, "hip_inverse_dynamics": 10.0, "cup_optimisation": 3.0,
                  "knee_evaluation": 25.0, "knee_sensitivity": 30.0, "knee_placement": 60.0, "diagnostic": 2.0}
#: how many of a kind's latest finished jobs its measured cost is the median of
COST_SAMPLE = 20


def step_costs_s(session: Session, before: datetime) -> dict[str, float]:
    """Each job kind's measured cost: the median duration of its latest ``COST_SAMPLE`` jobs that
    succeeded before ``before`` (a plan's weights stay fixed while it runs), else ``DEFAULT_COST_S``."""
    costs = dict(DEFAULT_COST_S)
    for kind in DEFAULT_COST_S:
        durations = sorted(session.scalars(
            select(Job.duration_s).where(Job.kind == kind, Job.status == JobStatus.succeeded,
                                         Job.duration_s.is_not(None), Job.finished_at < before)
            .order_by(Job.finished_at.desc()).limit(COST_SAMPLE)))
        if durations:
            costs[kind] = max(durations[len(durations) // 2], 0.1)
    return costs


def expected_kinds(spec: dict[str, Any]) -> list[str]:
    """The job kind of each step the plan will run (one per step, created or not yet)."""
    kinds = []
    if has_hip(spec):
        kinds += [PREREQUISITES[a["type"]][1] for a in spec["activities"] if a["type"] in PREREQUISITES]
        kinds.append("cup_optimisation")
    if has_knee(spec):
        kinds += [KNEE_KINDS[step] for step in KNEE_STEPS]
    return kinds


def remaining_s(job: Job | None, cost_s: float, now: datetime) -> float:
    """Seconds a step still needs: its measured cost if not started; while running, from its own rate
    (elapsed × (1 − p) / p) once it has done a tenth, else what its cost leaves (at least a tenth of it)."""
    if job is None or job.status == JobStatus.queued:
        return cost_s
    if job.status.terminal:
        return 0.0
    elapsed_s = max((now - job.started_at).total_seconds(), 0.0) if job.started_at else 0.0
    if job.progress >= 0.1:
        return elapsed_s * (1.0 - job.progress) / job.progress
    return max(cost_s - elapsed_s, 0.1 * cost_s)


def progress(plan: Plan, jobs: list[Job], costs_s: dict[str, float] | None = None,
             now: datetime | None = None) -> tuple[float, str, float | None]:
    """(fraction, message, seconds left) over the plan's expected steps, each weighted by its kind's
    measured cost (``step_costs_s``): a 60 s placement search counts for more than a 3 s cup search.
    Seconds left: the steps' remaining times summed (one worker; with more, steps that run side by
    side end sooner); None once the plan has ended."""
    spec, now = plan.specification, now or datetime.now(UTC)
    costs_s = costs_s or DEFAULT_COST_S
    pending = list(jobs)
    total = done = left_s = 0.0
    for kind in expected_kinds(spec):
        job = next((j for j in pending if j.kind == kind), None)
        if job is not None:
            pending.remove(job)
        cost = costs_s.get(kind, 10.0)
        total += cost
        done += cost * (1.0 if job is not None and job.status == JobStatus.succeeded else job.progress if job else 0.0)
        left_s += remaining_s(job, cost, now)
    fraction = done / total if total else 0.0
    running = [j for j in jobs if not j.status.terminal]
    if plan.status != PlanStatus.running:
        message = FINISHED_WORDS[plan.status]
        failed = [j for j in jobs if j.status == JobStatus.failed]
        if failed:
            message += f": {step_words(failed[0].plan_step)} — {failed[0].error}"
        elif plan.status == PlanStatus.needs_review and plan.review_reason:
            message += f": {plan.review_reason}"
        return (1.0 if plan.status in RESULT_STATUSES else min(fraction, 1.0)), message, None
    current = next((j for j in running if j.status == JobStatus.running), running[0] if running else None)
    label = f"{step_words(current.plan_step)}: {current.progress_message}" if current else "starting the next step"
    return min(fraction, 0.999), label, round(left_s, 1)


#: a finished plan's status in words: the same on the plan's page, in the API and in the PDF
FINISHED_WORDS = {PlanStatus.succeeded: "Plan complete",
                  PlanStatus.needs_review: "Plan complete, needs review",
                  PlanStatus.failed: "Plan failed", PlanStatus.cancelled: "Plan cancelled"}
#: the statuses of a plan with a result to read
RESULT_STATUSES = (PlanStatus.succeeded, PlanStatus.needs_review)


#: an undefined index in words: why it is undefined
UNDEFINED_WORDS = {"I_LD": ("a compartment carries no load", "the load distribution"),
                   "I_LB": ("one side's ligaments are all slack", "the ligament balance")}


def _sensitivity_reasons(effects: list[dict]) -> list[str]:
    """Why the sensitivity study needs review, per small move of a component (an effect is one move's
    change in one flexion band): moves whose knee positions could not be solved, and moves solved
    everywhere but with an index undefined at some positions (the band means leave those out)."""
    moves: dict[tuple, dict] = {}
    for e in effects:
        move = moves.setdefault((e.get("component"), e.get("dof"), e.get("step")), {"unsolved": False, "undefined": set()})
        move["unsolved"] |= not e.get("solver_converged", e.get("converged", True))
        move["undefined"] |= {name for name, frames in (e.get("undefined_frames") or {}).items() if frames}
    reasons = []
    unsolved = sum(m["unsolved"] for m in moves.values())
    if unsolved:
        reasons.append(f"{unsolved} of the {len(moves)} small moves of the sensitivity study "
                       f"{'leaves' if unsolved == 1 else 'leave'} knee positions that could not be solved (the band "
                       "means leave them out)")
    for name, (condition, index) in UNDEFINED_WORDS.items():
        count = sum(name in m["undefined"] and not m["unsolved"] for m in moves.values())
        if count:
            reasons.append(f"in {count} of the {len(moves)} small moves of the sensitivity study {condition} at some "
                           f"knee positions, where {index} is undefined (the band means leave those positions out)")
    return reasons


def review_reasons(jobs: list[Job]) -> list[str]:
    """Why a plan whose every step ran needs a surgeon's review: each solve that did not converge, in
    words (the knee's co-simulation, its 12-DoF solves, the placement optimiser; the hip's
    static optimisation of recorded motions). Empty: every solve converged."""
    by_step = {j.plan_step: j.result or {} for j in jobs if j.status == JobStatus.succeeded}
    reasons = []
    evaluation = by_step.get(KNEE_EVALUATION_STEP)
    if evaluation is not None:
        co_simulation = evaluation.get("co_simulation") or {}
        if not co_simulation.get("converged", True):
            change = co_simulation.get("last_sek_change_mm")
            reasons.append("the knee loads did not settle: the loop between the motion and the knee contact "
                           f"stopped after {co_simulation.get('iterations')} passes"
                           + (f" with the contact still moving by {change:.2f} mm (tolerance 0.1 mm)" if change else ""))
        frames = evaluation.get("unconverged_frames") or []
        if frames:
            reasons.append(f"{len(frames)} of {len(evaluation.get('frames') or [])} knee positions of the evaluation "
                           "could not be solved (the band means leave them out)")
    sensitivity = by_step.get("knee:sensitivity")
    if sensitivity is not None and not sensitivity.get("converged", True):
        reasons += _sensitivity_reasons(sensitivity.get("effects") or [])
    placement = by_step.get("knee:placement")
    if placement is not None and not placement.get("converged", True):
        reasons.append("the search for the knee placement did not converge"
                       + (f" ({placement['optimiser_status']})" if placement.get("optimiser_status") else ""))
    for step, result in by_step.items():
        if (step or "").startswith(INVERSE_PREFIX) and result.get("static_optimisation_converged") is False:
            reasons.append(f"the muscle forces of the recorded {step.removeprefix(INVERSE_PREFIX)} did not converge "
                           "in every frame")
    return reasons


def advance(session: Session, plan_id: uuid.UUID) -> tuple[list[Job], Plan | None]:
    """Move the plan on after one of its jobs finished: returns (jobs to publish, plan if it just
    finished). The caller commits, then publishes."""
    plan = session.get(Plan, plan_id, with_for_update=True)
    if plan is None or plan.status != PlanStatus.running:
        return [], None
    jobs = plan_jobs(session, plan_id)
    now = datetime.now(UTC)
    stopped = [j for j in jobs if j.status in (JobStatus.failed, JobStatus.cancelled)]
    if stopped:
        plan.status = PlanStatus.failed if any(j.status == JobStatus.failed for j in stopped) else PlanStatus.cancelled
        plan.finished_at = now
        for job in jobs:
            if not job.status.terminal:
                job.status, job.finished_at = JobStatus.cancelled, now
                job.progress_message = "Cancelled: another step of the plan did not succeed"
        return [], plan
    spec = plan.specification
    hip_jobs = [j for j in jobs if j.plan_step not in KNEE_STEPS]
    knee_jobs = {j.plan_step: j for j in jobs if j.plan_step in KNEE_STEPS}
    new_jobs: list[Job] = []
    hip_done = not has_hip(spec)
    if has_hip(spec):
        hip_done, queued = _advance_hip(session, plan, hip_jobs, now)
        if queued is None:  # the cup step was refused: the plan has failed
            return [], plan
        new_jobs += queued
    knee_done = not has_knee(spec)
    if has_knee(spec):
        knee_done, queued = _advance_knee(session, plan, knee_jobs, now)
        if queued is None:
            return [], plan
        new_jobs += queued
    if hip_done and knee_done:
        reasons = review_reasons(jobs)
        plan.status = PlanStatus.needs_review if reasons else PlanStatus.succeeded
        text = "; ".join(reasons)
        plan.review_reason = text[:1].upper() + text[1:] + "." if reasons else None
        plan.finished_at = now
        return [], plan
    return new_jobs, None


def _add_once(session: Session, job: Job) -> bool:
    """Add a plan step's job; False if another worker queued that step first."""
    try:
        with session.begin_nested():
            session.add(job)
    except IntegrityError:
        return False
    return True


def _advance_hip(session: Session, plan: Plan, jobs: list[Job], now: datetime) -> tuple[bool, list[Job] | None]:
    """(hip part done, jobs to publish); None instead of jobs when the cup step was refused (the
    plan is then failed)."""
    cup = next((j for j in jobs if j.plan_step == CUP_STEP), None)
    if cup is not None:
        return cup.status == JobStatus.succeeded, []
    prerequisites = [j for j in jobs if j.plan_step != CUP_STEP]
    if not (prerequisites and all(j.status == JobStatus.succeeded for j in prerequisites)):
        return False, []
    frames_jobs = {j.plan_step: j.id for j in prerequisites}
    try:
        params = cup_parameters(plan, frames_jobs)
        JOB_KINDS["cup_optimisation"].check(params, CheckContext(session, plan.organisation_id, plan.patient_id))
        job, refusal = new_job(plan, "cup_optimisation", CUP_STEP, params), None
    except (ValidationError, FieldError) as exc:  # e.g. the implant was deleted meanwhile
        job, refusal = Job(**job_fields(plan, "cup_optimisation", CUP_STEP), parameters={}), refusal_text(exc)
    if not _add_once(session, job):
        return False, []
    if refusal is None:
        return False, [job]
    fail(job, f"The cup optimisation could not start: {refusal}", now)
    plan.status, plan.finished_at = PlanStatus.failed, now
    return False, None


def _advance_knee(session: Session, plan: Plan, jobs: dict[str, Job], now: datetime) -> tuple[bool, list[Job] | None]:
    """(knee part done, jobs to publish): the follow-ups once the evaluation has succeeded."""
    evaluation = jobs.get(KNEE_EVALUATION_STEP)
    if evaluation is None or evaluation.status != JobStatus.succeeded:
        return False, []
    if all(step in jobs for step in KNEE_FOLLOW_UPS):
        return all(jobs[step].status == JobStatus.succeeded for step in KNEE_FOLLOW_UPS), []
    queued = []
    for step in KNEE_FOLLOW_UPS:
        if step in jobs:
            continue
        kind = KNEE_KINDS[step]
        try:
            params = knee_parameters(plan.specification, step, evaluation.id)
            JOB_KINDS[kind].check(params, CheckContext(session, plan.organisation_id, plan.patient_id))
            job, refusal = new_job(plan, kind, step, params), None
        except (ValidationError, FieldError) as exc:
            job, refusal = Job(**job_fields(plan, kind, step), parameters={}), refusal_text(exc)
        if not _add_once(session, job):
            continue
        if refusal is not None:
            fail(job, f"The {step} step could not start: {refusal}", now)
            plan.status, plan.finished_at = PlanStatus.failed, now
            return False, None
        queued.append(job)
    return False, queued


def refusal_text(exc: ValidationError | FieldError) -> str:
    """A refused step's parameters in words, naming the fields."""
    if isinstance(exc, FieldError):
        return str(exc)
    return "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors(include_url=False))


def retry(session: Session, plan: Plan) -> list[Job]:
    """Resume a failed or cancelled plan: its unfinished steps run again (their old jobs are kept
    as history), steps that succeeded are reused. Returns the jobs to publish after the commit."""
    current = plan_jobs(session, plan.id)
    for job in current:
        if job.status in (JobStatus.failed, JobStatus.cancelled):
            job.plan_step = f"{job.plan_step}{HISTORY_MARK}{job.id.hex[:8]}"
    session.flush()
    kept = {j.plan_step for j in current if HISTORY_MARK not in j.plan_step}
    plan.status, plan.finished_at, plan.review_reason = PlanStatus.running, None, None
    patient = session.get(Patient, plan.patient_id)
    fresh = [job for job in first_jobs(session, plan, patient) if job.plan_step not in kept]
    session.add_all(fresh)
    session.flush()
    if fresh:
        return fresh
    next_jobs, _ = advance(session, plan.id)  # every prerequisite had succeeded: the next steps again
    return next_jobs
