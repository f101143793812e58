"""Job runners: one thin function per job kind that turns validated parameters into a result by
calling the engine. A runner reports progress through its ``JobContext`` and returns a JSON-able dict.

Adding a kind: its parameter schema in ``backend.jobs.kinds`` and its runner module here.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from backend.jobs.parameters import JobParameters
from worker.runners import cup_optimisation, diagnostic, hip_inverse_dynamics, predictive_simulation
from worker.runners.context import JobCancelled, JobContext, JobFailed

Runner = Callable[[JobParameters, JobContext], dict[str, Any]]

RUNNERS: dict[str, Runner] = {
    "diagnostic": diagnostic.run,
    "cup_optimisation": cup_optimisation.run,
    "predictive_simulation": predictive_simulation.run,
    "hip_inverse_dynamics": hip_inverse_dynamics.run,
}

__all__ = ["RUNNERS", "JobCancelled", "JobContext", "JobFailed", "Runner"]
