"""Plan schemas: a patient and the parts of the plan: the hip part (an implant, activities
predicted, recorded or uploaded, and the cup settings; its fields at the top level of the body) and
the knee part (``knee``); each part is composed from the parameter models of the job kinds it runs,
so its bounds are theirs (docs/job-kinds.md). A plan holds a hip part (``activities`` given), a knee
part, or both."""

from __future__ import annotations

import uuid
from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field, model_validator

from backend.db.models import PlanStatus
from backend.jobs.hip_load import HipLoadCheck
from backend.jobs.kinds.cup_optimisation import (
    CupOptimisationResult,
    CupSettings,
    MobilityEffect,
    OptimaRow,
    Recommendation,
)
from backend.jobs.kinds.hip_inverse_dynamics import HipInverseDynamicsParameters
from backend.jobs.kinds.knee_evaluation import (
    CoSimulationSummary,
    KneeBands,
    KneeCalibrationFields,
    KneeCaseFields,
    KneeEvaluationResult,
)
from backend.jobs.kinds.knee_placement import KneePlacementResult, KneeTargetFields
from backend.jobs.kinds.knee_sensitivity import KneeSensitivityResult
from backend.jobs.kinds.predictive_simulation import (
    ConditionName,
    PredictedActivityFields,
    PredictedMotionFields,
)
from backend.jobs.motions import MotionInput
from backend.schemas.common import Line, ORMModel
from backend.schemas.jobs import JobPublic


class PredictedActivity(PredictedActivityFields):
    """A motion predicted for this patient; conditions and the seat default to the patient profile."""

    type: Literal["predicted"] = "predicted"
    name: Line | None = Field(None, min_length=1, max_length=80, description="Default: the activity")
    conditions: list[ConditionName] | None = Field(None, description="Library conditions; default: those the "
                                                                      "patient profile implies (GET /jobs/kinds)")


class UploadedActivity(MotionInput):
    """Hip angles and contact forces from uploaded files (frames CSV, or OpenSim .mot + force file)."""

    type: Literal["uploaded"] = "uploaded"


class RecordedActivity(HipInverseDynamicsParameters):
    """A recorded motion (OpenSim IK, BVH or C3D) whose hip forces the plan computes first by
    inverse dynamics, without force plates unless GRF files are given."""

    type: Literal["recorded"] = "recorded"
    name: Line = Field(min_length=1, max_length=80)


Activity = Annotated[PredictedActivity | UploadedActivity | RecordedActivity, Field(discriminator="type")]


class HipPlanPart(CupSettings):
    """The hip part of a plan: the cup job's own settings and the activities it combines (a plan
    without activities has no hip part)."""

    activities: list[Activity] = Field(default_factory=list, max_length=10)

    @model_validator(mode="after")
    def _names_unique(self) -> HipPlanPart:
        names = [a.name or getattr(a, "activity", "") for a in self.activities]
        if len(set(names)) != len(names):
            raise ValueError(f"activity names must be unique, got {names}; name repeated activities")
        return self


class KneePlanPart(KneeCaseFields, KneeTargetFields, KneeCalibrationFields):
    """The knee part of a plan (TKA): the patient's co-simulated sit-to-stand at the reference
    placement (``knee:evaluation``), then on its loads the sensitivity (``knee:sensitivity``) and
    the placement optimisation (``knee:placement``) towards the targets, the sit-to-stand
    re-co-simulated at each round's optimum until the placement settles (§5.7)."""


class PlanCreate(HipPlanPart):
    """A plan for one patient: a hip part (``activities`` and the cup settings), a knee part
    (``knee``), or both."""

    patient_id: uuid.UUID
    name: Line = Field("", max_length=200)
    knee: KneePlanPart | None = Field(None, description="The knee part (TKA)")

    @model_validator(mode="after")
    def _some_part(self) -> PlanCreate:
        if not self.activities and self.knee is None:
            raise ValueError("a plan needs a hip part (activities) or a knee part (knee), or both")
        return self


class PlanPublic(ORMModel):
    id: uuid.UUID
    organisation_id: uuid.UUID
    patient_id: uuid.UUID
    hip_implant_id: uuid.UUID | None
    name: str
    status: PlanStatus
    progress: float = Field(description="0–1 over all of the plan's steps")
    progress_message: str
    specification: dict[str, Any]
    jobs: list[JobPublic]
    created_at: datetime
    finished_at: datetime | None
    estimated_remaining_s: float | None = Field(None, description="Seconds the plan should still take (its steps' "
                                                "measured costs and the running step's own rate; null once it "
                                                "has ended)")
    review_reason: str | None = Field(None, description="Why the plan needs review before use (status "
                                                        "``needs_review``: a solve did not converge), in words")


class PlanCupResult(CupOptimisationResult):
    job_id: uuid.UUID


class PredictedMotion(PredictedMotionFields):
    """A predicted activity's result without its frames (those are the cup job's input)."""

    job_id: uuid.UUID
    converged: bool


class RecordedMotion(BaseModel):
    """A recorded activity's hip-force result in a few fields (its frames are the cup job's input):
    which ground reactions it rests on, its peak, and the peak against the range measured in vivo."""

    job_id: uuid.UUID
    grf_source: Literal["measured", "estimated"] = Field(description="measured: force plates; estimated: from "
                                                                     "the motion")
    n_frames: int
    peak_hip_force_bw: float = Field(description="Peak hip contact force, body weights")
    peak_time_s: float = Field(description="When the peak occurs, s from the recording's start")
    static_optimisation_converged: bool
    reactions: str = Field(description="Which reactions were measured and how that was validated, in words")
    hip_load_check: HipLoadCheck
    hip_load_limitation: str | None = Field(description="In words, when the peak is above the in vivo range; "
                                                        "null otherwise")


class _ComponentMove(BaseModel):
    """One DoF of one component's placement change, in the surgeon's terms (thesis Fig. 5.14 signs)."""

    component: Literal["femoral", "tibial"]
    dof: Literal["anterior", "superior", "lateral", "abduction", "internal", "flexion"]
    value: float = Field(description="mm for anterior/superior/lateral, deg for abduction/internal/flexion")
    unit: Literal["mm", "deg"]


class DisplacementRow(_ComponentMove):
    """One DoF of the recommended placement, in the surgeon's terms (thesis Fig. 5.14 signs)."""

    at_bound: bool = Field(description="The optimiser stopped at this DoF's bound")


class KneeFoldedMove(_ComponentMove):
    """A change of placement the optimiser found, below what a surgeon can set."""

    words: str = Field(description="The move in words, e.g. 'Move the tibial component 1.1 mm anteriorly'")


class KneeMove(KneeFoldedMove):
    """One change of placement a surgeon can set, with its expected effect (linear, from the sensitivity)."""

    expected_change: dict[str, dict[str, float | None]] | None = Field(
        description="{low|mid|high: {I_LD, I_LB, alpha_VV_deg}}: this move's expected change of each band's "
                    "mean (alpha_VV in deg); null without a sensitivity at the reference placement")
    expected_words: list[str] = Field(description="The expected changes worth mentioning, in words")
    weighted_gain: float | None = Field(description="The move's expected improvement of eq. 5.16's index "
                                                    "terms (the ranking key); null without a sensitivity")


class KneeIndexChange(BaseModel):
    """A band's index that moved towards (better) or away from (worse) its target."""

    index: Literal["I_LD", "I_LB", "alpha_VV_deg"]
    band: Literal["low", "mid", "high"]
    before: float
    after: float
    target: float
    words: str


class KneeRecommendation(BaseModel):
    """The knee recommendation first: the moves that matter in order of effect, what gets worse, the
    moves below what a surgeon can set folded away, and each index defined in words."""

    summary: str = Field(description="The recommendation in one or two sentences")
    moves: list[KneeMove] = Field(description="Moves of at least the settable size, largest expected gain first")
    folded: list[KneeFoldedMove] = Field(description="Moves below the settable size (not worth setting)")
    better: list[KneeIndexChange]
    worse: list[KneeIndexChange]
    settable: dict[str, float] = Field(description="The smallest settable change: {mm, deg}")
    ranked_by: str
    definitions: dict[str, str] = Field(description="I_LD, I_LB and alpha_VV_deg in plain words")
    dofs: list[str]


class PlanKneeResult(BaseModel):
    """The knee part: recommended displacement, indices before/after, sensitivity, the jobs' results."""

    converged: bool = Field(description="Co-simulation, every 12-DoF solve and the optimiser converged")
    side: Literal["left", "right"] = Field(description="The operated knee. The model is a right knee; a left knee "
                                                       "is its mirror image, so medial, lateral, internal and "
                                                       "abduction keep their anatomical meaning and every index "
                                                       "and displacement holds as it is; the 3D view is mirrored")
    recommendation: KneeRecommendation
    recommended_displacement: list[DisplacementRow]
    bands_before: KneeBands
    bands_after: KneeBands
    cost_before: float
    cost_after: float
    evaluation_job_id: uuid.UUID
    sensitivity_job_id: uuid.UUID
    placement_job_id: uuid.UUID
    evaluation: KneeEvaluationResult
    sensitivity: KneeSensitivityResult
    placement: KneePlacementResult


class PlanResult(BaseModel):
    plan_id: uuid.UUID
    status: PlanStatus = Field(description="succeeded, or needs_review: every step ran but a solve did not "
                                           "converge (the reason in review_reason)")
    review_reason: str | None = Field(None, description="Why the plan needs review before use; null when it "
                                                        "succeeded")
    recommendation: Recommendation | None = Field(description="The recommended cup orientation: the plan's "
                                                              "criterion over all activities, then alternatives; "
                                                              "null without a hip part")
    optima_table: list[OptimaRow] = Field(description="Hip part (empty without one)")
    cup: PlanCupResult | None = Field(description="The cup optimisation result (grids, optima, tilt study); "
                                                  "null without a hip part")
    predicted_motions: dict[str, PredictedMotion] = Field(description="Per predicted activity: summary and series")
    recorded_motions: dict[str, RecordedMotion] = Field(
        default_factory=dict, description="Per recorded activity (hip forces by inverse dynamics): the ground "
                                          "reactions used and the peak")
    knee: PlanKneeResult | None = Field(description="The knee part; null without one")
    artifacts: list[str]


class PredictedMotionSummary(BaseModel):
    """A predicted activity in a few numbers (the full result has its series and stick figure)."""

    job_id: uuid.UUID
    converged: bool
    duration_s: float
    peak_hip_flexion_deg: float
    peak_hip_contact_force_bw: float


class KneeSummary(BaseModel):
    """The knee part in a few fields: whether it converged, the recommended displacement, the band
    means before and after (the full result has every frame, the sensitivity and the jobs' results)."""

    converged: bool = Field(description="Co-simulation, every 12-DoF solve and the optimiser converged")
    co_simulation: CoSimulationSummary = Field(description="How the knee loads were found (status "
                                                            "converged / sek-not-converged / frames-not-converged)")
    unconverged_frames: int = Field(description="Knee positions of the evaluation that could not be solved")
    side: Literal["left", "right"] = Field(description="The operated knee (the right-knee model, mirrored for a left one)")
    recommendation: KneeRecommendation = Field(description="The recommendation first, as in the full result")
    recommended_displacement: list[DisplacementRow]
    bands_before: KneeBands
    bands_after: KneeBands
    evaluation_job_id: uuid.UUID
    sensitivity_job_id: uuid.UUID
    placement_job_id: uuid.UUID


class PlanResultSummary(BaseModel):
    """``GET /plans/{id}/result?view=summary``: what a hospital system stores or shows, under 20 kB
    (the full result, with grids, frames and series, is ~0.6 MB)."""

    plan_id: uuid.UUID
    status: PlanStatus = Field(description="succeeded, or needs_review (the reason in review_reason)")
    review_reason: str | None
    recommendation: Recommendation | None = Field(description="The recommended cup orientation; null without a "
                                                              "hip part")
    optima_table: list[OptimaRow] = Field(description="Hip part (empty without one)")
    mobility_effect: MobilityEffect | None = Field(None, description="How the patient's spinopelvic mobility moved "
                                                                     "the recommended cup (stiff or hypermobile "
                                                                     "patients with a predicted sit-to-stand)")
    predicted_motions: dict[str, PredictedMotionSummary]
    recorded_motions: dict[str, RecordedMotion] = Field(default_factory=dict, description="Per recorded "
                                                        "activity: the ground reactions used and the peak")
    knee: KneeSummary | None = Field(description="The knee part; null without one")
    artifacts: list[str] = Field(description="Paths relative to /api/v1 (the hip's maps; none for a knee-only plan)")
