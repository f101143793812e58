"""The registry of job kinds: each kind names its parameter schema and the queue it runs on.

The API validates ``parameters`` against the kind's schema before anything is stored; the worker's
runner for that kind (``worker.runners``) receives the validated parameters.
"""

from __future__ import annotations

import uuid
from collections.abc import Callable
from dataclasses import dataclass

from pydantic import Field
from sqlalchemy.orm import Session

from backend.jobs import cup_optimisation, inverse, predictive
from backend.jobs.parameters import JobParameters

DEFAULT_QUEUE = "default"
#: long predictive solves run on their own queue so that short jobs never wait behind them
SIMULATION_QUEUE = "simulations"

#: (validated parameters, session, organisation id, patient id) -> None; raises ``MotionInputError``
#: (with ``loc``) or ``LookupError("field: message")`` when a referenced record or file is unusable
ReferenceCheck = Callable[[JobParameters, Session, uuid.UUID, uuid.UUID | None], None]


class DiagnosticParameters(JobParameters):
    """A short numpy + CasADi/IPOPT check that proves the worker path end to end."""

    matrix_size: int = Field(200, ge=2, le=2000, description="Size of the random linear system")
    steps: int = Field(5, ge=1, le=50, description="Progress steps to report")
    step_delay_s: float = Field(0.1, ge=0, le=5, description="Pause between steps, s")
    fail: bool = Field(False, description="Raise an error inside the worker (tests the failure path)")


@dataclass(frozen=True)
class JobKind:
    name: str
    parameters: type[JobParameters]
    queue: str
    description: str
    check_references: ReferenceCheck | None = None


JOB_KINDS: dict[str, JobKind] = {
    kind.name: kind
    for kind in (
        JobKind("diagnostic", DiagnosticParameters, DEFAULT_QUEUE, DiagnosticParameters.__doc__ or ""),
        JobKind("cup_optimisation", cup_optimisation.CupOptimisationParameters, DEFAULT_QUEUE,
                cup_optimisation.CupOptimisationParameters.__doc__ or "",
                cup_optimisation.check_references),
        JobKind("predictive_simulation", predictive.PredictiveSimulationParameters, SIMULATION_QUEUE,
                predictive.PredictiveSimulationParameters.__doc__ or "", predictive.check_references),
        JobKind("hip_inverse_dynamics", inverse.HipInverseDynamicsParameters, DEFAULT_QUEUE,
                inverse.HipInverseDynamicsParameters.__doc__ or "", inverse.check_references),
    )
}
