"""The ``knee_sensitivity`` job kind (thesis §5.7, Fig. 5.19): each of the 12 placement DoFs moved
by ±1 mm / ±3° from a base placement, one at a time, under the loads of one co-simulated
sit-to-stand; the change of the band means of I_LD, I_LB and α_VV. The 24 perturbed solves are
independent sub-tasks spread over every live worker (``worker/runners/knee/fanout.py``)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from backend.core.errors import FieldError
from backend.jobs.contract import JobKind, JobResultModel
from backend.jobs.kinds.knee_evaluation import (
    KneeBands,
    KneeEvaluationParameters,
    KneeResultProvenance,
    UndefinedFrames,
    check,
)
from backend.jobs.queues import SIMULATION_QUEUE

ComponentName = Literal["femoral", "tibial"]
DofName = Literal["anterior", "superior", "lateral", "abduction", "internal", "flexion"]
BandName = Literal["low", "mid", "high"]


class KneeSensitivityParameters(KneeEvaluationParameters):
    """±1 mm / ±3° effects of the 12 placement DoFs on the flexion-band means of I_LD, I_LB, α_VV
    around ``placement`` (thesis Fig. 5.19)."""


class SensitivityEffect(JobResultModel):
    """Band mean of the per-frame change, over frames converged in both solves (null: none)."""

    component: ComponentName
    dof: DofName
    step: float = Field(description="±1 mm (translations) or ±3 deg (rotations)")
    band: BandName
    d_I_LD: float | None
    d_I_LB: float | None
    d_alpha_VV_deg: float | None
    n_frames: int
    converged: bool = Field(description="Every movement frame of the perturbed solve converged and both indices "
                            "are defined at each (``solver_converged`` and no ``undefined_frames``)")
    solver_converged: bool = Field(description="Every movement frame of the perturbed solve converged in the "
                                   "12-DoF solve")
    undefined_frames: UndefinedFrames = Field(description="Solved movement frames of the perturbed solve where an "
                                              "index is undefined (a compartment unloaded, one side's ligaments slack)")


class SensitivityBaseline(JobResultModel):
    bands: KneeBands
    converged: bool


class FanOutSummary(JobResultModel):
    """How the perturbed solves ran: one sub-task each, on whichever worker claimed it."""

    subtasks: int
    workers: list[str] = Field(description="Worker hosts that evaluated at least one sub-task")
    retried: int = Field(description="Sub-tasks run again after their worker was lost")
    wall_time_s: float


class KneeSensitivityResult(KneeResultProvenance):
    """``Sensitivity.to_json``: 24 perturbations × 3 bands."""

    converged: bool
    solve_time_s: float
    baseline: SensitivityBaseline
    effects: list[SensitivityEffect] = Field(min_length=72, max_length=72)
    placement: dict[str, dict[str, float]] = Field(description="The base placement, mm / deg")
    fan_out: FanOutSummary


def check_sensitivity(params: KneeSensitivityParameters, ctx) -> None:
    """The evaluation's checks; calibration belongs to the evaluation whose loads are reused."""
    if params.calibration_upload_id is not None:
        raise FieldError("calibration_upload_id", "a sensitivity does not calibrate the ligaments itself: run a "
                                                  "knee_evaluation with calibration_upload_id and give its id as "
                                                  "loads_job_id (the sensitivity then uses its calibrated ligaments)")
    check(params, ctx)


KIND = JobKind("knee_sensitivity", KneeSensitivityParameters, KneeSensitivityResult, SIMULATION_QUEUE,
               check_sensitivity)
