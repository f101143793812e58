"""The ``predictive_simulation`` job kind (thesis chapter 4): predict a sit-to-stand or a stoop for
the patient's body and conditions. Conditions are names from the engine's library, combined.

``PredictedActivityFields`` are the fields a plan's predicted activity shares with this job.

Thesis: *Predictive Dynamic Simulation of Human Movement Following Hip and Knee Replacement*, PhD thesis.
"""

from __future__ import annotations

from typing import Literal

from pydantic import ConfigDict, Field, model_validator

from backend.core.errors import FieldError
from backend.db.models import Patient
from backend.jobs.contract import CheckContext, JobKind, JobParameters, JobResultModel
from backend.jobs.frames import FramesColumns
from backend.jobs.hip_load import HipLoadCheck
from backend.jobs.queues import SIMULATION_QUEUE
from engine.condition_names import CONDITION_NAMES, conditions_for_profile
from engine.seat_heights import CHAIR_HEIGHT_SCALE_RANGE, seat_height_range_m
from engine.spinopelvic import PELVIC_TILT_LIMIT_DEG as TILT

ACTIVITIES = ("sit-to-stand", "stoop")
CHAIR_SCALE_LOW, CHAIR_SCALE_HIGH = CHAIR_HEIGHT_SCALE_RANGE
Activity = Literal["sit-to-stand", "stoop"]
#: the engine's library of conditions (thesis §4.3.2), as an enum in the API schema
ConditionName = Literal[CONDITION_NAMES]  # type: ignore[valid-type]


class PredictedActivityFields(JobParameters):
    """What a surgeon chooses for a predicted motion (shared by the job and a plan's activity)."""

    activity: Activity
    chair_height_m: float | None = Field(None, ge=0.30, le=0.70,
                                         description="Seat height, m (instead of chair_height_scale)")
    strength_scale: float | None = Field(None, ge=0.2, le=1.5, description="Multiplies every maximal force")
    use_pelvic_tilts: bool = Field(True, description="The patient's standing and sitting pelvic tilts set the "
                                                     "pelvis at rest (sit-to-stand: seated start, standing end; "
                                                     "stoop: standing at both ends); false: the model's own pelvis")


class PredictiveSimulationParameters(PredictedActivityFields):
    """Predict a motion for this body under these conditions (direct collocation, CasADi + IPOPT)."""

    conditions: list[ConditionName] = Field(default_factory=list, max_length=10,
                                            description="Conditions from the library, combined; empty = healthy")
    height_m: float | None = Field(None, ge=1.0, le=2.3, description="Default: the patient's height")
    mass_kg: float | None = Field(None, ge=25, le=250, description="Default: the patient's mass")
    chair_height_scale: float | None = Field(None, ge=CHAIR_SCALE_LOW, le=CHAIR_SCALE_HIGH,
                                             description="Seat height relative to the model's standard seat "
                                                         "(thesis ±25 %; below 0.75 the knee would pass 120°)")
    hip_adduction_deg: float = Field(0.0, ge=-30, le=30, description="Held constant (sagittal model)")
    hip_rotation_deg: float = Field(0.0, ge=-40, le=40, description="Held constant (sagittal model)")
    standing_pelvic_tilt_deg: float | None = Field(None, ge=-TILT, le=TILT,
                                                   description="Standing pelvic tilt, deg, anterior positive; "
                                                               "default: the patient's profile")
    sitting_pelvic_tilt_deg: float | None = Field(None, ge=-TILT, le=TILT,
                                                  description="Sitting pelvic tilt, deg, anterior positive; "
                                                              "default: the patient's profile")
    warm_start: bool = True
    mesh_intervals: int = Field(25, ge=10, le=80, description="Mesh intervals per phase")

    @model_validator(mode="after")
    def _one_chair(self) -> "PredictiveSimulationParameters":
        if self.chair_height_scale is not None and self.chair_height_m is not None:
            raise ValueError("give chair_height_scale or chair_height_m, not both")
        return self


class PredictedSeries(JobResultModel):
    """Time series of the predicted motion (``Solution.to_json``), per mesh node until ``series_until_s``."""

    time_s: list[float]
    joint_angles_deg: dict[str, list[float]]
    joint_velocities_deg_s: dict[str, list[float]]
    activations: dict[str, list[float]] = Field(description="Per actuator: activation per node, 0–1")
    chair_force_N: list[list[float]] = Field(description="Per node (anterior, up): the chair's force on the "
                                                         "buttocks, N")
    foot_force_N: list[list[float]] = Field(description="Per node (anterior, up): the ground's force on both "
                                                        "feet, N")
    hip_force_on_head_femur_N: list[list[float]] = Field(description="Per frame (x, y, z), femur frame, N")
    torques_Nm: dict[str, list[float]] = Field(description="Per joint: actuator torque per node, both sides, N·m")


class StickFigure(JobResultModel):
    """Joint positions per frame, sagittal plane, m (x anterior of the ankle, y up)."""

    joints: list[str]
    points_m: dict[str, list[list[float]]] = Field(description="Per joint: [x, y] per frame, m")
    heel_x_m: float
    toe_x_m: float
    ankle_height_m: float


class PelvicTiltsUsed(JobResultModel):
    """The pelvic tilts the predicted motion started and ended at (deg, anterior positive)."""

    standing_pelvic_tilt_deg: float
    sitting_pelvic_tilt_deg: float | None = Field(description="null for a stoop, which does not sit")


class BodyUsed(JobResultModel):
    height_m: float
    mass_kg: float
    sex: Literal["female", "male"] | None


class ConditionUsed(JobResultModel):
    """The combined condition a predicted motion was solved under: the engine's ``Condition``
    (``engine/predictive/conditions.py``, thesis §4.3.2) as its ``to_json`` writes it. The cost
    weights are those of eqs. 4.10-4.13. Fields in that JSON's (sorted) key order, so that the
    stored result is unchanged to the byte; a test checks the fields are the engine's."""

    model_config = ConfigDict(serialize_by_alias=True)

    ankle_knee_speed_weight_s2: float = Field(description="alpha of eq. 4.10: weight of the ankle and knee "
                                                          "speeds squared, (s/rad)²")
    chair_height_scale: float = Field(description="Seat height relative to the reference seated posture "
                                                  "(thesis ±25 %), dimensionless")
    description: str = Field(description="What the condition is, in words")
    effort_weight: float = Field(description="Weight of the activations squared, ||a||², dimensionless")
    hip_force_weight_per_bw2: float = Field(description="Hip pain: weight of the hip contact force squared "
                                                        "(eq. 4.12), per body weight²")
    knee_load_weight_per_bw2: float = Field(description="Knee pain: weight of the knee force and torque squared "
                                                        "(eq. 4.13), per body weight²")
    knee_torque_lever_m: float = Field(description="The lever turning the knee torque into a force in eq. 4.13, m")
    locked_joints: list[tuple[str, float]] = Field(description="(joint, angle in deg) pairs held fixed during the "
                                                               "motion (lumbar fusion: lumbar at 0 deg)")
    name: str = Field(description="The library condition's name, or the combined ones' joined by +")
    posture_weight: float = Field(description="beta of eq. 4.11: weight of the distance to the standing "
                                              "posture squared, rad⁻²")
    schema_version: int = Field(alias="schema", description="Version of the condition's JSON layout "
                                                            "(``CONDITION_SCHEMA_VERSION``)")
    seated_posture_weight: float = Field(description="Posture term before lift-off too (not in eq. 4.10; "
                                                     "docs/validation.md, \"Predictive problems\"), rad⁻²")
    speed_weight_s2: float = Field(description="gamma of eqs. 4.10-4.11: weight of the joint speeds squared, "
                                               "(s/rad)²")
    strength_scale: float = Field(description="Multiplies every maximal muscle force and torque, dimensionless")
    version: int = Field(description="The condition's own version")


class PredictedMotionFields(JobResultModel):
    """What a predicted motion's result holds besides its frames: ``Solution.summary`` (the engine
    CLI's keys), the series and the stick figure, the runner's sentences. Results stored before a
    field existed were back-filled by migration 0011 where the rest of the result gives the value."""

    activity: str = Field(description="The engine's name of the motion, e.g. sit_to_stand")
    condition: ConditionUsed = Field(description="The combined condition the problem was built with "
                                                 "(``Condition.to_json``: its parameters and schema version)")
    body: BodyUsed
    ipopt_status: str
    iterations: int
    solve_time_s: float
    build_time_s: float = Field(description="Building the solver (0 when this worker had built it), s")
    solve_cpu_time_s: float
    initial_guess: str = Field(description="Where the initial guess came from, in words")
    hip_muscle_count: int = Field(description="Hip muscles driving the contact force (0: a torque generator, so the "
                                              "force lacks muscles)")
    model_version: str
    code_version: str
    chair_friction_coefficient: float | None = Field(None, description="The seat's Coulomb friction coefficient the "
                                                                       "problem enforced; null: no friction cone")
    pelvic_tilts: PelvicTiltsUsed | None = Field(None, description="The patient's tilts used; null: the model's "
                                                                   "own pelvis (seated -13 deg, standing 0 deg)")
    duration_s: float
    settling_time_s: float = Field(description="After it every joint speed stays below 5 deg/s, s")
    lift_off_s: float | None = Field(None, description="End of the seated phase, s; null: the motion has no "
                                                       "lift-off phase")
    peak_hip_flexion_deg: float
    peak_knee_flexion_deg: float
    peak_lumbar_flexion_deg: float
    peak_trunk_lean_deg: float
    peak_hip_contact_force_bw: float
    movement_end_s: float = Field(description="End of the movement: the first node at or after settling_time_s, s")
    simulated_until_s: float = Field(description="End of the problem's horizon, s")
    hip_load_check: HipLoadCheck
    chair_force_start_bw: float = Field(description="Vertical chair force at the start, body weights")
    start_hip_flexion_deg: float = Field(description="Hip flexion at the start (seated), deg")
    start_pelvic_tilt_deg: float = Field(description="Solved pelvis tilt at the start, deg")
    end_pelvic_tilt_deg: float = Field(description="Solved pelvis tilt at the end of the horizon, deg")
    objective: float
    costs_by_term: dict[str, float] = Field(description="Integral of each cost term over the motion, dimensionless")
    series_until_s: float = Field(description="The series end here (the movement; the quiet standing after it "
                                              "is left out), s")
    hip_load_limitation: str | None = Field(description="When the peak hip force is above what instrumented "
                                                        "implants measured: the sentence saying so, with its "
                                                        "source (the page and the report show it)")
    motion_comparison: str | None = Field(description="How the model's predicted motion of this activity "
                                                      "compares with a measured one, in words with the figures")
    series: PredictedSeries
    stick_figure: StickFigure


class PredictiveSimulationResult(PredictedMotionFields):
    """The converged solution's summary (``Solution.summary``), series, frames and stick figure."""

    converged: Literal[True]
    frames: FramesColumns
    join_frames: FramesColumns | None = Field(
        description="Each phase join's second node inside the movement (the later phase's first: the "
                    "instant of the frame before it, the hip force of the later phase, which can jump "
                    "there), in time order; the cup optimisation searches them with the frames. Null: "
                    "stored before these were kept (migration 0014), so a cup search of this result "
                    "sees one force per instant, the joins' first, and may miss the worst instant "
                    "(docs/validation.md, \"The cup search over every node\")")


def check(params: PredictiveSimulationParameters, ctx: CheckContext) -> None:
    """Height and mass must come from the parameters or the patient."""
    patient = ctx.session.get(Patient, ctx.patient_id) if ctx.patient_id else None
    if patient is None and (params.height_m is None or params.mass_kg is None):
        raise FieldError("height_m", "give height_m and mass_kg, or a patient_id whose profile has them")
    if params.chair_height_m is not None:
        check_chair_height(params.chair_height_m, params.height_m or patient.height_m)
    standing, sitting = pelvic_tilts_deg(params, None if patient is None else
                                         {f: getattr(patient, f) for f in TILT_FIELDS})
    if params.activity == "sit-to-stand" and (standing is None) != (sitting is None):
        raise FieldError("sitting_pelvic_tilt_deg" if sitting is None else "standing_pelvic_tilt_deg",
                         "a sit-to-stand with pelvic tilts needs both the standing and the sitting tilt")


TILT_FIELDS = ("standing_pelvic_tilt_deg", "sitting_pelvic_tilt_deg")


def pelvic_tilts_deg(params: PredictiveSimulationParameters,
                     patient: dict | None) -> tuple[float | None, float | None]:
    """(standing, sitting) tilts the job uses, deg: its own values, else the patient profile's;
    (None, None) with ``use_pelvic_tilts`` off or nothing to take them from. A stoop uses the
    standing tilt only."""
    if not params.use_pelvic_tilts:
        return None, None
    profile = patient or {}
    standing, sitting = (getattr(params, f) if getattr(params, f) is not None else profile.get(f) for f in TILT_FIELDS)
    return standing, (sitting if params.activity == "sit-to-stand" else None)


def check_chair_height(chair_height_m: float, height_m: float) -> None:
    """The seat must be one this body can sit on with the knee within 40–120° (``FieldError`` at
    ``chair_height_m`` otherwise, so the job is refused now instead of failing in the worker)."""
    low, high = seat_height_range_m(height_m)
    if not low - 1e-9 <= chair_height_m <= high + 1e-9:
        raise FieldError("chair_height_m", f"a {chair_height_m:.2f} m seat is outside what the model can start "
                                           f"from for a {height_m:.2f} m tall patient ({low:.2f}–{high:.2f} m)")


def conditions_from_patient(patient: Patient) -> list[str]:
    """Library conditions implied by a patient profile (editable by the surgeon)."""
    return conditions_for_profile({c.name: getattr(patient, c.name) for c in Patient.__table__.columns})


KIND = JobKind("predictive_simulation", PredictiveSimulationParameters, PredictiveSimulationResult,
               SIMULATION_QUEUE, check)
