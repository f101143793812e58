"""``hip_inverse_dynamics`` through the worker, alone and as a recorded activity of a plan."""

from __future__ import annotations

from backend.jobs.kinds.hip_inverse_dynamics import HipInverseDynamicsResult
from tests.backfill import refilled
from tests.conftest import wait_for
from tests.factories import patient_body, pdf_words
from tests.integration.conftest import job_when
from tests.integration.test_cup_optimisation_job import WALK, upload


def test_inverse_dynamics_job_with_measured_grfs(live, tenant, shared_data):
    ids = {field: upload(live, tenant.surgeon, name, shared_data(f"{WALK}/{name}").read_bytes()) for field, name in (
        ("motion_upload_id", "subject01_walk1_ik.mot"), ("grf_mot_upload_id", "subject01_walk1_grf.mot"),
        ("grf_xml_upload_id", "subject01_walk1_grf.xml"), ("model_upload_id", "subject01_simbody.osim"))}
    wrong = live.post("/api/v1/jobs", json={"kind": "hip_inverse_dynamics", "parameters": {
        **ids, "grf_xml_upload_id": ids["grf_mot_upload_id"]}}, headers=tenant.surgeon)
    assert wrong.status_code == 422 and wrong.json()["detail"][0]["loc"][-1] == "grf_xml_upload_id"
    created = live.post("/api/v1/jobs", json={"kind": "hip_inverse_dynamics", "parameters": {**ids, "side": "right"}},
                        headers=tenant.surgeon)
    assert created.status_code == 202, created.text
    job = job_when(live, tenant.surgeon, created.json()["id"], lambda j: j["status"] in ("succeeded", "failed"),
                   timeout_s=120)
    assert job["status"] == "succeeded", job["error"]
    result = live.get(f"/api/v1/jobs/{job['id']}/result", headers=tenant.surgeon).json()["result"]
    frames = result["frames"]
    assert len(frames["time"]) == len(frames["force_y"]) > 50 and result["grf_source"] != "estimated"
    # the uploaded gait2392 model supplies its inertias, strengths and via-point muscle paths
    assert result["muscle_geometry"] == "model" and result["static_optimisation_strengths"] == "model"
    # what the surgeon reads beside the forces: the reactions were measured (engine.inverse.reactions)
    assert result["reactions"].startswith("Ground reactions: measured with force plates.")
    check = result["hip_load_check"]
    assert check["peak_bw"] == result["summary"]["peak_hip_force_bw"] and check["in_vivo_range_bw"] == [1.72, 3.90]
    assert (result["hip_load_limitation"] is not None) == check["above_measured"]
    # migration 0011 gives a result stored before these fields existed what the runner writes now
    added = ("reactions", "hip_load_check", "hip_load_limitation")
    filled = refilled("hip_inverse_dynamics", result, added)
    assert {k: filled[k] for k in added} == {k: result[k] for k in added}
    HipInverseDynamicsResult.model_validate(filled)
    csv = live.get(f"/api/v1/jobs/{job['id']}/artifacts/frames.csv", headers=tenant.surgeon)
    assert csv.text.startswith("time,hip_flexion,hip_adduction,hip_rotation,force_x,force_y,force_z")


def test_plan_with_a_recorded_activity_runs_inverse_dynamics_first(live, tenant, shared_data):
    patient = live.post("/api/v1/patients", json=patient_body(height_m=1.8, mass_kg=72.6), headers=tenant.surgeon).json()
    motion = upload(live, tenant.surgeon, "subject01_walk1_ik.mot", shared_data(f"{WALK}/subject01_walk1_ik.mot").read_bytes())
    created = live.post("/api/v1/plans", json={"patient_id": patient["id"], "tilt_offsets_deg": [0],
                                               "activities": [{"type": "recorded", "name": "walking",
                                                               "motion_upload_id": motion}]}, headers=tenant.surgeon)
    assert created.status_code == 202, created.text
    plan = wait_for(lambda: (p := live.get(f"/api/v1/plans/{created.json()['id']}", headers=tenant.surgeon).json())
                    and p["status"] != "running" and p, timeout_s=120, what="recorded plan")
    assert plan["status"] == "succeeded", plan
    assert [j["plan_step"] for j in plan["jobs"]] == ["inverse:walking", "cup"]
    assert plan["jobs"][0]["parameters"]["side"] is None  # the worker used the patient's operated side
    # the plan says which reactions the recorded walk's forces rest on: none were measured here
    for view in ("full", "summary"):
        result = live.get(f"/api/v1/plans/{plan['id']}/result?view={view}", headers=tenant.surgeon).json()
        walk = result["recorded_motions"]["walking"]
        assert walk["grf_source"] == "estimated" and walk["job_id"] == plan["jobs"][0]["id"]
        assert walk["reactions"].startswith("Ground reactions: estimated from the motion (no force plates")
        assert walk["peak_hip_force_bw"] == walk["hip_load_check"]["peak_bw"] > 1.0
    report = live.get(f"/api/v1/plans/{plan['id']}/report.pdf", headers=tenant.surgeon)
    assert report.status_code == 200
    words = pdf_words(report.content)
    assert "Ground reactions: estimated from the motion" in words and "likely overestimates" in words
