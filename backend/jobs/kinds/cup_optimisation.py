"""The ``cup_optimisation`` job kind (thesis §3.5, eqs. 3.20–3.22): parameters, their checks
against stored records (implant, uploads, patient) made before the job is queued, and the result.

``CupSettings`` are the fields a plan shares with this job (one model, one set of bounds).

Thesis: *Predictive Dynamic Simulation of Human Movement Following Hip and Knee Replacement*, PhD thesis.
"""

from __future__ import annotations

import uuid
from typing import Annotated, Literal

from pydantic import Field, model_validator
from sqlalchemy.orm import Session

from backend.core.errors import FieldError
from backend.db.models import HipImplant, Job, JobStatus, Patient, Upload
from backend.jobs.contract import CheckContext, JobKind, JobParameters, JobResultModel
from backend.jobs.motions import MotionInput, load_motions
from backend.jobs.queues import DEFAULT_QUEUE
from backend.jobs.hip_implant import HipImplantBase
from engine.constants import GRAVITY_M_S2
from engine.hip.recommendation import CRITERION_WORDS  # noqa: F401 (re-exported for the schemas and the report)
from engine.spinopelvic import PELVIC_TILT_LIMIT_DEG

#: job kinds whose result carries ``frames`` (the engine's frames columns)
FRAME_KINDS = ("predictive_simulation", "hip_inverse_dynamics")

TiltOffsetDeg = Annotated[float, Field(ge=-PELVIC_TILT_LIMIT_DEG, le=PELVIC_TILT_LIMIT_DEG)]
Criterion = Literal[1, 2, 3]
PlacementName = Literal["freehand", "robotic"]


class ImplantValues(HipImplantBase, JobParameters):
    """Inline implant values (engine defaults, thesis Table 3.1, for fields left out)."""

    name: str = "inline"


class CupGridSpec(JobParameters):
    """Radiographic anteversion × inclination grid, degrees (docs/conventions.md default)."""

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


class CupSettings(JobParameters):
    """The implant and the settings of the cup optimisation, shared by the job and by plans."""

    hip_implant_id: uuid.UUID | None = Field(None, description="A stored hip implant spec")
    implant: ImplantValues | None = Field(None, description="Inline implant values (instead of hip_implant_id)")
    threshold_aid_deg: float = Field(10, ge=0, le=90, description="θ̃_AID of criterion 3")
    threshold_aed_deg: float = Field(10, ge=0, le=90, description="θ̃_AED of criterion 2")
    pelvic_tilt_deg: float = Field(0, ge=-PELVIC_TILT_LIMIT_DEG, le=PELVIC_TILT_LIMIT_DEG,
                                   description="Anterior pelvic tilt offset, deg")
    tilt_offsets_deg: list[TiltOffsetDeg] = Field(default_factory=lambda: [float(x) for x in range(-20, 21)],
                                                  max_length=81, description="Pelvic-tilt study offsets, deg")
    criterion: Criterion = Field(1, description="The criterion the recommendation follows: 1 max min(AID, AED), "
                                                "2 max AID with AED ≥ θ̃_AED, 3 max AED with AID ≥ θ̃_AID "
                                                "(all activities combined)")
    placement_error: PlacementName = Field("freehand", description="Placement error of the robust safe zone: "
                                                                   "freehand or robotic (published SDs)")
    grid: CupGridSpec = Field(default_factory=CupGridSpec, description="The searched orientations; widen it "
                                                                       "when an optimum is at the search limit")

    @model_validator(mode="after")
    def _one_implant(self) -> "CupSettings":
        if self.hip_implant_id is not None and self.implant is not None:
            raise ValueError("give hip_implant_id or implant, not both")
        return self


class CupOptimisationParameters(CupSettings):
    """Optimal cup orientation for the patient's activities (uploaded frames or OpenSim files)."""

    motions: list[MotionInput] = Field(min_length=1, max_length=20)
    body_weight_N: float | None = Field(None, gt=0, le=5000, description="Default: patient mass × g")


# --- result -----------------------------------------------------------------------------
#: a grid indexed [anteversion][inclination], deg; null where the index is undefined (no frame
#: counts for AED)
Grid = list[list[float | None]]


class LimitingFrame(JobResultModel):
    """The frame that sets a cell's minimum: which activity, and when."""

    activity: str
    time_s: float


class LimitingFrames(JobResultModel):
    aid: LimitingFrame
    aed: LimitingFrame | None


class CupOptimum(JobResultModel):
    """One criterion's optimal cell (docs/conventions.md, criteria and tie rule)."""

    anteversion_deg: float = Field(description="Radiographic anteversion")
    inclination_deg: float = Field(description="Radiographic inclination")
    aid_deg: float = Field(description="Minimum AID over the frames")
    aed_deg: float | None = Field(description="Minimum AED over the frames (null: no frame counted)")
    objective_deg: float = Field(description="The criterion's objective")
    in_lewinnek_zone: bool
    limiting_frames: LimitingFrames
    lewinnek_distance_deg: float = Field(0.0, description="Distance from the Lewinnek zone (0 inside)")
    at_search_limit: list[str] = Field(default_factory=list, description="Grid edges the optimum lies on, e.g. "
                                                                         "'inclination_min': widen the grid")


class Thresholds(JobResultModel):
    aid_deg: float = Field(description="θ̃_AID of criterion 3")
    aed_deg: float = Field(description="θ̃_AED of criterion 2")


class OrientationRange(JobResultModel):
    anteversion_deg: list[float] = Field(description="[low, high]")
    inclination_deg: list[float] = Field(description="[low, high]")


class RobustOptimum(JobResultModel):
    """The planned orientation most likely to stay safe under the placement error."""

    anteversion_deg: float
    inclination_deg: float
    probability: float = Field(description="P(every activity's AID ≥ θ̃_AID and AED ≥ θ̃_AED), 0–1")
    expected_margin_deg: float
    aid_deg: float
    aed_deg: float | None
    in_lewinnek_zone: bool


class RobustZone(JobResultModel):
    """The safe zone robust to placement error (engine/hip/robust.py)."""

    placement: str = Field(description="freehand, robotic or custom")
    anteversion_sd_deg: float
    inclination_sd_deg: float
    probability: Grid = Field(description="P(safe) per planned cell, 0–1")
    optimum: RobustOptimum | None
    nominal_optima_probability: dict[str, float | None] = Field(description="P(safe) at each criterion's optimum")


class Recommendation(JobResultModel):
    """The one orientation the plan recommends: the plan's criterion over all activities combined,
    its margins over the thresholds, what limits it, and the other criteria as alternatives."""

    criterion: int = Field(ge=1, le=3)
    criterion_words: str
    optimum: CupOptimum | None = Field(description="null: no orientation on the grid meets the criterion")
    aid_margin_deg: float | None = Field(description="min AID − θ̃_AID")
    aed_margin_deg: float | None = Field(description="min AED − θ̃_AED (null: no frame counted)")
    limiting_index: Literal["AID", "AED"] | None = Field(description="The index that limits the recommendation")
    limiting: LimitingFrame | None = Field(description="The activity and instant of the limiting index")
    alternatives: dict[str, CupOptimum | None] = Field(description="The other criteria's optima")


class CupGrids(JobResultModel):
    """The optimisation over all activities combined: grids, optima, settings."""

    anteversion_deg: list[float] = Field(description="Grid anteversions (rows)")
    inclination_deg: list[float] = Field(description="Grid inclinations (columns)")
    min_aid_deg: Grid = Field(description="Minimum AID per cell")
    min_aed_deg: Grid = Field(description="Minimum AED per cell")
    min_both_deg: Grid = Field(description="min(AID, AED) per cell")
    optima: dict[str, CupOptimum | None] = Field(description="Per criterion '1', '2', '3'; null if infeasible")
    activities: list[str]
    thresholds: Thresholds
    pelvic_tilt_deg: float = Field(description="Pelvic tilt offset of the run (anterior +)")
    lewinnek_zone: OrientationRange
    implant: dict[str, float] = Field(description="The implant's values (units in the names)")
    robust: RobustZone | None = Field(None, description="The safe zone robust to placement error")


class PerActivityOptima(JobResultModel):
    optima: dict[str, CupOptimum | None]


class TiltSlope(JobResultModel):
    anteversion_deg_per_deg: float | None = Field(description="Optimal anteversion change per degree of tilt")
    inclination_deg_per_deg: float | None = Field(description="Optimal inclination change per degree of tilt")
    n_offsets: int = Field(description="Feasible offsets the slope is fitted to")


class TiltSweep(JobResultModel):
    """Optimum per tilt offset and criterion (thesis Fig. 3.15)."""

    offsets_deg: list[float] = Field(description="Tilt offsets added to the run's pelvic tilt")
    base_pelvic_tilt_deg: float
    reference_pelvic_tilt_deg: float | None = Field(None, description="The patient's standing tilt at offset 0, deg")
    standing_tilts_deg: list[float] | None = Field(None, description="The standing tilt each offset stands for, deg")
    optima: dict[str, list[CupOptimum | None]] = Field(description="Per criterion: one optimum per offset")
    slopes: dict[str, TiltSlope]
    activities: list[str]
    thresholds: Thresholds
    grid: OrientationRange


class OptimaRow(JobResultModel):
    """A row of thesis Table 3.2: one criterion and activity (or all activities combined)."""

    criterion: int = Field(ge=1, le=3)
    activity: str
    feasible: bool
    anteversion_deg: float | None = None
    inclination_deg: float | None = None
    aid_deg: float | None = None
    aed_deg: float | None = None
    objective_deg: float | None = None
    in_lewinnek_zone: bool | None = None
    limiting_frames: LimitingFrames | None = None
    lewinnek_distance_deg: float | None = None
    at_search_limit: list[str] = Field(default_factory=list)


class SpinopelvicMobility(JobResultModel):
    """The patient's spinopelvic mobility (``engine.spinopelvic``), tilts anterior positive."""

    standing_pelvic_tilt_deg: float
    sitting_pelvic_tilt_deg: float
    mobility_deg: float = Field(description="Standing minus sitting tilt, deg")
    mobility_class: Literal["stiff", "normal", "hypermobile"]
    classification_source: str


class ReferenceCup(JobResultModel):
    anteversion_deg: float
    inclination_deg: float


class MobilityEffect(JobResultModel):
    """How the patient's spinopelvic mobility moved the recommended cup (``engine.hip.recommendation
    .mobility_effect``): the same cup search with the predicted sit-to-stand solved again with a
    normally mobile pelvis (the standing tilt kept)."""

    mobility_deg: float = Field(description="The patient's standing − sitting pelvic tilt, deg")
    mobility_class: Literal["stiff", "normal", "hypermobile"]
    reference_mobility_deg: float = Field(description="The normally mobile pelvis compared with: standing − sitting "
                                                      "tilt, deg (the middle of the normal 10–30°)")
    reference_optimum: ReferenceCup | None = Field(description="The same criterion's cup for the normally mobile "
                                                               "pelvis (radiographic, deg); null: infeasible or not "
                                                               "computed")
    change_anteversion_deg: float | None = Field(description="Recommended − reference anteversion, deg")
    change_inclination_deg: float | None = Field(description="Recommended − reference inclination, deg")
    words: str = Field(description="The effect in words, as the page and the report print it")


class CupOptimisationResult(JobResultModel):
    recommendation: Recommendation | None = Field(None, description="The recommended orientation (first)")
    optima_table: list[OptimaRow]
    combined: CupGrids
    per_activity: dict[str, PerActivityOptima]
    tilt_sweep: TiltSweep | None
    spinopelvic: SpinopelvicMobility | None = Field(None, description="From the patient profile; null without one")
    mobility_effect: MobilityEffect | None = Field(None, description="For a stiff or hypermobile patient with a "
                                                                     "predicted sit-to-stand: how the mobility moved "
                                                                     "the recommended cup; null otherwise")
    body_weight_N: float | None
    frames: dict[str, int] = Field(description="Frames searched per activity (a prediction's: its frames and "
                                                "its join_frames, the phase joins' second nodes)")
    artifacts: list[str]


# --- checks -----------------------------------------------------------------------------
def resolve_implant(params: CupSettings, session: Session, organisation_id: uuid.UUID):
    """The engine ``Implant`` of the job (stored spec, inline values or engine defaults)."""
    from engine.hip import Implant

    if params.hip_implant_id is not None:
        record = session.get(HipImplant, params.hip_implant_id)
        if record is None or record.organisation_id != organisation_id:
            raise FieldError("hip_implant_id", "hip implant not found")
        values = {f: getattr(record, f) for f in Implant.__dataclass_fields__}
    elif params.implant is not None:
        values = params.implant.model_dump(include=set(Implant.__dataclass_fields__))
    else:
        values = {}
    try:
        return Implant(**values).validate()
    except ValueError as exc:
        raise FieldError("hip_implant_id" if params.hip_implant_id is not None else "implant", str(exc)) from exc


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
        joins = job.result.get("join_frames")
        if not joins:  # a hip_inverse_dynamics job, or a prediction stored before the joins were kept
            return job.result["frames"]
        from engine.frames import frames_lists, merge_frames

        return frames_lists(merge_frames(job.result["frames"], joins))

    return fetch


def prepare(params: CupOptimisationParameters, ctx: CheckContext):
    """(implant, motions, body weight) — read and checked; raises ``FieldError`` naming the
    offending parameter."""
    implant = resolve_implant(params, ctx.session, ctx.organisation_id)
    side, patient_weight_N = patient_defaults(ctx.session, ctx.patient_id)
    body_weight_N = params.body_weight_N or patient_weight_N
    motions = load_motions(params.motions, upload_fetcher(ctx.session, ctx.organisation_id), side, body_weight_N,
                           fetch_job_frames=job_frames_fetcher(ctx.session, ctx.organisation_id))
    return implant, motions, body_weight_N


def check(params: CupOptimisationParameters, ctx: CheckContext) -> None:
    """Refuse at submission what the worker could not read (unknown ids, malformed files)."""
    prepare(params, ctx)


KIND = JobKind("cup_optimisation", CupOptimisationParameters, CupOptimisationResult, DEFAULT_QUEUE, check)
