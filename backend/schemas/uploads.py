"""Uploaded input files."""

from __future__ import annotations

import uuid
from datetime import datetime

from backend.schemas.common import ORMModel


class UploadPublic(ORMModel):
    id: uuid.UUID
    filename: str
    file_format: str
    size_bytes: int
    sha256: str
    created_at: datetime
