"""The ``predictive_simulation`` job: a predicted sit-to-stand or stoop for the patient.

A solve that did not converge fails the job with IPOPT's status; its motion is never stored.

Thesis: *Predictive Dynamic Simulation of Human Movement Following Hip and Knee Replacement*, PhD thesis.
"""

from __future__ import annotations

import json
import math
import tempfile
import threading
import time
from pathlib import Path

from backend.jobs.kinds.predictive_simulation import (
    PredictiveSimulationParameters,
    PredictiveSimulationResult,
    StickFigure,
    pelvic_tilts_deg,
)
from worker.runners.context import JobCancelled, JobContext, JobFailed

#: how often the solver's iteration callback may touch the database, s
CANCEL_POLL_S = 0.5
#: while the solver is prepared (a fresh worker builds each problem structure once: ~15-20 s,
#: README "Benchmarks"), the progress bar advances towards this fraction, with this time constant
PREPARING_UP_TO = 0.3
PREPARING_TIME_CONSTANT_S = 8.0
#: how often the progress of the preparation is written, s
PREPARING_TICK_S = 0.5


def stick_figure(solution, frames: int | None = None) -> StickFigure:  # noqa: ANN001
    """Joint positions per frame (sagittal plane, m; x anterior of the ankle, y up) for the UI's
    animation, from the engine's own kinematics, plus the foot and the seat; the first ``frames``
    frames (all by default)."""
    import casadi as ca
    import numpy as np

    from engine.predictive.body import JOINTS, sagittal_body
    from engine.predictive.model import kinematics

    body = sagittal_body(solution.body)
    q = ca.SX.sym("q", len(JOINTS))
    kin = kinematics(body, q)
    names = list(kin.joints_m)
    points = ca.Function("points", [q], [ca.vertcat(*kin.joints_m.values())])  # (2·joints, 1)
    angles = np.radians(np.vstack([solution.joint_angles_deg[j][:frames] for j in JOINTS]))
    xy = np.asarray(points.map(angles.shape[1])(angles)).reshape(len(names), 2, -1)
    return StickFigure(joints=names, points_m={n: np.round(xy[i].T, 4).tolist() for i, n in enumerate(names)},
                       heel_x_m=body.heel_x_m, toe_x_m=body.toe_x_m, ankle_height_m=body.ankle_height_m)


def reference_seat_height_m(body) -> float:  # noqa: ANN001
    """Seat height of the model's reference seated posture for this body, m."""
    from engine.predictive.body import sagittal_body
    from engine.predictive.problems import seated_start

    return seated_start(sagittal_body(body), 1.0, {}).seat_height_m


def solve_prediction(params: PredictiveSimulationParameters, patient: dict, *, on_progress=None,  # noqa: ANN001
                     should_cancel=None):
    """The engine's solve of ``params`` for ``patient`` (its profile: body, sex and pelvic tilts where
    the parameters give none): the body, the conditions with the chair height and strength, the
    pelvic tilts (thesis §4.3). Returns the engine's ``Solution``."""
    from engine.predictive import PatientBody, SolverSettings, solve_sit_to_stand, solve_stoop
    from engine.predictive.conditions import CONDITIONS, HEALTHY, combine
    from engine.predictive.pelvis import PelvicTilts

    body = PatientBody(height_m=params.height_m or patient["height_m"], mass_kg=params.mass_kg or patient["mass_kg"],
                       sex=patient.get("sex"))
    condition = combine(*(CONDITIONS[n] for n in params.conditions)) if params.conditions else HEALTHY
    chair_scale = params.chair_height_scale
    if params.chair_height_m is not None:
        chair_scale = params.chair_height_m / reference_seat_height_m(body)
    changes = {k: v for k, v in (("chair_height_scale", chair_scale),
                                 ("strength_scale", params.strength_scale)) if v is not None}
    if changes:
        condition = condition.with_(**changes)
    standing_deg, sitting_deg = pelvic_tilts_deg(params, patient)
    tilts = None if standing_deg is None else PelvicTilts(standing_deg, sitting_deg)
    solve = solve_sit_to_stand if params.activity == "sit-to-stand" else solve_stoop
    return solve(body, condition, on_progress=on_progress, should_cancel=should_cancel,
                 warm_start=params.warm_start, mesh_intervals=params.mesh_intervals,
                 hip_adduction_deg=params.hip_adduction_deg, hip_rotation_deg=params.hip_rotation_deg,
                 settings=SolverSettings(expand=True), pelvic_tilts=tilts)


def run(params: PredictiveSimulationParameters, ctx: JobContext) -> PredictiveSimulationResult:
    # a worker process lives for many jobs: the expanded solver is built once per problem structure
    # and reused for every patient (engine.predictive.problems; timings: docs/validation.md)
    from engine.frames import frames_csv_text, frames_lists
    from engine.predictive.plausibility import hip_load_limitation, motion_comparison

    patient = ctx.patient() or {}
    ctx.progress(0.02, f"Preparing the {params.activity} simulation", force=True)

    state = {"cancelled": False, "last_poll": 0.0, "fraction": 0.02}
    iterating = threading.Event()
    reporting = threading.Lock()

    def preparing() -> None:
        # the first solve of a structure on this worker builds the solver first, a single call that
        # reports nothing: this step has its own progress until IPOPT's first iteration
        started = time.monotonic()
        while not iterating.wait(PREPARING_TICK_S):
            elapsed = time.monotonic() - started
            with reporting:  # never after the first iteration's report, so the bar only moves on
                if iterating.is_set():
                    return
                state["fraction"] = 0.02 + (PREPARING_UP_TO - 0.02) * (
                    1 - math.exp(-elapsed / PREPARING_TIME_CONSTANT_S))
                ctx.report(state["fraction"],
                           f"Preparing the {params.activity} solver (first use on this worker): {elapsed:.0f} s")

    def on_progress(iteration: int, objective: float, inf_pr: float) -> None:
        with reporting:
            iterating.set()
            start = max(0.05, state["fraction"])
            fraction = start + (0.95 - start) * (1 - math.exp(-iteration / 60))
            ctx.report(fraction, f"Solving the {params.activity}: iteration {iteration}")

    def should_cancel() -> bool:
        now = time.monotonic()
        if now - state["last_poll"] >= CANCEL_POLL_S:
            state["last_poll"] = now
            state["cancelled"] = ctx.cancelled()
        return state["cancelled"]

    ticker = threading.Thread(target=preparing, name="predict-preparing", daemon=True)
    ticker.start()
    try:
        solution = solve_prediction(params, patient, on_progress=on_progress, should_cancel=should_cancel)
    finally:
        iterating.set()
        ticker.join()
    if state["cancelled"]:
        raise JobCancelled(str(ctx.job_id))
    if not solution.converged:
        raise JobFailed(f"The {params.activity} simulation did not converge (IPOPT: {solution.ipopt_status}, "
                           f"{solution.iterations} iterations); no motion is reported")
    # the series, frames and animation end with the movement: the quiet standing after it (to the
    # problem's 6 s horizon) is the same posture at rest, and would put the cup's limiting instants
    # after the movement; the summary keeps the horizon (``simulated_until_s``)
    data = json.loads(solution.to_json(movement_only=True))
    movement = solution.frames_columns(movement_only=True)
    data["frames"] = frames_lists(movement)
    # the joins' second nodes, which the frames (one per instant) leave out: the cup searches both
    data["join_frames"] = frames_lists(solution.join_frames_columns(movement_only=True))
    data["stick_figure"] = stick_figure(solution, len(data["series"]["time_s"]))
    data["hip_load_limitation"] = hip_load_limitation(solution.activity, data["peak_hip_contact_force_bw"])
    data["motion_comparison"] = motion_comparison(solution.activity)
    result = PredictiveSimulationResult.model_validate(data)
    with tempfile.TemporaryDirectory() as tmp:
        mot = Path(tmp) / "motion.mot"
        solution.to_mot(mot)
        ctx.add_artifact("motion.mot", "text/plain", mot.read_bytes())
    ctx.add_artifact("frames.csv", "text/csv", frames_csv_text(movement).encode())
    from engine.hip.plots import plot_motion

    ctx.add_artifact("motion.png", "image/png", plot_motion(movement, params.activity.replace("_", " ")))
    return result
