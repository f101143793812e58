"""The ``knee_evaluation`` job: the co-simulated sit-to-stand, then the 12-DoF knee at the
requested placement (warm-started from the co-simulation's last pass) and its indices. Its loads
are stored (``KneeLoadCase``) so that later knee jobs reuse them (``loads_job_id``). With
``calibration_upload_id`` the ligaments are first calibrated to the measured knee forces (thesis
eq. 5.10, ``worker.runners.knee.calibration``) and the evaluation uses the calibrated set."""

from __future__ import annotations

from backend.jobs.kinds.knee_evaluation import KneeEvaluationParameters, KneeEvaluationResult
from worker.runners.context import JobContext


def run(params: KneeEvaluationParameters, ctx: JobContext) -> KneeEvaluationResult:
    from engine.knee.evaluate import evaluate_case
    from worker.runners.knee.jobs import (add_knee_scene, evaluation_json, placement_of, prepare_case, provenance,
                                          store_case)

    placement = placement_of(params.placement)
    calibrating = params.calibration_upload_id is not None
    prepared = prepare_case(params, ctx, (0.02, 0.4 if calibrating else 0.8), placement=placement)
    if calibrating:  # thesis eq. 5.10 on these loads, then the evaluation with the calibrated ligaments
        from worker.runners.knee.calibration import calibrate_prepared

        prepared, _ = calibrate_prepared(prepared, params.calibration_upload_id,
                                         params.calibration_max_iterations, ctx, (0.4, 0.8), placement)
    ctx.progress(0.85, "Solving the knee at the requested placement", force=True)
    evaluation = evaluate_case(prepared.case, placement, initial=prepared.initial_unknowns)
    store_case(ctx, prepared, evaluation.frames.unknowns)
    add_knee_scene(ctx, prepared.case, evaluation, prepared.implant_geometry)
    return KneeEvaluationResult.model_validate(evaluation_json(evaluation, prepared) | dict(provenance(prepared)))
