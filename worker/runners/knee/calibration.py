"""A knee job's ligament calibration to the patient's measured knee forces (thesis §5.5 eq. 5.10):
one slack-length factor per ligament bundle within ±10 %, fitted with L-BFGS-B to the measured
medial/lateral compartment forces (``engine.knee.calibration``) on the job's loads at its
placement; the job then evaluates with the calibrated set.

Eq. 5.10 compares forces frame by frame, so the measured record and the simulated movement must be
the same motion. The loads are a co-simulated sit-to-stand (the only movement the knee engine
simulates); the measured record is matched onto its frames by the fraction of the movement
completed (``MeasuredKneeForces.on_phase``). A record of another movement (the thesis patient JW's
are gait cycles) is still fitted, and the result says in plain words that it was not the simulated
movement (``same_motion: false``).
"""

from __future__ import annotations

import math
import uuid
from dataclasses import replace

from backend.jobs.kinds.knee_evaluation import CalibratedBundle, KneeCalibrationSummary
from worker.runners.context import JobContext, JobFailed
from worker.runners.knee.jobs import PreparedCase

SIMULATED_ACTIVITY = "sit-to-stand"
GRAVITY_M_S2 = 9.80665

#: Table 5.1's bundles (and DM's iliotibial band) in plain words
BUNDLE_NAMES = {
    "aPCL": "posterior cruciate ligament, anterolateral bundle",
    "pPCL": "posterior cruciate ligament, posteromedial bundle",
    "aLCL": "lateral collateral ligament, anterior fibres",
    "pLCL": "lateral collateral ligament, posterior fibres",
    "aMCL": "superficial medial collateral ligament, anterior fibres",
    "iMCL": "superficial medial collateral ligament, posterior fibres",
    "pMCL": "posteromedial capsule (posterior oblique fibres)",
    "CAPm": "deep medial collateral ligament (medial capsule)",
    "CAPl": "popliteofibular ligament (lateral capsule)",
    "CAPa": "posterior capsule, arcuate region (lateral)",
    "CAPo": "posterior capsule, oblique popliteal region",
    "pMPFL": "medial patellofemoral ligament, proximal third",
    "mMPFL": "medial patellofemoral ligament, middle third",
    "dMPFL": "medial patellofemoral ligament, distal third",
    "pLPFL": "lateral patellofemoral ligament, proximal third",
    "mLPFL": "lateral patellofemoral ligament, middle third",
    "dLPFL": "lateral patellofemoral ligament, distal third",
    "lPL": "patellar tendon, lateral third",
    "iPL": "patellar tendon, middle third",
    "mPL": "patellar tendon, medial third",
    "ITB": "iliotibial band",
}


def status_words(converged: bool, all_solves_converged: bool, message: str,
                 failed_check: str = "not every knee solve converged") -> str:
    """The optimiser's outcome in plain words (its own message stays in ``optimiser_message``).
    ``failed_check``: what can fail at an optimum L-BFGS-B met its convergence test at, in words."""
    if converged:
        words = "converged"
    elif message.startswith("CONVERGENCE"):  # its test met, yet not converged: a check of the optimum failed
        return f"the optimiser met its convergence test, but at that optimum {failed_check}"
    elif "ITERATIONS" in message:
        words = "stopped at its iteration limit"
    elif "EVALUATIONS" in message:
        words = "stopped at its limit of knee solves"
    elif "ABNORMAL" in message:
        words = "stopped: no lower cost found along the search direction"
    else:
        words = "stopped before converging"
    return words + ("" if all_solves_converged else "; some knee solves did not converge")


def progress_message(iteration: int) -> str:
    return f"Calibrating ligaments to the measured knee forces: iteration {iteration + 1}"


def calibrate_prepared(prepared: PreparedCase, upload_id: uuid.UUID | str, max_iterations: int, ctx: JobContext,
                       span: tuple[float, float], placement=None) -> tuple[PreparedCase, KneeCalibrationSummary]:
    """(the case with the calibrated ligaments, the result's ``calibration`` block)."""
    from backend.db.models import Upload
    from backend.db.session import session_scope
    from engine.knee.calibration import SLACK_BOUND, calibrate
    from engine.knee.ligaments import load_ligaments
    from engine.knee.measured import MeasuredForcesError, read_measured_forces

    with session_scope() as session:
        upload = session.get(Upload, uuid.UUID(str(upload_id)))
        if upload is None:
            raise JobFailed("the measured knee forces for the calibration are no longer stored")
        filename, content, activity = upload.filename, upload.content, upload.activity or "other"
    try:
        measured = read_measured_forces(content.decode("utf-8"), filename)
    except (MeasuredForcesError, UnicodeDecodeError) as exc:
        raise JobFailed(f"the measured knee forces cannot be read: {exc}") from None
    loads = prepared.case.loads
    medial, lateral = measured.on_phase(loads.time_s)
    # always from the nominal set (reused loads of a calibrated job come with its calibrated set)
    prepared = replace(prepared, case=replace(prepared.case, ligaments=load_ligaments(prepared.ligaments,
                                                                                       dm=prepared.case.dm)))
    low, high = span
    # one gradient is a solve per bundle plus one; the line search may need more than one per iteration
    bundles = len(dict.fromkeys(prepared.case.ligaments.bundle))

    def on_solve(iteration: int) -> None:
        fraction = low + (high - low) * min(iteration / max_iterations, 0.98)
        ctx.progress(fraction, progress_message(min(iteration, max_iterations - 1)))

    ctx.progress(low, progress_message(0), force=True)
    result = calibrate(prepared.case, medial, lateral, placement=placement, max_iterations=max_iterations,
                       max_function_evaluations=2 * max_iterations + 1, on_solve=on_solve)
    weight_N = loads.body_mass_kg * GRAVITY_M_S2
    same = activity == SIMULATED_ACTIVITY
    note = (f"Ligaments calibrated to the measured knee forces of {filename} ({activity.replace('-', ' ')}, "
            f"{measured.n_samples} samples over {measured.duration_s:.2f} s), matched to the simulated "
            f"sit-to-stand by the fraction of the movement completed.")
    if not same:
        note += (f" The measured movement ({activity.replace('-', ' ')}) is not the simulated one (sit-to-stand): "
                 "the fit compares forces of two different movements, so the calibrated ligaments are not "
                 "validated for this patient's sit-to-stand.")
    block = KneeCalibrationSummary(
        upload_id=upload_id, filename=filename, measured_activity=activity,
        simulated_activity=SIMULATED_ACTIVITY, same_motion=same, note=note,
        measured_samples=measured.n_samples, measured_duration_s=measured.duration_s,
        simulated_duration_s=float(loads.time_s[-1] - loads.time_s[0]),
        bundles=[CalibratedBundle(bundle=b, name=BUNDLE_NAMES.get(b, b), slack_length_factor=float(f),
                                  at_limit=bool(abs(f - 1) >= SLACK_BOUND - 1e-9))
                 for b, f in zip(result.bundles, result.factors)],
        cost_before=result.cost_before, cost_after=result.cost_after,
        rms_before_N=result.rms_before_N, rms_after_N=result.rms_after_N,
        rms_before_bw=result.rms_before_N / weight_N, rms_after_bw=result.rms_after_N / weight_N,
        converged=result.converged, all_solves_converged=result.all_solves_converged,
        status=status_words(result.converged, result.all_solves_converged, result.message),
        optimiser_message=result.message, iterations=result.iterations, max_iterations=max_iterations,
        evaluations=result.evaluations, solve_time_s=result.solve_time_s,
    )
    if not all(math.isfinite(v) for v in (block.cost_before, block.cost_after, block.rms_before_N, block.rms_after_N)):
        raise JobFailed("the ligament calibration found no converged 12-DoF frame to compare with the measured forces")
    ctx.progress(high, f"ligaments calibrated: RMS error {result.rms_before_N:.0f} N → {result.rms_after_N:.0f} N "
                       f"({bundles} bundles)", force=True)
    return replace(prepared, case=replace(prepared.case, ligaments=result.ligaments), calibration=block), block


def loads_calibration(session, job_id) -> KneeCalibrationSummary | None:
    """The calibration of the knee_evaluation whose loads job ``job_id`` reuses (its
    ``loads_job_id``), or None."""
    from backend.db.models import Job

    job = session.get(Job, job_id)
    loads_job_id = (job.parameters or {}).get("loads_job_id") if job is not None else None
    loads_job = session.get(Job, uuid.UUID(str(loads_job_id))) if loads_job_id else None
    stored = (loads_job.result or {}).get("calibration") if loads_job is not None else None
    return None if stored is None else KneeCalibrationSummary.model_validate(stored)
