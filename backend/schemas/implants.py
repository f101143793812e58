"""Implant spec schemas. Hip defaults: thesis Table 3.1 (28 mm head, 12 mm neck... see below)."""

from __future__ import annotations

import uuid
from datetime import datetime
from typing import Annotated

from pydantic import BaseModel, Field, model_validator

from backend.schemas.common import ORMModel

# Thesis Table 3.1 (cup opening per HIP-CONVENTIONS: full shell angle, 180° = hemisphere) with
# stem antetorsion 15° as the issue fixes.
HIP_DEFAULTS = {
    "head_diameter_mm": 28.0,
    "neck_diameter_mm": 12.0,
    "cup_opening_deg": 180.0,
    "neck_shaft_angle_deg": 130.0,
    "stem_flexion_deg": 0.0,
    "stem_adduction_deg": 0.0,
    "stem_antetorsion_deg": 15.0,
}

DiameterMm = Annotated[float, Field(gt=0, le=80)]
StemAngleDeg = Annotated[float, Field(ge=-45, le=45)]


class HipImplantBase(BaseModel):
    name: str = Field(min_length=1, max_length=200)
    manufacturer: str = Field("", max_length=200)
    head_diameter_mm: DiameterMm = HIP_DEFAULTS["head_diameter_mm"]
    neck_diameter_mm: DiameterMm = HIP_DEFAULTS["neck_diameter_mm"]
    cup_opening_deg: float = Field(HIP_DEFAULTS["cup_opening_deg"], ge=120, le=200)
    neck_shaft_angle_deg: float = Field(HIP_DEFAULTS["neck_shaft_angle_deg"], ge=90, le=180)
    stem_flexion_deg: StemAngleDeg = HIP_DEFAULTS["stem_flexion_deg"]
    stem_adduction_deg: StemAngleDeg = HIP_DEFAULTS["stem_adduction_deg"]
    stem_antetorsion_deg: StemAngleDeg = HIP_DEFAULTS["stem_antetorsion_deg"]

    @model_validator(mode="after")
    def _neck_thinner_than_head(self):
        if self.neck_diameter_mm >= self.head_diameter_mm:
            raise ValueError("neck_diameter_mm must be smaller than head_diameter_mm")
        return self


class HipImplantCreate(HipImplantBase):
    pass


class HipImplantUpdate(BaseModel):
    name: str | None = Field(None, min_length=1, max_length=200)
    manufacturer: str | None = Field(None, max_length=200)
    head_diameter_mm: DiameterMm | None = None
    neck_diameter_mm: DiameterMm | None = None
    cup_opening_deg: float | None = Field(None, ge=120, le=200)
    neck_shaft_angle_deg: float | None = Field(None, ge=90, le=180)
    stem_flexion_deg: StemAngleDeg | None = None
    stem_adduction_deg: StemAngleDeg | None = None
    stem_antetorsion_deg: StemAngleDeg | None = None


class HipImplantPublic(HipImplantBase, ORMModel):
    id: uuid.UUID
    organisation_id: uuid.UUID
    created_at: datetime
    updated_at: datetime


class KneeImplantBase(BaseModel):
    name: str = Field(min_length=1, max_length=200)
    manufacturer: str = Field("", max_length=200)
    geometry_description: str = Field("", max_length=10_000)


class KneeImplantCreate(KneeImplantBase):
    pass


class KneeImplantUpdate(BaseModel):
    name: str | None = Field(None, min_length=1, max_length=200)
    manufacturer: str | None = Field(None, max_length=200)
    geometry_description: str | None = Field(None, max_length=10_000)


class KneeImplantPublic(KneeImplantBase, ORMModel):
    id: uuid.UUID
    organisation_id: uuid.UUID
    created_at: datetime
    updated_at: datetime
