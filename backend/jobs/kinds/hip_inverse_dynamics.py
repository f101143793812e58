"""The ``hip_inverse_dynamics`` job kind (thesis chapter 3): hip contact forces from a recorded
motion (OpenSim IK .mot/.sto, BVH or C3D), with measured or estimated ground reactions.

Thesis: *Predictive Dynamic Simulation of Human Movement Following Hip and Knee Replacement*, PhD thesis.
"""

from __future__ import annotations

import uuid
from typing import Literal

from pydantic import Field, model_validator

from backend.core.errors import FieldError
from backend.db.models import Patient, Upload
from backend.jobs.contract import CheckContext, JobKind, JobParameters, JobResultModel
from backend.jobs.frames import FramesColumns
from backend.jobs.hip_load import HipLoadCheck
from backend.jobs.queues import DEFAULT_QUEUE

MOTION_FORMATS = ("mot", "sto", "bvh", "c3d")


class HipInverseDynamicsParameters(JobParameters):
    """Hip angles and hip contact forces per frame from an uploaded recording."""

    motion_upload_id: uuid.UUID = Field(description="OpenSim IK .mot/.sto, BVH or C3D (model joint angles)")
    grf_mot_upload_id: uuid.UUID | None = Field(None, description="Measured external loads (OpenSim .mot)")
    grf_xml_upload_id: uuid.UUID | None = Field(None, description="OpenSim ExternalLoads .xml for the .mot")
    model_upload_id: uuid.UUID | None = Field(None, description="OpenSim .osim model (instead of scaling)")
    side: Literal["left", "right"] | None = Field(None, description="Default: the patient's operated side")
    height_m: float | None = Field(None, ge=1.0, le=2.3, description="Default: the patient's height")
    mass_kg: float | None = Field(None, ge=25, le=250, description="Default: the patient's mass")
    cutoff_hz: float = Field(6.0, gt=0.5, le=30, description="Zero-lag low-pass cut-off, Hz")

    @model_validator(mode="after")
    def _grf_pair(self) -> "HipInverseDynamicsParameters":
        if (self.grf_mot_upload_id is None) != (self.grf_xml_upload_id is None):
            raise ValueError("grf_mot_upload_id and grf_xml_upload_id go together")
        return self


#: the one case an old result cannot fill (migration 0011 fills the rest)
_SEAT_OFF_UNKNOWN = ("null only in a result with estimated reactions stored before seat-off was reported "
                     "(2026-12-24): the estimate found it but did not store it")


class InverseDynamicsSummary(JobResultModel):
    n_frames: int
    peak_hip_force_bw: float = Field(description="Peak |hip contact force|, body weights")
    peak_time_s: float
    max_reserve_torque_Nm: float
    frames_with_reserves: int = Field(description="Frames where a reserve actuator gave 1 N·m or more")
    static_optimisation_converged: bool
    max_pelvis_residual_force_N: float
    max_pelvis_residual_moment_Nm: float
    seat_off_s: list[float] | None = Field(description="Seat-off times, s; " + _SEAT_OFF_UNKNOWN)
    peak_after_seat_off_bw: list[float] | None = Field(description="Each rise's peak hip force, body weights; "
                                                                   + _SEAT_OFF_UNKNOWN)


class HipInverseDynamicsResult(JobResultModel):
    """The engine's inverse-dynamics record (``InverseDynamicsResult.to_dict``) plus the frames
    columns the cup optimisation reads. Per-frame arrays are lists over frames."""

    source: str
    side: Literal["left", "right"]
    model: str = Field(description="The musculoskeletal model's name")
    mass_kg: float
    body_weight_N: float
    cutoff_hz: float
    grf_source: str
    static_optimisation_balance: str = Field(description="Which joints' moments the muscles balanced "
                                             "(``engine.inverse.settings.Balance``; migration 0011 gave results "
                                             "from before it was reported the only balance then, eq. 3.14's hip)")
    static_optimisation_strengths: str = Field(description="Where the muscle strengths came from "
                                               "(``engine.inverse.settings.StrengthSource``; results from before it "
                                               "was reported: generic, the only source then)")
    muscle_geometry: str = Field(description="How the muscle paths were found "
                                 "(``engine.inverse.settings.GeometrySource``)")
    frame: str = Field(description="The frames of the forces, in words")
    summary: InverseDynamicsSummary
    notes: list[str]
    time_s: list[float]
    hip_flexion_deg: list[float]
    hip_adduction_deg: list[float]
    hip_rotation_deg: list[float]
    hip_force_on_head_femur_N: list[list[float]] = Field(description="Per frame (x, y, z), femur frame, N")
    hip_moment_Nm: list[list[float]] = Field(description="Per frame, the net hip moment, N·m")
    reserve_torques_Nm: list[list[float]] = Field(description="Per frame, each reserve actuator's torque, N·m")
    muscle_names: list[str]
    muscle_forces_N: list[list[float]] = Field(description="Per frame, each muscle's force (muscle_names), N")
    grf_force_N: dict[str, list[list[float]]] = Field(description="Per side r/l: per frame (x, y, z), ground "
                                                                  "frame (Y up), N")
    grf_cop_m: dict[str, list[list[float]]] = Field(description="Per side r/l: centre of pressure per frame, m")
    support: list[list[int]] | None = Field(description="Per frame (right, left) contact flags when the ground "
                                                        "reactions were estimated; null when measured")
    seat_off_s: list[float] | None = Field(description="Seat-off times, s (as in the summary); " + _SEAT_OFF_UNKNOWN)
    phase: list[str] | None = Field(description="Per frame (``engine.inverse.seat.PHASES``), from measured plates "
                                                "with a seated phase; otherwise null")
    joint_torques: dict[str, list[float]] = Field(description="Per coordinate: generalised force per frame, N·m "
                                                              "(N for translations)")
    pelvis_residuals: dict[str, list[float]] = Field(description="Per pelvis coordinate: residual per frame, N or "
                                                                 "N·m")
    frames: FramesColumns
    reactions: str = Field(description="Which ground reactions these hip forces rest on (measured by force "
                                       "plates or estimated from the motion) and how that was validated, in words")
    hip_load_check: HipLoadCheck = Field(description="The peak hip force against the range measured in vivo")
    hip_load_limitation: str | None = Field(description="In words, when the peak is above the range measured in "
                                                        "vivo; null otherwise")

def check(params: HipInverseDynamicsParameters, ctx: CheckContext) -> None:
    expected = {"motion_upload_id": MOTION_FORMATS, "grf_mot_upload_id": ("mot", "sto"),
                "grf_xml_upload_id": ("xml",), "model_upload_id": ("osim",)}
    for field, formats in expected.items():
        upload_id = getattr(params, field)
        if upload_id is None:
            continue
        upload = ctx.session.get(Upload, upload_id)
        if upload is None or upload.organisation_id != ctx.organisation_id:
            raise FieldError(field, "upload not found")
        if upload.file_format not in formats:
            raise FieldError(field, f"expected a {'/'.join('.' + f for f in formats)} file, got {upload.filename!r}")
    patient = ctx.session.get(Patient, ctx.patient_id) if ctx.patient_id else None
    if params.model_upload_id is None and patient is None and (params.height_m is None or params.mass_kg is None):
        raise FieldError("height_m", "give height_m and mass_kg, a model_upload_id, or a patient_id")


KIND = JobKind("hip_inverse_dynamics", HipInverseDynamicsParameters, HipInverseDynamicsResult, DEFAULT_QUEUE, check)
