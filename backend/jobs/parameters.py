"""Base of every job kind's parameter schema."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class JobParameters(BaseModel):
    """Unknown fields are refused so that a misspelt option is a 422, not silently ignored."""

    model_config = ConfigDict(extra="forbid")
