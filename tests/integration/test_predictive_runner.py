"""The predictive runner in-process: the solver's preparation on a fresh worker is a progress step
of its own (the bar moves before IPOPT's first iteration), and the result ends with the movement."""

from __future__ import annotations

import uuid

import pytest

from backend.jobs.kinds.predictive_simulation import PredictiveSimulationParameters, PredictiveSimulationResult
from tests.backfill import refilled

pytestmark = pytest.mark.slow


class RecordingContext:
    """The part of ``JobContext`` the runner uses, recording progress instead of writing it."""

    def __init__(self) -> None:
        self.job_id = uuid.uuid4()
        self.reports: list[tuple[float, str]] = []
        self.artifacts: dict[str, tuple[str, bytes]] = {}

    def patient(self):
        return None

    def progress(self, fraction: float, message: str = "", *, force: bool = False) -> None:
        self.reports.append((fraction, message))

    def report(self, fraction: float, message: str = "") -> bool:
        self.reports.append((fraction, message))
        return True

    def cancelled(self) -> bool:
        return False

    def add_artifact(self, name: str, media_type: str, content: bytes) -> None:
        self.artifacts[name] = (media_type, content)


def test_a_fresh_build_reports_its_own_progress_and_the_result_ends_with_the_movement():
    from engine.predictive import problems
    from worker.runners.predictive_simulation import run

    problems.clear_build_cache()  # a fresh worker: the expanded solver is built in this job
    ctx = RecordingContext()
    params = PredictiveSimulationParameters(activity="stoop", height_m=1.75, mass_kg=75.0)
    output = run(params, ctx)
    preparing = [f for f, message in ctx.reports if message.startswith("Preparing the stoop solver")]
    solving = [f for f, message in ctx.reports if message.startswith("Solving the stoop")]
    assert len(preparing) >= 3 and preparing == sorted(preparing) and preparing[-1] > preparing[0]
    assert preparing[-1] < 0.3 and solving and min(solving) >= preparing[-1]
    fractions = [f for f, _ in ctx.reports]
    assert fractions == sorted(fractions)  # the bar never goes back
    assert isinstance(output, PredictiveSimulationResult)
    result = output.model_dump(mode="json")  # what run_job stores
    assert result["series"]["time_s"][-1] == result["movement_end_s"] < result["simulated_until_s"]
    assert len(result["frames"]["time"]) == len(result["series"]["time_s"])
    assert len(result["stick_figure"]["points_m"]["hip"]) == len(result["series"]["time_s"])
    # the stoop's peak hip load is above the in vivo range (docs/validation.md): stated, with its source
    assert result["hip_load_check"]["above_measured"] is True
    assert "Bergmann et al. 2016" in result["hip_load_limitation"]
    # migration 0011 gives a result stored before these fields existed what the runner writes now
    exact = ("movement_end_s", "hip_muscle_count", "hip_load_check", "hip_load_limitation", "motion_comparison")
    angles = ("start_hip_flexion_deg", "start_pelvic_tilt_deg")
    filled = refilled("predictive_simulation", result, exact + angles)
    assert {k: filled[k] for k in exact} == {k: result[k] for k in exact}
    assert {k: filled[k] for k in angles} == pytest.approx({k: result[k] for k in angles}, abs=1e-9)
