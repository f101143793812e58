"""The ``knee_evaluation`` job kind (thesis §5.4–5.6): the patient's co-simulated sit-to-stand, the
12-DoF knee at every frame for one component placement, and the indices I_LD (eq. 5.11), I_LB
(eq. 5.13) and α_VV (eq. 5.15) with their low/mid/high flexion-band means.

``KneeCaseFields`` (patient body, activity conditions, implant, ligament set, base placement) are
shared by the three knee kinds and by a plan's knee part; ``KneeBands`` and ``KneeFrame`` are the
engine's JSON (``engine/knee/README.md``) as typed models."""

from __future__ import annotations

import uuid
from datetime import UTC, datetime
from typing import Literal

from pydantic import Field

from backend.core.errors import FieldError
from backend.db.models import Job, JobStatus, KneeImplant, KneeLoadCase, Patient, Upload
from backend.jobs.contract import CheckContext, JobKind, JobParameters, JobResultModel
from backend.jobs.kinds.predictive_simulation import ConditionName, check_chair_height
from backend.jobs.queues import SIMULATION_QUEUE
from engine.knee.constants import DEFAULT_LIGAMENT_SET, LIGAMENT_SETS

#: the ligament sets of the engine (``knee.ligaments.load_ligaments``)
LigamentSetName = Literal[LIGAMENT_SETS]
LIGAMENT_SETS_DESCRIPTION = ("jw_calibrated: DM.osim's strands with slack lengths calibrated (eq. 5.10) on the "
                             "measured knee forces of a TKA patient walking (the Knee Grand Challenge's); dm: "
                             "DM.osim's 149 strands; thesis: Table 5.1's bundles")
TranslationMm = Field(0.0, ge=-10, le=10, description="mm")
RotationDeg = Field(0.0, ge=-15, le=15, description="deg")
AGE_RANGE_YEARS = (18, 110)
#: the engine's placement DoFs (``knee.placement``; a test checks): translations mm, rotations deg
TRANSLATION_DOFS = ("anterior", "superior", "lateral")
ROTATION_DOFS = ("abduction", "internal", "flexion")


class ComponentPlacement(JobParameters):
    """Displacement of one component from its reference position, in its bone's frame (thesis
    Fig. 5.14): translations mm, rotations deg (``abduction`` raises the component's medial side)."""

    anterior_mm: float = TranslationMm
    superior_mm: float = TranslationMm
    lateral_mm: float = TranslationMm
    abduction_deg: float = RotationDeg
    internal_deg: float = RotationDeg
    flexion_deg: float = RotationDeg


class KneePlacement(JobParameters):
    femoral: ComponentPlacement = Field(default_factory=ComponentPlacement)
    tibial: ComponentPlacement = Field(default_factory=ComponentPlacement)

    def engine_dict(self) -> dict[str, dict[str, float]]:
        """The engine's ``Placement`` dict: {component: {dof: value}} (dof names without units)."""
        return {c: {name.rsplit("_", 1)[0]: v for name, v in getattr(self, c).model_dump().items()}
                for c in ("femoral", "tibial")}


class KneeCaseFields(JobParameters):
    """The patient's co-simulated sit-to-stand and the knee it is solved with (shared by the knee
    kinds and a plan's knee part). Body and conditions default to the patient profile."""

    height_m: float | None = Field(None, ge=1.0, le=2.3, description="Default: the patient's height")
    mass_kg: float | None = Field(None, ge=25, le=250, description="Default: the patient's mass")
    age_years: float | None = Field(None, ge=AGE_RANGE_YEARS[0], le=AGE_RANGE_YEARS[1],
                                    description="Scales strength 0.85 per decade after 50; default: from the "
                                                "patient's birth year")
    conditions: list[ConditionName] | None = Field(None, max_length=10,
                                                   description="Library conditions of the sit-to-stand; default: "
                                                               "those the patient profile implies")
    chair_height_m: float | None = Field(None, ge=0.30, le=0.70, description="Seat height, m; default: the "
                                                                               "patient's chair, else the model's")
    knee_implant_id: uuid.UUID | None = Field(None, description="A knee implant spec of the organisation: its "
                                                                 "uploaded geometry (the spheres fitted to its STL "
                                                                 "files) or, for a spec without, the Grand "
                                                                 "Challenge DM implant. Default: the DM implant")
    ligaments: LigamentSetName = Field(DEFAULT_LIGAMENT_SET, description=LIGAMENT_SETS_DESCRIPTION)


class KneeLoadsReference(JobParameters):
    """A knee job may reuse another's loads (a plan's later knee steps do)."""

    loads_job_id: uuid.UUID | None = Field(None, description="Reuse the co-simulated loads of this succeeded "
                                                             "knee_evaluation job (a plan's first knee step) "
                                                             "instead of co-simulating again")


class KneeCalibrationFields(JobParameters):
    """Ligament slack lengths fitted to the patient's measured knee forces (thesis §5.5 eq. 5.10)
    before the evaluation."""

    calibration_upload_id: uuid.UUID | None = Field(
        None, description="Calibrate the ligaments to these measured medial/lateral knee forces (an upload with "
                          "purpose knee_forces) before the evaluation: one slack-length factor per ligament "
                          "bundle within ±10 %; the evaluation then uses the calibrated ligaments")
    calibration_max_iterations: int = Field(10, ge=1, le=20, description="Optimiser iterations of the "
                                                                          "calibration (each one 12-DoF solve "
                                                                          "per ligament bundle)")


class KneeEvaluationParameters(KneeCaseFields, KneeLoadsReference, KneeCalibrationFields):
    """The 12-DoF knee over the patient's co-simulated sit-to-stand at one placement, with I_LD,
    I_LB, α_VV per frame and per flexion band; optionally with ligaments calibrated to the
    patient's measured knee forces first."""

    placement: KneePlacement = Field(default_factory=KneePlacement)


# --- result -----------------------------------------------------------------------------
class BandIndices(JobResultModel):
    """Band means over converged frames; null when the band has none."""

    I_LD: float | None = Field(description="Load distribution, eq. 5.11 (dimensionless)")
    I_LB: float | None = Field(description="Ligament balance, eq. 5.13 (dimensionless)")
    alpha_VV_deg: float | None = Field(description="Varus/valgus angle, eq. 5.15, deg, varus positive")


class KneeBands(JobResultModel):
    """Low < 30°, mid 30–60°, high > 60° knee flexion."""

    low: BandIndices
    mid: BandIndices
    high: BandIndices


class KneeSecondary(JobResultModel):
    """Secondary kinematics: DM's knee_r (tibia in femur) and pf_r (patella in femur) coordinates."""

    knee_add_deg: float
    knee_rot_deg: float
    knee_tx_mm: float
    knee_ty_mm: float
    knee_tz_mm: float
    pf_flex_deg: float
    pf_rot_deg: float
    pf_tilt_deg: float
    pf_tx_mm: float
    pf_ty_mm: float
    pf_tz_mm: float


class KneeFrame(JobResultModel):
    """One frame of the 12-DoF solve; forces are magnitudes (vectors: tibia frame, N)."""

    time_s: float
    knee_flexion_deg: float
    converged: bool
    band: Literal["low", "mid", "high"] = Field(description="Flexion band: low < 30°, mid 30–60°, high > 60°")
    in_movement: bool = Field(description="Inside the movement (seat-off to the end of the rise) that the band "
                                          "means and the cost use")
    I_LD: float | None = Field(description="Eq. 5.11; null where a compartment is unloaded (undefined)")
    I_LB: float | None = Field(description="Eq. 5.13 over Table 5.1's ligaments; null where one side's "
                                           "ligaments are slack (undefined)")
    itb_moment_Nm: float | None = Field(None, description="The iliotibial band's moment about the tibial AP "
                                                          "axis, N·m (not part of I_LB); null without one")
    alpha_VV_deg: float
    medial_force_N: float
    lateral_force_N: float
    patellofemoral_force_N: float
    medial_force_vector_N: list[float]
    lateral_force_vector_N: list[float]
    medial_cop_mm: list[float] = Field(description="Medial centre of pressure, tibia frame, mm")
    lateral_cop_mm: list[float] = Field(description="Lateral centre of pressure, tibia frame, mm")
    ligament_force_N: dict[str, float]
    secondary: KneeSecondary


class CoSimulationSummary(JobResultModel):
    """Fig. 5.5's loop: how the loads were found. A loop that did not settle still gives loads
    (as the engine's CLI does), and every result built on them says ``converged: false``."""

    status: Literal["converged", "sek-not-converged", "frames-not-converged"]
    converged: bool
    iterations: int
    last_sek_change_mm: float | None = Field(description="Largest Psi change of the last pass, mm (tolerance "
                                                         "0.1 mm); null for a single pass")
    solve_time_s: float
    body_mass_kg: float
    age_years: float | None
    condition: str
    peak_total_force_bw: float = Field(description="Peak total tibiofemoral force of the last pass, body weights")


class ImplantProvenance(JobResultModel):
    """Which articular geometry the knee was solved with."""

    knee_implant_id: uuid.UUID | None = Field(description="The knee implant spec; null: none was given")
    geometry_source: Literal["default", "uploaded"] = Field(description="default: the Grand Challenge DM implant "
                                                                        "shipped with the engine; uploaded: the "
                                                                        "spec's fitted STL files")
    geometry_name: str
    files_sha256: dict[str, str] | None = Field(description="{femoral|tibial|patellar: SHA-256 of the STL file}")


class CalibratedBundle(JobResultModel):
    bundle: str = Field(description="Table 5.1's bundle code")
    name: str = Field(description="The bundle in plain words")
    slack_length_factor: float = Field(description="Calibrated slack length ÷ nominal (0.9–1.1)")
    at_limit: bool = Field(description="The factor reached the ±10 % limit")


class KneeCalibrationSummary(JobResultModel):
    """The ligament calibration to measured knee forces (eq. 5.10) that preceded the evaluation."""

    upload_id: uuid.UUID
    filename: str
    measured_activity: str = Field(description="The movement the forces were measured in")
    simulated_activity: str = Field(description="The movement simulated (the co-simulated sit-to-stand)")
    same_motion: bool = Field(description="The measured and simulated movements are the same")
    note: str = Field(description="In plain words: what the ligaments were calibrated to, and how the records "
                                  "were matched in time")
    measured_samples: int
    measured_duration_s: float
    simulated_duration_s: float
    bundles: list[CalibratedBundle]
    cost_before: float = Field(description="Eq. 5.10's cost with the nominal slack lengths (per BW², per s)")
    cost_after: float = Field(description="Eq. 5.10's cost with the calibrated slack lengths")
    rms_before_N: float = Field(description="RMS of measured − model compartment forces, nominal ligaments, N")
    rms_after_N: float = Field(description="RMS of measured − model compartment forces, calibrated, N")
    rms_before_bw: float = Field(description="rms_before_N in body weights")
    rms_after_bw: float = Field(description="rms_after_N in body weights")
    converged: bool = Field(description="The optimiser converged and every 12-DoF solve converged")
    all_solves_converged: bool = Field(description="Every frame of every 12-DoF solve of the calibration converged")
    status: str = Field(description="The optimiser's outcome in plain words")
    optimiser_message: str = Field(description="The optimiser's own message (L-BFGS-B)")
    iterations: int
    max_iterations: int
    evaluations: int = Field(description="12-DoF solves made")
    solve_time_s: float


class KneeResultProvenance(JobResultModel):
    """What every knee result was computed with: the loads' co-simulation, the implant geometry,
    the ligament set and their calibration (shared by the three knee result models)."""

    co_simulation: CoSimulationSummary
    implant: str = Field(description="The implant geometry used")
    implant_geometry: ImplantProvenance = Field(description="Which geometry")
    ligaments: LigamentSetName
    calibration: KneeCalibrationSummary | None = Field(None, description="The ligaments' calibration to measured "
                                                                         "knee forces (for a sensitivity or a "
                                                                         "placement: that of the evaluation whose "
                                                                         "loads it used); null without one")


class BandFrames(JobResultModel):
    n_frames: int = Field(description="Converged frames of the movement in the band (those its means use)")
    undefined: dict[str, int] = Field(description="Per index: of those frames, how many leave it undefined")


class KneeBandFrames(JobResultModel):
    low: BandFrames
    mid: BandFrames
    high: BandFrames


class UndefinedFrames(JobResultModel):
    """Converged movement frames where an index is undefined (a compartment unloaded, a side slack)."""

    I_LD: list[int]
    I_LB: list[int]


class KneeEvaluationResult(KneeResultProvenance):
    """``KneeEvaluation.to_json``: frames and band means at the requested placement."""

    converged: bool = Field(description="The co-simulation and every 12-DoF frame converged (band means use "
                                        "converged frames only)")
    solver_converged: bool = Field(description="Every frame of the movement converged in the 12-DoF solve")
    unconverged_frames: list[int]
    undefined_frames: UndefinedFrames
    movement_window_s: list[float] | None = Field(description="Seat-off to the end of the rise, s: the frames "
                                                              "the band means use; null: every frame (loads "
                                                              "without a window)")
    band_frames: KneeBandFrames
    solve_time_s: float
    placement: dict[str, dict[str, float]] = Field(description="{femoral|tibial: {dof: mm or deg}}")
    frames: list[KneeFrame]
    bands: KneeBands


# --- checks -----------------------------------------------------------------------------
def age_from_birth_year(birth_year: int, today: datetime | None = None) -> float:
    """Age in whole years at ``today`` (the birthday itself is not stored)."""
    return float((today or datetime.now(UTC)).year - birth_year)


def check(params: KneeCaseFields, ctx: CheckContext) -> None:
    """Body and age from the parameters or the patient; a usable seat; no implant without geometry."""
    patient = ctx.session.get(Patient, ctx.patient_id) if ctx.patient_id else None
    if patient is None and (params.height_m is None or params.mass_kg is None):
        raise FieldError("height_m", "give height_m and mass_kg, or a patient_id whose profile has them")
    if params.age_years is None and patient is not None:
        age = age_from_birth_year(patient.birth_year)
        if not AGE_RANGE_YEARS[0] <= age <= AGE_RANGE_YEARS[1]:
            raise FieldError("age_years", f"the patient's birth year gives {age:.0f} years, outside "
                                          f"{AGE_RANGE_YEARS[0]}–{AGE_RANGE_YEARS[1]}; give age_years")
    chair = params.chair_height_m if params.chair_height_m is not None else getattr(patient, "chair_height_m", None)
    if chair is not None:
        try:
            check_chair_height(chair, params.height_m or patient.height_m)
        except FieldError as exc:
            source = "" if params.chair_height_m is not None else " (the patient's chair height)"
            raise FieldError("chair_height_m", exc.msg + source) from exc
    if params.knee_implant_id is not None:
        implant = ctx.session.get(KneeImplant, params.knee_implant_id)
        if implant is None or implant.organisation_id != ctx.organisation_id:
            raise FieldError("knee_implant_id", "no knee implant spec with this id in your organisation")
    if getattr(params, "loads_job_id", None) is not None:
        check_loads_job(params, ctx)
    if getattr(params, "calibration_upload_id", None) is not None:
        check_calibration_upload(params.calibration_upload_id, ctx)


def check_calibration_upload(upload_id: uuid.UUID, ctx: CheckContext) -> None:
    """A knee_forces upload of this organisation; if it belongs to a patient, to this job's."""
    upload = ctx.session.get(Upload, upload_id)
    if upload is None or upload.organisation_id != ctx.organisation_id:
        raise FieldError("calibration_upload_id", "no upload with this id")
    if upload.purpose != "knee_forces":
        raise FieldError("calibration_upload_id", f"{upload.filename} was not uploaded as measured knee forces "
                                                  "(purpose knee_forces); upload it again with that purpose")
    if upload.patient_id is not None and upload.patient_id != ctx.patient_id:
        raise FieldError("calibration_upload_id", f"{upload.filename} is another patient's knee measurement")


def check_loads_job(params: KneeCaseFields, ctx: CheckContext) -> None:
    """The loads job must be a succeeded knee_evaluation of this organisation, with the same ligaments."""
    from sqlalchemy import select

    job = ctx.session.get(Job, params.loads_job_id)
    if job is None or job.organisation_id != ctx.organisation_id or job.kind != "knee_evaluation":
        raise FieldError("loads_job_id", "no knee_evaluation job with this id")
    if job.status != JobStatus.succeeded:
        raise FieldError("loads_job_id", f"the knee_evaluation job is {job.status.value}, not succeeded")
    if ctx.session.scalar(select(KneeLoadCase.id).where(KneeLoadCase.job_id == job.id)) is None:
        raise FieldError("loads_job_id", "the knee_evaluation job stored no loads")
    if job.parameters.get("ligaments", "dm") != params.ligaments:  # jobs stored without the field ran with dm
        raise FieldError("ligaments", f"the loads job used the {job.parameters.get('ligaments')!r} ligament set")
    used = job.parameters.get("knee_implant_id")
    if used != (None if params.knee_implant_id is None else str(params.knee_implant_id)):
        raise FieldError("knee_implant_id", "the loads job was co-simulated with "
                                            + (f"knee implant {used}" if used else "the default DM implant")
                                            + "; give the same knee_implant_id (the loads depend on the implant)")


KIND = JobKind("knee_evaluation", KneeEvaluationParameters, KneeEvaluationResult, SIMULATION_QUEUE, check)
