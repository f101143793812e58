"""The ``cup_optimisation`` job kind (thesis §3.5, eqs. 3.20–3.22): parameters and their checks
against stored records (implant, uploads, patient), made before the job is queued."""

from __future__ import annotations

import uuid

from pydantic import Field, model_validator
from sqlalchemy.orm import Session

from backend.db.models import HipImplant, Job, JobStatus, Patient, Upload
from backend.jobs.motions import MotionInput, load_motions
from backend.jobs.parameters import JobParameters
from backend.schemas.implants import HipImplantBase

GRAVITY_M_S2 = 9.81
#: job kinds whose result carries ``frames`` (HIP-CONVENTIONS columns)
FRAME_KINDS = ("predictive_simulation", "hip_inverse_dynamics")


class ImplantValues(HipImplantBase):
    """Inline implant values (engine defaults, thesis Table 3.1, for fields left out)."""

    name: str = "inline"


class CupGridSpec(JobParameters):
    """Radiographic anteversion × inclination grid, degrees (HIP-CONVENTIONS default)."""

    anteversion_min_deg: float = Field(0, ge=-30, le=80)
    anteversion_max_deg: float = Field(50, ge=-30, le=80)
    inclination_min_deg: float = Field(20, ge=0, le=90)
    inclination_max_deg: float = Field(70, ge=0, le=90)
    step_deg: float = Field(1, ge=0.1, le=10)

    @model_validator(mode="after")
    def _ordered(self) -> "CupGridSpec":
        if self.anteversion_max_deg <= self.anteversion_min_deg:
            raise ValueError("anteversion_max_deg must be greater than anteversion_min_deg")
        if self.inclination_max_deg <= self.inclination_min_deg:
            raise ValueError("inclination_max_deg must be greater than inclination_min_deg")
        return self


class CupOptimisationParameters(JobParameters):
    """Optimal cup orientation for the patient's activities (uploaded frames or OpenSim files)."""

    motions: list[MotionInput] = Field(min_length=1, max_length=20)
    hip_implant_id: uuid.UUID | None = Field(None, description="A stored hip implant spec")
    implant: ImplantValues | None = Field(None, description="Inline implant values (instead of hip_implant_id)")
    threshold_aid_deg: float = Field(10, ge=0, le=90, description="θ̃_AID of criterion 3")
    threshold_aed_deg: float = Field(10, ge=0, le=90, description="θ̃_AED of criterion 2")
    pelvic_tilt_deg: float = Field(0, ge=-40, le=40, description="Anterior pelvic tilt offset, deg")
    body_weight_N: float | None = Field(None, gt=0, le=5000, description="Default: patient mass × g")
    tilt_offsets_deg: list[float] = Field(default_factory=lambda: [float(x) for x in range(-20, 21)],
                                          max_length=81, description="Pelvic-tilt study offsets, deg")
    grid: CupGridSpec = Field(default_factory=CupGridSpec)

    @model_validator(mode="after")
    def _one_implant(self) -> "CupOptimisationParameters":
        if self.hip_implant_id is not None and self.implant is not None:
            raise ValueError("give hip_implant_id or implant, not both")
        if any(not -40 <= x <= 40 for x in self.tilt_offsets_deg):
            raise ValueError("tilt_offsets_deg must lie within −40…+40°")
        return self


def resolve_implant(params: CupOptimisationParameters, session: Session, organisation_id: uuid.UUID):
    """The engine ``Implant`` of the job (stored spec, inline values or engine defaults)."""
    from worker.engine.hip import Implant

    if params.hip_implant_id is not None:
        record = session.get(HipImplant, params.hip_implant_id)
        if record is None or record.organisation_id != organisation_id:
            raise LookupError("hip_implant_id: hip implant not found")
        values = {f: getattr(record, f) for f in Implant.__dataclass_fields__}
    elif params.implant is not None:
        values = params.implant.model_dump(include=set(Implant.__dataclass_fields__))
    else:
        values = {}
    return Implant(**values).validate()


def patient_defaults(session: Session, patient_id: uuid.UUID | None) -> tuple[str, float | None]:
    """(operated side, body weight N) from the patient profile, or (right, None)."""
    patient = session.get(Patient, patient_id) if patient_id else None
    if patient is None:
        return "right", None
    return patient.operated_side, patient.mass_kg * GRAVITY_M_S2


def upload_fetcher(session: Session, organisation_id: uuid.UUID):
    def fetch(upload_id: uuid.UUID) -> tuple[str, bytes]:
        upload = session.get(Upload, upload_id)
        if upload is None or upload.organisation_id != organisation_id:
            raise LookupError(str(upload_id))
        return upload.filename, upload.content

    return fetch


def job_frames_fetcher(session: Session, organisation_id: uuid.UUID):
    def fetch(job_id: uuid.UUID) -> dict[str, list[float]]:
        job = session.get(Job, job_id)
        if job is None or job.organisation_id != organisation_id or job.kind not in FRAME_KINDS:
            raise LookupError(f"no {' or '.join(FRAME_KINDS)} job {job_id}")
        if job.status != JobStatus.succeeded or not job.result:
            raise LookupError(f"{job.kind} job {job_id} is {job.status.value}, not succeeded")
        return job.result["frames"]

    return fetch


def prepare(params: CupOptimisationParameters, session: Session, organisation_id: uuid.UUID,
            patient_id: uuid.UUID | None):
    """(implant, motions, body weight) — read and checked; raises LookupError/ValueError with a
    ``loc``-style prefix so the API can name the offending parameter."""
    implant = resolve_implant(params, session, organisation_id)
    side, patient_weight_N = patient_defaults(session, patient_id)
    body_weight_N = params.body_weight_N or patient_weight_N
    motions = load_motions(params.motions, upload_fetcher(session, organisation_id), side, body_weight_N,
                           fetch_job_frames=job_frames_fetcher(session, organisation_id))
    return implant, motions, body_weight_N


def check_references(params: CupOptimisationParameters, session: Session, organisation_id: uuid.UUID,
                     patient_id: uuid.UUID | None) -> None:
    """Refuse at submission what the worker could not read (unknown ids, malformed files)."""
    prepare(params, session, organisation_id, patient_id)
