"""Job submission: validation per kind (422 naming the field), isolation, cancel rules.

These tests publish to the real broker but run no worker; the worker path is in tests/integration.
"""

from __future__ import annotations

import uuid

import pytest

URL = "/api/v1/jobs"


def test_kinds_are_listed_with_their_schema(client, tenant):
    kinds = {k["name"]: k for k in client.get(f"{URL}/kinds", headers=tenant.surgeon).json()}
    assert "diagnostic" in kinds
    assert "matrix_size" in kinds["diagnostic"]["parameters_schema"]["properties"]


def test_unknown_kind_and_bad_parameters_are_422_and_store_nothing(client, tenant):
    before = client.get(URL, headers=tenant.surgeon).json()["count"]
    unknown = client.post(URL, json={"kind": "teleport", "parameters": {}}, headers=tenant.surgeon)
    assert unknown.status_code == 422 and unknown.json()["detail"][0]["loc"] == ["body", "kind"]
    bad = client.post(URL, json={"kind": "diagnostic", "parameters": {"steps": 0}}, headers=tenant.surgeon)
    assert bad.status_code == 422 and bad.json()["detail"][0]["loc"] == ["body", "parameters", "steps"]
    extra = client.post(URL, json={"kind": "diagnostic", "parameters": {"stepz": 3}}, headers=tenant.surgeon)
    assert extra.status_code == 422 and extra.json()["detail"][0]["loc"] == ["body", "parameters", "stepz"]
    nobody = client.post(URL, json={"kind": "diagnostic", "patient_id": str(uuid.uuid4())}, headers=tenant.surgeon)
    assert nobody.status_code == 404
    assert client.get(URL, headers=tenant.surgeon).json()["count"] == before


@pytest.mark.parametrize(("body", "loc", "type_"), [
    ({"parameters": {}}, ["body", "kind"], "missing"),
    ({"kind": 5}, ["body", "kind"], "string_type"),
    ({"kind": ""}, ["body", "kind"], "enum"),
    ({"kind": "diagnostic", "priority": 1}, ["body", "priority"], "extra_forbidden"),
    ({"kind": "diagnostic", "parameters": []}, ["body", "parameters"], "model_attributes_type"),
    ({"kind": "diagnostic", "patient_id": "nobody"}, ["body", "patient_id"], "uuid_parsing"),
    ({"kind": "cup_optimisation"}, ["body", "parameters", "motions"], "missing"),
    ({"kind": "knee_placement", "parameters": {"preset": 5}}, ["body", "parameters", "preset"], "literal_error"),
    ({"kind": "predictive_simulation", "parameters": {"activity": "fly"}}, ["body", "parameters", "activity"],
     "literal_error"),
])
def test_the_typed_body_names_the_field_as_the_api_does(client, tenant, body, loc, type_):
    """The body is a union told apart by ``kind`` (one model per kind); its errors still name the
    field from the body (``body.parameters.preset``), not the union's member."""
    response = client.post(URL, json=body, headers=tenant.surgeon)
    assert response.status_code == 422, response.text
    assert (response.json()["detail"][0]["loc"], response.json()["detail"][0]["type"]) == (loc, type_)


def test_queued_job_can_be_cancelled_once_and_is_private(client, tenant, make_tenant):
    job = client.post(URL, json={"kind": "diagnostic", "parameters": {}}, headers=tenant.surgeon)
    assert job.status_code == 202, job.text
    job_id = job.json()["id"]
    assert job.json()["status"] == "queued" and job.json()["queue"] == "default"
    other = make_tenant()
    assert client.get(f"{URL}/{job_id}", headers=other.surgeon).status_code == 404
    assert client.post(f"{URL}/{job_id}/cancel", headers=other.surgeon).status_code == 404
    assert client.get(f"{URL}/{job_id}/result", headers=tenant.surgeon).status_code == 409
    cancelled = client.post(f"{URL}/{job_id}/cancel", headers=tenant.surgeon)
    assert cancelled.status_code == 200 and cancelled.json()["status"] == "cancelled"
    assert client.post(f"{URL}/{job_id}/cancel", headers=tenant.surgeon).status_code == 409
    listed = client.get(URL, params={"status": "cancelled"}, headers=tenant.surgeon).json()["data"]
    assert [j["id"] for j in listed] == [job_id]
    retried = client.post(f"{URL}/{job_id}/retry", headers=tenant.surgeon)
    assert retried.status_code == 202 and retried.json()["id"] != job_id
    assert retried.json()["parameters"] == cancelled.json()["parameters"]


def test_a_seat_the_model_cannot_start_from_is_refused_at_submission(client, tenant):
    """Below 0.75 × the reference seat the knee would pass its 120° limit: refused with the field
    named (and for chair_height_m the metres this patient can sit on), nothing stored."""
    from tests.factories import patient_body

    before = client.get(URL, headers=tenant.surgeon).json()["count"]
    scale = client.post(URL, json={"kind": "predictive_simulation", "parameters": {
        "activity": "sit-to-stand", "height_m": 1.75, "mass_kg": 75, "chair_height_scale": 0.7}}, headers=tenant.surgeon)
    assert scale.status_code == 422 and scale.json()["detail"][0]["loc"] == ["body", "parameters", "chair_height_scale"]
    patient = client.post("/api/v1/patients", json=patient_body(height_m=1.95), headers=tenant.surgeon).json()
    low = client.post(URL, json={"kind": "predictive_simulation", "patient_id": patient["id"], "parameters": {
        "activity": "sit-to-stand", "chair_height_m": 0.30}}, headers=tenant.surgeon)
    assert low.status_code == 422, low.text
    detail = low.json()["detail"][0]
    assert detail["loc"] == ["body", "parameters", "chair_height_m"]
    assert "1.95 m" in detail["msg"] and "0.33" in detail["msg"]  # 0.75 × the 0.444 m reference seat
    ok = client.post(URL, json={"kind": "predictive_simulation", "patient_id": patient["id"], "parameters": {
        "activity": "sit-to-stand", "chair_height_m": 0.34}}, headers=tenant.surgeon)
    assert ok.status_code == 202, ok.text
    assert client.get(URL, headers=tenant.surgeon).json()["count"] == before + 1


def test_results_are_typed_per_kind_and_an_old_format_is_a_409_not_a_500(client, tenant):
    """The result endpoint answers the kind's result model; a row stored in another shape says so."""
    import uuid as uuid_

    from backend.db.models import Job, JobStatus
    from backend.db.session import session_scope

    job_id = client.post(URL, json={"kind": "diagnostic", "parameters": {}}, headers=tenant.surgeon).json()["id"]
    good = {"numpy_version": "2", "casadi_version": "3", "linear_solve_residual": 1e-12, "ipopt_status": "Solve_Succeeded",
            "ipopt_iterations": 21, "rosenbrock_minimum": [1.0, 1.0]}
    with session_scope() as session:
        job = session.get(Job, uuid_.UUID(job_id))
        job.status, job.result = JobStatus.succeeded, good
    typed = client.get(f"{URL}/{job_id}/result", headers=tenant.surgeon)
    assert typed.status_code == 200 and typed.json() == {"job_id": job_id, "kind": "diagnostic", "result": good}
    with session_scope() as session:
        session.get(Job, uuid_.UUID(job_id)).result = {"residual": 1e-12}  # an older shape
    old = client.get(f"{URL}/{job_id}/result", headers=tenant.surgeon)
    assert old.status_code == 409 and old.json()["loc"] == ["status"] and "older format" in old.json()["detail"]


def test_the_knee_scene_route_serves_the_stored_scene_and_404s_without_one(client, tenant, make_tenant):
    """``artifacts/knee-scene.json`` is typed in the spec (``KneeScene``) and answers the stored bytes
    unchanged; a job without a scene is a 404 naming the artifacts it has, another organisation's 404."""
    import uuid as uuid_

    from backend.db.models import Job, JobArtifact
    from backend.db.session import session_scope

    job_id = client.post(URL, json={"kind": "diagnostic", "parameters": {}}, headers=tenant.surgeon).json()["id"]
    client.post(f"{URL}/{job_id}/cancel", headers=tenant.surgeon)
    scene_url = f"{URL}/{job_id}/artifacts/knee-scene.json"
    missing = client.get(scene_url, headers=tenant.surgeon)
    assert missing.status_code == 404 and "has none" in missing.json()["detail"], missing.text
    stored = b'{"frame":"tibia_r","frames":[]}'
    with session_scope() as session:
        job = session.get(Job, uuid_.UUID(job_id))
        session.add(JobArtifact(job_id=job.id, name="knee-scene.json", media_type="application/json", content=stored))
    served = client.get(scene_url, headers=tenant.surgeon)
    assert served.status_code == 200 and served.content == stored
    assert served.headers["content-type"].startswith("application/json")
    assert client.get(scene_url, headers=make_tenant().surgeon).status_code == 404


def test_a_job_records_the_patient_profile_it_computes_with(client, tenant):
    """The profile is recorded on the job's row at submission; the runner reads it from there
    (``JobContext.patient``), so editing the patient afterwards changes neither a queued job nor what
    it computes with."""
    from backend.db.models import Job
    from backend.db.session import session_scope
    from tests.factories import patient_body
    from worker.runners.context import JobContext

    patient = client.post("/api/v1/patients", json=patient_body(sitting_pelvic_tilt_deg=-12.0),
                          headers=tenant.surgeon).json()
    job = client.post(URL, json={"kind": "diagnostic", "parameters": {}, "patient_id": patient["id"]},
                      headers=tenant.surgeon).json()
    edited = client.patch(f"/api/v1/patients/{patient['id']}", json={"sitting_pelvic_tilt_deg": -30.0, "mass_kg": 90},
                          headers=tenant.surgeon)
    assert edited.status_code == 200, edited.text
    with session_scope() as session:
        row = session.get(Job, uuid.UUID(job["id"]))
        organisation_id = row.organisation_id
    recorded = JobContext(uuid.UUID(job["id"]), organisation_id, uuid.UUID(patient["id"])).patient()
    assert recorded["sitting_pelvic_tilt_deg"] == -12.0 and recorded["mass_kg"] == 70.0
    assert {k: patient[k] for k in recorded} == recorded
    assert client.post(f"{URL}/{job['id']}/cancel", headers=tenant.surgeon).status_code == 200
    no_patient = client.post(URL, json={"kind": "diagnostic", "parameters": {}}, headers=tenant.surgeon).json()
    assert JobContext(uuid.UUID(no_patient["id"]), organisation_id).patient() is None
    assert client.post(f"{URL}/{no_patient['id']}/cancel", headers=tenant.surgeon).status_code == 200
