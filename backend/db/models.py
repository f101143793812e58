"""ORM models (SQLAlchemy 2, typed ``Mapped`` columns). Schemas live in ``backend.schemas``.

Every patient, implant spec, upload and job belongs to an organisation; queries are always
filtered by the caller's organisation (``backend.api.deps``). Units are in the column names.
"""

from __future__ import annotations

import enum
import uuid
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import (
    JSON,
    Boolean,
    DateTime,
    Enum,
    Float,
    ForeignKey,
    Integer,
    LargeBinary,
    String,
    Text,
    UniqueConstraint,
    Uuid,
    event,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship
from sqlalchemy.types import TypeDecorator


def utcnow() -> datetime:
    return datetime.now(UTC)


class UTCDateTime(TypeDecorator):
    """Timezone-aware UTC datetimes on every backend (SQLite drops the zone; this restores it)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value, dialect):
        if value is not None and value.tzinfo is None:
            value = value.replace(tzinfo=UTC)
        return value.astimezone(UTC) if value is not None else None

    def process_result_value(self, value, dialect):
        if value is not None and value.tzinfo is None:
            value = value.replace(tzinfo=UTC)
        return value


class Base(DeclarativeBase):
    type_annotation_map = {dict[str, Any]: JSON, datetime: UTCDateTime}


def _id() -> Mapped[uuid.UUID]:
    return mapped_column(Uuid, primary_key=True, default=uuid.uuid4)


class Role(str, enum.Enum):
    surgeon = "surgeon"
    admin = "admin"


class JobStatus(str, enum.Enum):
    queued = "queued"
    running = "running"
    succeeded = "succeeded"
    failed = "failed"
    cancelled = "cancelled"

    @property
    def terminal(self) -> bool:
        return self in (JobStatus.succeeded, JobStatus.failed, JobStatus.cancelled)


class Organisation(Base):
    __tablename__ = "organisations"
    id: Mapped[uuid.UUID] = _id()
    name: Mapped[str] = mapped_column(String(200), unique=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class User(Base):
    __tablename__ = "users"
    id: Mapped[uuid.UUID] = _id()
    organisation_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("organisations.id"), index=True)
    email: Mapped[str] = mapped_column(String(320), unique=True)
    full_name: Mapped[str] = mapped_column(String(200), default="")
    password_hash: Mapped[str] = mapped_column(String(200))
    role: Mapped[Role] = mapped_column(Enum(Role, native_enum=False, length=20))
    is_active: Mapped[bool] = mapped_column(Boolean, default=True)
    #: acts across organisations (job monitor, creating organisations); set only from the CLI/environment
    is_platform_operator: Mapped[bool] = mapped_column(Boolean, default=False)
    #: part of every access token; bumped on a password change or deactivation, which voids older tokens
    token_version: Mapped[int] = mapped_column(Integer, default=0)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    organisation: Mapped[Organisation] = relationship(lazy="joined")


class SignInThrottle(Base):
    """Recent failed sign-ins per account (``account:<e-mail>``) or client (``client:<ip>``)."""

    __tablename__ = "sign_in_throttle"
    key: Mapped[str] = mapped_column(String(400), primary_key=True)
    failures: Mapped[int] = mapped_column(Integer, default=0)
    window_started_at: Mapped[datetime] = mapped_column(default=utcnow)
    blocked_until: Mapped[datetime | None]


class ApiKey(Base):
    """An integration key for a hospital system, scoped to one organisation; only a hash is kept."""

    __tablename__ = "api_keys"
    id: Mapped[uuid.UUID] = _id()
    organisation_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("organisations.id"), index=True)
    name: Mapped[str] = mapped_column(String(200))
    prefix: Mapped[str] = mapped_column(String(16), unique=True)
    key_hash: Mapped[str] = mapped_column(String(64))
    created_by_id: Mapped[uuid.UUID | None] = mapped_column(ForeignKey("users.id"))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    last_used_at: Mapped[datetime | None]
    revoked_at: Mapped[datetime | None]
    organisation: Mapped[Organisation] = relationship(lazy="joined")


#: the patient values a job may compute with; a job records them when it is created (``Job.patient_profile``)
PROFILE_FIELDS = ("sex", "birth_year", "height_m", "mass_kg", "operated_side", "standing_pelvic_tilt_deg",
                  "sitting_pelvic_tilt_deg", "lumbar_fusion", "hip_pain", "knee_pain", "chair_height_m")


class Patient(Base):
    __tablename__ = "patients"
    __table_args__ = (UniqueConstraint("organisation_id", "external_id", name="uq_patient_mrn_per_org"),)
    id: Mapped[uuid.UUID] = _id()
    organisation_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("organisations.id"), index=True)
    external_id: Mapped[str] = mapped_column(String(64))
    sex: Mapped[str] = mapped_column(String(10))
    birth_year: Mapped[int] = mapped_column(Integer)
    height_m: Mapped[float] = mapped_column(Float)
    mass_kg: Mapped[float] = mapped_column(Float)
    operated_side: Mapped[str] = mapped_column(String(5))
    standing_pelvic_tilt_deg: Mapped[float] = mapped_column(Float, default=0.0)
    sitting_pelvic_tilt_deg: Mapped[float] = mapped_column(Float, default=0.0)
    lumbar_fusion: Mapped[bool] = mapped_column(Boolean, default=False)
    hip_pain: Mapped[bool] = mapped_column(Boolean, default=False)
    knee_pain: Mapped[bool] = mapped_column(Boolean, default=False)
    chair_height_m: Mapped[float | None] = mapped_column(Float)
    notes: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime] = mapped_column(default=utcnow, index=True)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)

    def profile(self) -> dict[str, Any]:
        """The body and clinical values a job computes with (``PROFILE_FIELDS``, units in the keys),
        recorded on each job's row when it is created."""
        return {name: getattr(self, name) for name in PROFILE_FIELDS}


class HipImplant(Base):
    """Hip implant spec (thesis Table 3.1 defaults); mm and degrees."""

    __tablename__ = "hip_implants"
    id: Mapped[uuid.UUID] = _id()
    organisation_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("organisations.id"), index=True)
    name: Mapped[str] = mapped_column(String(200))
    manufacturer: Mapped[str] = mapped_column(String(200), default="")
    head_diameter_mm: Mapped[float] = mapped_column(Float)
    neck_diameter_mm: Mapped[float] = mapped_column(Float)
    cup_opening_deg: Mapped[float] = mapped_column(Float)
    neck_shaft_angle_deg: Mapped[float] = mapped_column(Float)
    stem_flexion_deg: Mapped[float] = mapped_column(Float)
    stem_adduction_deg: Mapped[float] = mapped_column(Float)
    stem_antetorsion_deg: Mapped[float] = mapped_column(Float)
    created_at: Mapped[datetime] = mapped_column(default=utcnow, index=True)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)


class KneeImplant(Base):
    __tablename__ = "knee_implants"
    id: Mapped[uuid.UUID] = _id()
    organisation_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("organisations.id"), index=True)
    name: Mapped[str] = mapped_column(String(200))
    manufacturer: Mapped[str] = mapped_column(String(200), default="")
    geometry_description: Mapped[str] = mapped_column(Text, default="")
    #: ``default``: the Grand Challenge DM implant shipped with the engine; ``uploaded``: the seven
    #: contact spheres fitted to the three STL files below (fixed at creation)
    geometry_source: Mapped[str] = mapped_column(String(20), default="default")
    #: the engine's ``Implant.to_json_dict`` (mm, DM body frames) when uploaded, else null
    geometry: Mapped[dict[str, Any] | None] = mapped_column(default=None)
    #: the length unit the STL files were uploaded in (``mm`` or ``m``), null for the default geometry
    stl_units: Mapped[str | None] = mapped_column(String(2), default=None)
    femoral_upload_id: Mapped[uuid.UUID | None] = mapped_column(ForeignKey("uploads.id"), default=None)
    tibial_upload_id: Mapped[uuid.UUID | None] = mapped_column(ForeignKey("uploads.id"), default=None)
    patellar_upload_id: Mapped[uuid.UUID | None] = mapped_column(ForeignKey("uploads.id"), default=None)
    femoral_upload: Mapped[Upload | None] = relationship(foreign_keys=[femoral_upload_id], lazy="selectin")
    tibial_upload: Mapped[Upload | None] = relationship(foreign_keys=[tibial_upload_id], lazy="selectin")
    patellar_upload: Mapped[Upload | None] = relationship(foreign_keys=[patellar_upload_id], lazy="selectin")
    created_at: Mapped[datetime] = mapped_column(default=utcnow, index=True)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)


class Upload(Base):
    """An uploaded input file (motion, forces, frames CSV); the bytes are kept in the database so a
    job and its inputs live and die in one transaction store."""

    __tablename__ = "uploads"
    id: Mapped[uuid.UUID] = _id()
    organisation_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("organisations.id"), index=True)
    filename: Mapped[str] = mapped_column(String(255))
    file_format: Mapped[str] = mapped_column(String(20))
    size_bytes: Mapped[int] = mapped_column(Integer)
    sha256: Mapped[str] = mapped_column(String(64))
    content: Mapped[bytes] = mapped_column(LargeBinary, deferred=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow, index=True)
    #: ``general`` (a motion, forces or frames file read by a job) or ``knee_forces`` (measured
    #: medial/lateral knee contact forces, checked at upload: ``engine.knee.measured``)
    purpose: Mapped[str] = mapped_column(String(20), default="general", server_default="general")
    #: the movement a ``knee_forces`` record was measured in (``sit-to-stand``, ``walking``, ...)
    activity: Mapped[str | None] = mapped_column(String(40))
    #: the patient the measurement belongs to (a patient's knee measurement), if any
    patient_id: Mapped[uuid.UUID | None] = mapped_column(ForeignKey("patients.id", ondelete="SET NULL"), index=True)


class Job(Base):
    """A unit of work for the workers. This row is the source of truth; Celery only carries its id."""

    __tablename__ = "jobs"
    #: one job per plan step, so two workers finishing at once cannot both start the next step
    __table_args__ = (UniqueConstraint("plan_id", "plan_step", name="uq_job_plan_step"),)
    id: Mapped[uuid.UUID] = _id()
    organisation_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("organisations.id"), index=True)
    owner_user_id: Mapped[uuid.UUID | None] = mapped_column(ForeignKey("users.id"))
    owner_api_key_id: Mapped[uuid.UUID | None] = mapped_column(ForeignKey("api_keys.id"))
    patient_id: Mapped[uuid.UUID | None] = mapped_column(ForeignKey("patients.id", ondelete="SET NULL"))
    plan_id: Mapped[uuid.UUID | None] = mapped_column(ForeignKey("plans.id", ondelete="CASCADE"), index=True)
    #: the plan step this job performs (e.g. ``predict:sit-to-stand``, ``cup``)
    plan_step: Mapped[str | None] = mapped_column(String(80))
    kind: Mapped[str] = mapped_column(String(40), index=True)
    parameters: Mapped[dict[str, Any]] = mapped_column(default=dict)
    #: the patient's profile as it was when the job was created (``Patient.profile``): what the
    #: runner reads, so an edit of the patient afterwards does not change a queued or re-run job
    patient_profile: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    status: Mapped[JobStatus] = mapped_column(
        Enum(JobStatus, native_enum=False, length=20), default=JobStatus.queued, index=True
    )
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    progress_message: Mapped[str] = mapped_column(String(500), default="")
    error: Mapped[str | None] = mapped_column(Text)
    result: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    queue: Mapped[str] = mapped_column(String(40), default="default")
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    #: a running job's worker renews this; past it, a reaper re-enqueues the job (``worker.reaper``)
    lease_expires_at: Mapped[datetime | None] = mapped_column(index=True)
    code_version: Mapped[str | None] = mapped_column(String(80))
    worker_host: Mapped[str | None] = mapped_column(String(200))
    duration_s: Mapped[float | None] = mapped_column(Float)
    created_at: Mapped[datetime] = mapped_column(default=utcnow, index=True)
    started_at: Mapped[datetime | None]
    finished_at: Mapped[datetime | None]
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)


class PlanStatus(str, enum.Enum):
    running = "running"
    succeeded = "succeeded"
    #: every step ran, but a solve did not converge: the result is shown with the reason, not as done
    needs_review = "needs_review"
    failed = "failed"
    cancelled = "cancelled"


class Plan(Base):
    """A planning case: patient + implant + activities. Its jobs (predictions, then the cup
    optimisation over all activities) carry ``plan_id``; status and progress derive from them."""

    __tablename__ = "plans"
    id: Mapped[uuid.UUID] = _id()
    organisation_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("organisations.id"), index=True)
    patient_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("patients.id"), index=True)
    hip_implant_id: Mapped[uuid.UUID | None] = mapped_column(ForeignKey("hip_implants.id"))
    name: Mapped[str] = mapped_column(String(200), default="")
    specification: Mapped[dict[str, Any]] = mapped_column(default=dict)
    #: the patient's profile when the plan was made (``Patient.profile``); each of its jobs records it
    patient_profile: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    status: Mapped[PlanStatus] = mapped_column(Enum(PlanStatus, native_enum=False, length=20),
                                               default=PlanStatus.running, index=True)
    owner_user_id: Mapped[uuid.UUID | None] = mapped_column(ForeignKey("users.id"))
    owner_api_key_id: Mapped[uuid.UUID | None] = mapped_column(ForeignKey("api_keys.id"))
    created_at: Mapped[datetime] = mapped_column(default=utcnow, index=True)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)
    finished_at: Mapped[datetime | None]
    #: why a finished plan needs a surgeon's review before use (status ``needs_review``)
    review_reason: Mapped[str | None] = mapped_column(Text)


class AuditEvent(Base):
    """Who created, viewed, changed or exported which record, when and with which credentials.
    Append-only: the ORM refuses updates and deletes (see ``_refuse_audit_changes``)."""

    __tablename__ = "audit_events"
    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    organisation_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("organisations.id"), index=True)
    at: Mapped[datetime] = mapped_column(default=utcnow, index=True)
    actor_user_id: Mapped[uuid.UUID | None] = mapped_column(ForeignKey("users.id"))
    actor_api_key_id: Mapped[uuid.UUID | None] = mapped_column(ForeignKey("api_keys.id"))
    actor: Mapped[str] = mapped_column(String(320))
    action: Mapped[str] = mapped_column(String(20), index=True)
    entity_type: Mapped[str] = mapped_column(String(40), index=True)
    entity_id: Mapped[str] = mapped_column(String(64), index=True)
    client_ip: Mapped[str | None] = mapped_column(String(64))
    detail: Mapped[str] = mapped_column(String(500), default="")


class IdempotencyRecord(Base):
    """The stored response of a POST made with an ``Idempotency-Key`` (per credentials)."""

    __tablename__ = "idempotency_records"
    scope: Mapped[str] = mapped_column(String(64), primary_key=True)
    key: Mapped[str] = mapped_column(String(200), primary_key=True)
    method_path: Mapped[str] = mapped_column(String(300))
    request_sha256: Mapped[str] = mapped_column(String(64))
    status_code: Mapped[int | None] = mapped_column(Integer)
    response_body: Mapped[bytes | None] = mapped_column(LargeBinary)
    response_type: Mapped[str | None] = mapped_column(String(100))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Webhook(Base):
    """An organisation's endpoint for job/plan completion events, signed with HMAC-SHA256."""

    __tablename__ = "webhooks"
    id: Mapped[uuid.UUID] = _id()
    organisation_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("organisations.id"), index=True)
    url: Mapped[str] = mapped_column(String(2000))
    secret: Mapped[str] = mapped_column(String(200))
    events: Mapped[str] = mapped_column(String(200), default="job.finished,plan.finished")
    is_active: Mapped[bool] = mapped_column(Boolean, default=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow, index=True)


class WebhookDelivery(Base):
    """One event for one webhook, with every attempt's outcome (the delivery log)."""

    __tablename__ = "webhook_deliveries"
    id: Mapped[uuid.UUID] = _id()
    webhook_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("webhooks.id", ondelete="CASCADE"), index=True)
    event: Mapped[str] = mapped_column(String(40))
    payload: Mapped[dict[str, Any]] = mapped_column(default=dict)
    #: pending; waiting (for one of its organisation's in-flight slots); delivered; or failed (given up
    #: after the last attempt, or refused: the dead letters)
    status: Mapped[str] = mapped_column(String(20), default="pending", index=True)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    last_status_code: Mapped[int | None] = mapped_column(Integer)
    last_error: Mapped[str | None] = mapped_column(String(500))
    created_at: Mapped[datetime] = mapped_column(default=utcnow, index=True)
    delivered_at: Mapped[datetime | None]
    #: an attempt is under way until then (it holds one of its organisation's in-flight slots)
    sending_until: Mapped[datetime | None]
    failed_at: Mapped[datetime | None]


class JobArtifact(Base):
    """A file a job produced (contour maps, reports), written together with its result."""

    __tablename__ = "job_artifacts"
    job_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"), primary_key=True)
    name: Mapped[str] = mapped_column(String(100), primary_key=True)
    media_type: Mapped[str] = mapped_column(String(100))
    content: Mapped[bytes] = mapped_column(LargeBinary, deferred=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class KneeLoadCase(Base):
    """The loads a knee job's perturbed solves share: one co-simulated sit-to-stand (``KneeLoads``
    JSON), the ligament set, and the baseline 12-DoF solution each solve is warm-started from.
    Written once by the parent job; its sub-tasks read it by id (payloads carry ids, never arrays)."""

    __tablename__ = "knee_load_cases"
    id: Mapped[uuid.UUID] = _id()
    job_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"), index=True)
    organisation_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("organisations.id"))
    loads: Mapped[dict[str, Any]] = mapped_column()
    ligaments: Mapped[str] = mapped_column(String(20))
    initial_unknowns: Mapped[dict[str, Any]] = mapped_column(doc="{'values': (frames, 11) list}")
    #: the implant the loads were co-simulated with (``Implant.to_json_dict``; migration 0012 gave older
    #: rows DM's default, the only geometry then)
    implant: Mapped[dict[str, Any]] = mapped_column()
    #: a knee_evaluation's co-simulation's prediction (the engine's ``Solution``, pickled,
    #: compressed and signed by the worker, ``worker.runners.knee.jobs.prediction_bytes``), which a placement's
    #: re-co-simulations start from; null for a fan-out batch's rows and rows stored before (0015)
    prediction: Mapped[bytes | None] = mapped_column(LargeBinary, deferred=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class KneeSubtask(Base):
    """One placement of a knee job evaluated as an independent Celery task (``worker.runners.knee.fanout``).
    The row is the source of truth: claimed with a conditional UPDATE, re-queued when its lease
    expires (its worker was lost), cancelled with its parent job."""

    __tablename__ = "knee_subtasks"
    __table_args__ = (UniqueConstraint("job_id", "position", name="uq_knee_subtask_position"),)
    id: Mapped[uuid.UUID] = _id()
    job_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"), index=True)
    load_case_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("knee_load_cases.id", ondelete="CASCADE"))
    position: Mapped[int] = mapped_column(Integer)
    placement: Mapped[dict[str, Any]] = mapped_column(doc="{femoral|tibial: {dof: mm or deg}}")
    status: Mapped[JobStatus] = mapped_column(Enum(JobStatus, native_enum=False, length=20), default=JobStatus.queued)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    worker_host: Mapped[str | None] = mapped_column(String(200))
    started_at: Mapped[datetime | None] = mapped_column()
    #: set at the claim (one evaluation takes seconds, the lease ``job_lease_s``); past it, with the
    #: row still running, its worker is taken as lost
    lease_expires_at: Mapped[datetime | None] = mapped_column()
    finished_at: Mapped[datetime | None] = mapped_column()
    result: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    error: Mapped[str | None] = mapped_column(Text)


class WorkerHeartbeat(Base):
    """One row per live worker process, refreshed every few seconds (transport-independent)."""

    __tablename__ = "worker_heartbeats"
    hostname: Mapped[str] = mapped_column(String(200), primary_key=True)
    queues: Mapped[str] = mapped_column(String(200), default="")
    pid: Mapped[int] = mapped_column(Integer)
    concurrency: Mapped[int] = mapped_column(Integer, default=1)
    code_version: Mapped[str] = mapped_column(String(80), default="")
    started_at: Mapped[datetime] = mapped_column(default=utcnow)
    last_seen: Mapped[datetime] = mapped_column(default=utcnow)
    #: the last time the worker's pool proved it takes work: a check job run (``worker.heartbeat``)
    pool_ok_at: Mapped[datetime | None] = mapped_column()
    #: why the worker cannot take work (None: it can); set by the worker itself before it restarts
    problem: Mapped[str | None] = mapped_column(String(300))


@event.listens_for(AuditEvent, "before_update")
@event.listens_for(AuditEvent, "before_delete")
def _refuse_audit_changes(_mapper, _connection, target) -> None:
    raise PermissionError(f"the audit log is append-only (event {target.id})")
