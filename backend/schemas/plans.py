"""Plan schemas: a patient, an implant and a set of activities (predicted and/or uploaded)."""

from __future__ import annotations

import uuid
from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from backend.db.models import PlanStatus
from backend.jobs.cup_optimisation import ImplantValues
from backend.jobs.inverse import HipInverseDynamicsParameters
from backend.jobs.predictive import ConditionName
from backend.jobs.motions import MotionInput
from backend.schemas.common import ORMModel
from backend.schemas.jobs import JobPublic


class PredictedActivity(BaseModel):
    """A motion predicted for this patient; conditions default to those in the patient profile."""

    model_config = ConfigDict(extra="forbid")

    type: Literal["predicted"] = "predicted"
    activity: Literal["sit-to-stand", "stoop"]
    name: str | None = Field(None, min_length=1, max_length=80, description="Default: the activity")
    conditions: list[ConditionName] | None = Field(None, description="Library conditions; default: from the "
                                                                      "patient (lumbar fusion, hip pain, knee pain)")
    chair_height_m: float | None = Field(None, ge=0.30, le=0.70, description="Default: the patient's chair height")
    strength_scale: float | None = Field(None, ge=0.2, le=1.5)


class UploadedActivity(MotionInput):
    """Hip angles and contact forces from uploaded files (frames CSV, or OpenSim .mot + force file)."""

    type: Literal["uploaded"] = "uploaded"


class RecordedActivity(HipInverseDynamicsParameters):
    """A recorded motion (OpenSim IK, BVH or C3D) whose hip forces the plan computes first by
    inverse dynamics, without force plates unless GRF files are given."""

    type: Literal["recorded"] = "recorded"
    name: str = Field(min_length=1, max_length=80)


Activity = Annotated[PredictedActivity | UploadedActivity | RecordedActivity, Field(discriminator="type")]


class PlanCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    patient_id: uuid.UUID
    name: str = Field("", max_length=200)
    hip_implant_id: uuid.UUID | None = None
    implant: ImplantValues | None = None
    activities: list[Activity] = Field(min_length=1, max_length=10)
    threshold_aid_deg: float = Field(10, ge=0, le=90)
    threshold_aed_deg: float = Field(10, ge=0, le=90)
    pelvic_tilt_deg: float = Field(0, ge=-40, le=40, description="Anterior pelvic tilt offset, deg")
    tilt_offsets_deg: list[float] = Field(default_factory=lambda: [float(x) for x in range(-20, 21)], max_length=81)

    @model_validator(mode="after")
    def _names_unique(self) -> "PlanCreate":
        names = [a.name or getattr(a, "activity", "") for a in self.activities]
        if len(set(names)) != len(names):
            raise ValueError(f"activity names must be unique, got {names}; name repeated activities")
        if self.hip_implant_id is not None and self.implant is not None:
            raise ValueError("give hip_implant_id or implant, not both")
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


class PlanResult(BaseModel):
    plan_id: uuid.UUID
    status: PlanStatus
    optima_table: list[dict[str, Any]]
    cup: dict[str, Any] = Field(description="The cup optimisation result (grids, optima, tilt study)")
    predicted_motions: dict[str, dict[str, Any]] = Field(description="Per predicted activity: summary and series")
    artifacts: list[str]
