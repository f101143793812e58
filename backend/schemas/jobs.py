"""Job schemas. ``parameters`` are validated per kind and results typed per kind
(``backend.jobs.kinds``)."""

from __future__ import annotations

import uuid
from datetime import UTC, datetime
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, Field, RootModel, computed_field, create_model

from backend.db.models import JobStatus
from backend.jobs.kinds import JOB_KINDS
from backend.schemas.common import ORMModel, RequestModel


def _create_body(name: str) -> type[RequestModel]:
    """``POST /jobs``'s body for one kind: ``kind`` names it, ``parameters`` is its parameters model
    (omitted: ``{}``, validated like any other value, so a required parameter is still named)."""
    kind = JOB_KINDS[name]
    title = "".join(part.title() for part in name.split("_")) + "JobCreate"
    return create_model(
        title, __base__=RequestModel, __doc__=f"A ``{name}`` job: {kind.description}",
        kind=(Literal[name], Field(description="The job kind (GET /api/v1/jobs/kinds lists them)")),  # type: ignore[valid-type]
        parameters=(kind.parameters, Field(default={}, validate_default=True)),
        patient_id=(uuid.UUID | None, None))


#: the ``POST /jobs`` body of each kind, built from the registry (a new kind needs no edit here)
JOB_CREATE_TYPES = {name: _create_body(name) for name in JOB_KINDS}
#: the body of ``POST /jobs``: one model per kind, told apart by ``kind``, so the spec (and the
#: generated client) carries each kind's parameters schema; a named model, so the spec names the body
#: ``JobCreate`` (not FastAPI's ``Body``); the route reads the member as ``body.root``. pydantic names
#: the member in an error's ``loc`` (``body.diagnostic.parameters.steps``) and an unknown kind at the
#: body; ``job_create_errors`` gives them the API's locs (``body.parameters.steps``, ``body.kind``).
class JobCreate(RootModel[Annotated[Union[tuple(JOB_CREATE_TYPES.values())], Field(discriminator="kind")]]):  # noqa: UP007
    """A job to queue: its ``kind`` and that kind's ``parameters`` (one body schema per kind)."""


def unknown_kind_error(kind: Any) -> dict[str, Any]:
    """The 422 error of a ``kind`` that names no job kind."""
    return {"loc": ("body", "kind"), "type": "enum", "input": kind,
            "msg": f"unknown job kind {kind!r}; known kinds: {', '.join(sorted(JOB_KINDS))}"}


def job_create_errors(errors: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The validation errors of a ``JobCreate`` body as the API words them: the kind's member dropped
    from each ``loc``, a missing ``kind``, one that is not a string, or one that names no kind at
    ``body.kind``. Errors of other bodies pass unchanged."""
    out = []
    for error in errors:
        loc, body = tuple(error.get("loc", ())), error.get("input")
        if loc == ("body",) and error.get("type") == "union_tag_not_found" and isinstance(body, dict):
            error = {"loc": ("body", "kind"), "type": "missing", "msg": "Field required", "input": body}
        elif loc == ("body",) and error.get("type") == "union_tag_invalid" and isinstance(body, dict):
            kind = body.get("kind")
            error = unknown_kind_error(kind) if isinstance(kind, str) else {
                "loc": ("body", "kind"), "type": "string_type", "msg": "Input should be a valid string", "input": kind}
        elif len(loc) >= 2 and loc[0] == "body" and loc[1] in JOB_CREATE_TYPES:
            error = {**error, "loc": ("body", *loc[2:])}
        out.append(error)
    return out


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

    @computed_field(description="Seconds the running job should still take, from its own rate (elapsed × "
                                "(1 − progress) / progress); null until it has done a tenth, and once it ended")
    @property
    def estimated_remaining_s(self) -> float | None:
        if self.status != JobStatus.running or self.started_at is None or self.progress < 0.1:
            return None
        started = self.started_at if self.started_at.tzinfo else self.started_at.replace(tzinfo=UTC)
        elapsed_s = max((datetime.now(UTC) - started).total_seconds(), 0.0)
        return round(elapsed_s * (1.0 - self.progress) / self.progress, 1)


class SubtaskCounts(BaseModel):
    """A job's fan-out (knee placements evaluated as sub-tasks), counted by status."""

    total: int
    queued: int = 0
    running: int = 0
    succeeded: int = 0
    failed: int = 0
    cancelled: int = 0
    workers: list[str] = Field(default_factory=list, description="Workers that ran at least one of them")


class SubtaskPublic(ORMModel):
    """One sub-task of a job (a knee placement evaluated on whichever worker claimed it)."""

    id: uuid.UUID
    position: int
    status: JobStatus
    attempts: int
    worker_host: str | None
    started_at: datetime | None
    finished_at: datetime | None


class AdminJobPublic(JobPublic):
    """A job in the admin monitor: with its patient's MRN and its sub-tasks' counts."""

    patient_mrn: str | None = Field(None, description="The patient's MRN, when the job has a patient")
    subtasks: SubtaskCounts | None = Field(None, description="Its sub-tasks by status; null: it has none")


class ConditionPublic(BaseModel):
    name: str
    implied_by_profile_flag: str | None = Field(description="The patient profile flag that implies it, if any")


class JobKindPublic(BaseModel):
    name: str
    queue: str
    description: str
    parameters_schema: dict[str, Any]
    result_schema: dict[str, Any]
    conditions: list[ConditionPublic] | None = Field(
        None, description="predictive_simulation: the conditions library and the profile flags implying them")


def _result_envelope(name: str):  # noqa: ANN202
    kind = JOB_KINDS[name]
    title = "".join(part.title() for part in name.split("_")) + "JobResult"
    return create_model(title, job_id=(uuid.UUID, ...), kind=(Literal[name], ...),  # type: ignore[valid-type]
                        result=(kind.result, ...))


#: the ``GET /jobs/{id}/result`` envelope of each kind
JOB_RESULT_TYPES = {name: _result_envelope(name) for name in JOB_KINDS}
#: the response of ``GET /jobs/{id}/result``: one envelope per kind, told apart by ``kind``
JobResult = Annotated[Union[tuple(JOB_RESULT_TYPES.values())], Field(discriminator="kind")]  # noqa: UP007
