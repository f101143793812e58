"""Motions a job reads from uploaded files: a frames CSV (HIP-CONVENTIONS.md) or an OpenSim
coordinates file paired with a force file. The same code checks them in the API (so a malformed
file is refused at submission, naming its line and column) and loads them in the worker."""

from __future__ import annotations

import uuid
from collections.abc import Callable, Sequence
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

#: (filename, bytes) of an upload of the caller's organisation; raises LookupError if there is none
FetchUpload = Callable[[uuid.UUID], tuple[str, bytes]]


class MotionInput(BaseModel):
    """One activity: either ``frames_upload_id``, or ``motion_upload_id`` with ``forces_upload_id``."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field(min_length=1, max_length=80, description="Activity name, e.g. sit-to-stand")
    frames_upload_id: uuid.UUID | None = Field(None, description="Frames CSV (HIP-CONVENTIONS.md)")
    motion_upload_id: uuid.UUID | None = Field(None, description="OpenSim .mot/.sto coordinates")
    forces_upload_id: uuid.UUID | None = Field(None, description="Force file for the .mot (JointReaction .sto)")
    side: Literal["left", "right"] | None = Field(None, description="Hip side; default: the patient's operated side")

    @model_validator(mode="after")
    def _one_source(self) -> "MotionInput":
        opensim = self.motion_upload_id is not None or self.forces_upload_id is not None
        if self.frames_upload_id is not None and opensim:
            raise ValueError("give either frames_upload_id or motion_upload_id + forces_upload_id, not both")
        if self.frames_upload_id is None and (self.motion_upload_id is None or self.forces_upload_id is None):
            raise ValueError("give frames_upload_id, or both motion_upload_id and forces_upload_id")
        return self


def load_motions(inputs: Sequence[MotionInput], fetch: FetchUpload, default_side: str,
                 body_weight_N: float | None, loc: tuple = ("motions",)):
    """The engine's ``Motion`` objects; raises ``MotionInputError`` naming the input and the file."""
    from worker.engine.hip import FramesFormatError, read_frames_csv, read_opensim_motion

    motions = []
    for index, item in enumerate(inputs):
        side = item.side or default_side
        field = "frames_upload_id" if item.frames_upload_id else "motion_upload_id"
        try:
            if item.frames_upload_id:
                _, content = fetch(item.frames_upload_id)
                motions.append(read_frames_csv(content.decode("utf-8"), name=item.name,
                                               body_weight_N=body_weight_N, side=side))
            else:
                _, motion = fetch(item.motion_upload_id)
                field = "forces_upload_id"
                _, forces = fetch(item.forces_upload_id)
                field = "motion_upload_id"
                motions.append(read_opensim_motion(motion.decode("utf-8"), forces.decode("utf-8"), side=side,
                                                   name=item.name, body_weight_N=body_weight_N))
        except LookupError as exc:
            raise MotionInputError((*loc, index, field), f"upload not found: {exc}") from exc
        except (FramesFormatError, ValueError, UnicodeDecodeError) as exc:
            raise MotionInputError((*loc, index, field), str(exc)) from exc
    names = [m.name for m in motions]
    if len(set(names)) != len(names):
        raise MotionInputError((*loc,), f"activity names must be unique, got {names}")
    return motions


class MotionInputError(ValueError):
    def __init__(self, loc: tuple, message: str) -> None:
        super().__init__(message)
        self.loc = loc
