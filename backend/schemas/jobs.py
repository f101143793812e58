"""Job schemas. ``parameters`` are validated per kind (``backend.jobs.kinds``)."""

from __future__ import annotations

import uuid
from datetime import datetime
from typing import Any

from pydantic import BaseModel, Field

from backend.db.models import JobStatus
from backend.schemas.common import ORMModel


class JobCreate(BaseModel):
    kind: str = Field(description="One of the kinds listed by GET /api/v1/jobs/kinds")
    parameters: dict[str, Any] = Field(default_factory=dict)
    patient_id: uuid.UUID | None = None


class JobPublic(ORMModel):
    id: uuid.UUID
    kind: str
    status: JobStatus
    progress: float = Field(description="0–1")
    progress_message: str
    parameters: dict[str, Any]
    patient_id: uuid.UUID | None
    plan_id: uuid.UUID | None
    plan_step: str | None
    organisation_id: uuid.UUID
    owner_user_id: uuid.UUID | None
    owner_api_key_id: uuid.UUID | None
    queue: str
    error: str | None
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    code_version: str | None
    worker_host: str | None
    duration_s: float | None
    attempts: int


class JobKindPublic(BaseModel):
    name: str
    queue: str
    description: str
    parameters_schema: dict[str, Any]


class JobResult(BaseModel):
    job_id: uuid.UUID
    kind: str
    result: dict[str, Any]
