"""What every job kind declares: its parameters model, its checks against stored records, its
result model and its queue. One module per kind in ``backend.jobs.kinds`` holds these; the worker's
runner of the same file name in ``worker.runners`` computes the result (docs/job-kinds.md)."""

from __future__ import annotations

import uuid
from collections.abc import Callable
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict
from sqlalchemy.orm import Session


class JobParameters(BaseModel):
    """Base of every kind's parameters: unknown fields are refused, so that a misspelt option is a
    422, not silently ignored."""

    model_config = ConfigDict(extra="forbid")


class JobResultModel(BaseModel):
    """Base of every kind's result and of each block in it (those the engine's ``to_json`` writes
    too: every key declared, unknown ones refused): the runner's output is validated against it
    before it is stored, so the stored JSON is what the OpenAPI spec says. Units are in the field
    names."""

    model_config = ConfigDict(extra="forbid")


@dataclass(frozen=True)
class CheckContext:
    """What a kind's checks may read: the database session and whose request it is."""

    session: Session
    organisation_id: uuid.UUID
    patient_id: uuid.UUID | None = None


#: (validated parameters, context) -> None; raises ``backend.core.errors.FieldError`` with a ``loc``
#: relative to the parameters when a referenced record or file is unusable
Check = Callable[[JobParameters, CheckContext], None]


@dataclass(frozen=True)
class JobKind:
    name: str
    parameters: type[JobParameters]
    result: type[JobResultModel]
    queue: str
    check: Check | None = None

    @property
    def description(self) -> str:
        return (self.parameters.__doc__ or "").strip()
