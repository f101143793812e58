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
    # the pick-up's second node, which the frames (one per instant) leave out: its own list, for the cup
    joins = result["join_frames"]
    assert set(joins) == set(result["frames"]) and all(len(v) == 1 for v in joins.values())
    k = result["frames"]["time"].index(joins["time"][0])
    assert joins["hip_flexion"][0] == pytest.approx(result["frames"]["hip_flexion"][k], abs=1e-9)
    assert joins["force_y"][0] != result["frames"]["force_y"][k]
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


def test_the_cup_job_searches_a_prediction_at_every_node():
    """The cup job's own prediction (the mobility comparison) and a prediction job's stored frames give
    the cup search the same motion: every node, the lift-off's second value included. At the Lewinnek
    centre (RA 15, RI 40), default implant, healthy 1.75 m / 75 kg: minimum AED 44.09 deg at lift-off,
    where the frames alone give 47.32 deg later (measured 2026-12-25, docs/validation.md)."""
    import numpy as np

    from backend.jobs.motions import motion_from_frames
    from engine.frames import frames_lists, merge_frames
    from engine.hip.implant import Implant
    from engine.hip.indices import indices
    from worker.runners.cup_optimisation import predicted_motion
    from worker.runners.predictive_simulation import solve_prediction

    params = PredictiveSimulationParameters(activity="sit-to-stand", height_m=1.75, mass_kg=75.0)
    solution = solve_prediction(params, {})
    assert solution.converged
    searched = predicted_motion("sit-to-stand", solution, None)
    stored = PredictiveSimulationResult.model_construct(
        frames=frames_lists(solution.frames_columns(movement_only=True)),
        join_frames=frames_lists(solution.join_frames_columns(movement_only=True)))
    from_job = motion_from_frames("sit-to-stand", frames_lists(merge_frames(stored.frames, stored.join_frames)), None)
    np.testing.assert_array_equal(searched.time_s, from_job.time_s)
    np.testing.assert_array_equal(searched.force_on_head_femur_N, from_job.force_on_head_femur_N)
    assert searched.time_s.size == solution.frames_columns(movement_only=True)["time"].size + 1
    frame = indices(searched, Implant(), 15.0, 40.0)
    aed = np.where(np.isfinite(frame.aed_deg), frame.aed_deg, np.inf)
    assert float(aed.min()) == pytest.approx(44.09, abs=0.01)
    assert float(frame.time_s[int(np.argmin(aed))]) == solution.lift_off_s
