"""Ligaments calibrated to measured knee forces (thesis eq. 5.10) through the real API and real
workers: the thesis patient JW's instrumented-implant forces (gait cycle og1, the CSV as shipped)
uploaded as the patient's knee measurement, then a knee-only plan with ``calibration_upload_id``
(two calibration iterations, one placement iteration, to stay short). The evaluation calibrates
and reports it (saying that the measured movement, walking, is not the simulated sit-to-stand);
the sensitivity (its sub-tasks included) and the placement use the calibrated ligaments; the PDF
says so."""

from __future__ import annotations

import uuid

import numpy as np
import pytest

from tests.conftest import wait_for
from tests.factories import pdf_text
from tests.integration.test_knee_jobs import jw_like

pytestmark = pytest.mark.slow
GRAVITY = 9.80665


def _subtask_matches_calibrated_engine(stack, sensitivity_id, calibration):
    """A stored sub-task's per-frame I_LD is the engine's with the calibrated ligaments, not the
    nominal ones (same loads, same warm start, same placement)."""
    from sqlalchemy import select

    from backend.db.models import KneeLoadCase, KneeSubtask
    from backend.db.session import session_scope
    from backend.jobs.kinds.knee_evaluation import KneeCalibrationSummary
    from tests.conftest import activate
    from engine.knee.dm_model import load_dm_model
    from engine.knee.evaluate import KneeCase, evaluate_case
    from engine.knee.implant import default_implant
    from engine.knee.ligaments import DEFAULT_LIGAMENT_SET, load_ligaments
    from engine.knee.loads import KneeLoads
    from engine.knee.placement import Placement
    from worker.runners.knee.jobs import calibrated_ligaments

    activate(stack)
    with session_scope() as session:
        load_case = session.scalar(select(KneeLoadCase).where(KneeLoadCase.job_id == uuid.UUID(sensitivity_id)))
        row = session.scalar(select(KneeSubtask).where(KneeSubtask.job_id == uuid.UUID(sensitivity_id),
                                                       KneeSubtask.position == 2))
        loads, initial = KneeLoads.from_dict(load_case.loads), np.asarray(load_case.initial_unknowns["values"])
        placement, stored = Placement(**row.placement), np.asarray(row.result["I_LD"])
    dm = load_dm_model()
    nominal = load_ligaments(DEFAULT_LIGAMENT_SET, dm=dm)  # the plan's set: the calibration starts from it
    calibrated = calibrated_ligaments(nominal, KneeCalibrationSummary.model_validate(calibration))
    for ligaments, same in ((calibrated, True), (nominal, False)):
        mine = evaluate_case(KneeCase(loads, default_implant(), ligaments, dm), placement, initial=initial)
        assert np.allclose(stored, mine.I_LD, atol=1e-9) is same


def test_a_knee_plan_calibrated_to_measured_forces(live, tenant, stack, shared_data):
    patient_id = jw_like(live, tenant)
    path = shared_data("grand-challenge-jw-knee-loads/jw_ngait_og1_contact_loads.csv")
    upload = live.post("/api/v1/uploads", files={"file": (path.name, path.read_bytes(), "text/csv")},
                       data={"purpose": "knee_forces", "activity": "walking", "patient_id": patient_id},
                       headers=tenant.surgeon)
    assert upload.status_code == 201, upload.text
    upload_id = upload.json()["id"]
    body = {"patient_id": patient_id, "knee": {"preset": 4, "max_iterations": 1, "calibration_upload_id": upload_id,
                                               "calibration_max_iterations": 2, "max_recosimulations": 1}}
    created = live.post("/api/v1/plans", json=body, headers=tenant.surgeon)
    assert created.status_code == 202, created.text
    plan_id = created.json()["id"]
    evaluation_id = created.json()["jobs"][0]["id"]
    seen: set[str] = set()

    def done():
        job = live.get(f"/api/v1/jobs/{evaluation_id}", headers=tenant.surgeon).json()
        seen.add(job["progress_message"])
        plan = live.get(f"/api/v1/plans/{plan_id}", headers=tenant.surgeon).json()
        return plan if plan["status"] != "running" else None

    plan = wait_for(done, timeout_s=1200, interval_s=0.5, what="the calibrated knee plan")
    # one iteration of the placement search stops at its limit: the plan is read, to be reviewed
    assert plan["status"] in ("succeeded", "needs_review"), plan["progress_message"]
    if plan["status"] == "needs_review":
        assert "iteration limit" in plan["progress_message"] or "did not converge" in plan["progress_message"]
    assert any(m.startswith("Calibrating ligaments to the measured knee forces: iteration") for m in seen), seen
    jobs = {j["plan_step"]: j for j in plan["jobs"]}
    assert jobs["knee:evaluation"]["parameters"]["calibration_upload_id"] == upload_id
    for step in ("knee:sensitivity", "knee:placement"):  # they reuse the calibrated evaluation, not calibrate
        assert jobs[step]["parameters"].get("calibration_upload_id") is None
    knee = live.get(f"/api/v1/plans/{plan_id}/result", headers=tenant.surgeon).json()["knee"]
    calibration = knee["evaluation"]["calibration"]
    print("CALIBRATION", {k: v for k, v in calibration.items() if k not in ("bundles", "note")},
          {b["bundle"]: round(b["slack_length_factor"], 4) for b in calibration["bundles"]})
    assert calibration["upload_id"] == upload_id and calibration["filename"] == path.name
    assert calibration["measured_activity"] == "walking" and calibration["same_motion"] is False
    assert "not the simulated one" in calibration["note"] and "walking" in calibration["note"]
    assert calibration["measured_samples"] == 101
    bundles = {b["bundle"]: b for b in calibration["bundles"]}
    assert bundles["aMCL"]["name"] == "superficial medial collateral ligament, anterior fibres"
    factors = np.array([b["slack_length_factor"] for b in calibration["bundles"]])
    assert np.all(np.abs(factors - 1) <= 0.1 + 1e-9) and np.any(np.abs(factors - 1) > 1e-3)
    assert calibration["cost_after"] < calibration["cost_before"]
    assert calibration["rms_after_N"] < calibration["rms_before_N"]
    assert calibration["rms_after_bw"] == pytest.approx(calibration["rms_after_N"] / (66.7 * GRAVITY))
    assert calibration["iterations"] <= 2 and calibration["evaluations"] > len(bundles)
    if "ITERATIONS" in calibration["optimiser_message"]:  # the surgeon reads plain words, not L-BFGS-B's
        assert calibration["status"].startswith("stopped at its iteration limit")
    assert knee["sensitivity"]["calibration"] == calibration and knee["placement"]["calibration"] == calibration
    # the placement's re-co-simulations start from the loop re-run with the calibrated ligaments on the
    # evaluation's stored prediction
    assert knee["placement"]["recosimulation"]["base"] == "stored loads and prediction, knee loop re-run"
    # the placement's "before" (reference placement, calibrated set, cold start) is the evaluation's
    before = [f["medial_force_N"] for f in knee["placement"]["frames_before"]]
    assert before == pytest.approx([f["medial_force_N"] for f in knee["evaluation"]["frames"]], abs=5.0)
    _subtask_matches_calibrated_engine(stack, jobs["knee:sensitivity"]["id"], calibration)
    text = pdf_text(live.get(f"/api/v1/plans/{plan_id}/report.pdf", headers=tenant.surgeon).content)
    assert "Ligaments calibrated to measured knee forces" in text and path.name in text
    assert "the measured forces are from walking, not the" in text
