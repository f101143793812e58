"""A knee_evaluation on a real worker with an uploaded implant: the DM meshes with the tibial insert
raised 1 mm (so its plateau spheres differ from the default's), uploaded through the API; the job
reuses seeded loads (``loads_job_id``: the documented synthetic chair rise, so no co-simulation
runs) and is solved with the uploaded spheres: its result names the uploaded geometry and its
per-frame indices are the engine's with those spheres, not with the default DM implant's."""

from __future__ import annotations

import uuid

import numpy as np
import pytest
import trimesh

from tests.integration.conftest import job_when

pytestmark = pytest.mark.slow
DM = "tka-grand-challenge-dm/Geometry/"
FILES = {"femoral": "Femoral Component contact.stl", "tibial": "Tibial Insert contact.stl",
         "patellar": "Patellar Button contact.stl"}
RAISE_M = 0.001


def _upload(client, tenant, shared_data) -> dict:
    files = {}
    for component, name in FILES.items():
        content = shared_data(DM + name).read_bytes()
        if component == "tibial":  # 1 mm along the mesh's y (superior in DM's placement)
            mesh = trimesh.load(trimesh.util.wrap_as_stream(content), file_type="stl")
            mesh.apply_translation([0.0, RAISE_M, 0.0])
            content, name = mesh.export(file_type="stl"), "raised tibial insert.stl"
        files[f"{component}_stl"] = (name, content, "model/stl")
    created = client.post("/api/v1/implants/knee/from-stl", data={"name": "DM, insert +1 mm", "stl_units": "m"},
                          files=files, headers=tenant.surgeon)
    assert created.status_code == 201, created.text
    return created.json()


def _seed_loads_job(stack, tenant, implant_id: str, loads) -> uuid.UUID:
    """A succeeded knee_evaluation with the synthetic loads stored (no warm start), for ``loads_job_id``."""
    from backend.db.models import Job, JobStatus, KneeImplant, KneeLoadCase
    from backend.db.session import session_scope
    from tests.conftest import activate

    activate(stack)
    co_simulation = {"status": "converged", "converged": True, "iterations": 1, "last_sek_change_mm": None,
                     "solve_time_s": 0.0, "body_mass_kg": 66.7, "age_years": None,
                     "condition": "synthetic chair rise (test loads)", "peak_total_force_bw": 1.0}
    with session_scope() as session:
        job = Job(organisation_id=tenant.organisation_id, kind="knee_evaluation", queue="simulations",
                  status=JobStatus.succeeded, result={"co_simulation": co_simulation},
                  parameters={"height_m": 1.68, "mass_kg": 66.7, "knee_implant_id": implant_id, "ligaments": "dm"})
        session.add(job)
        session.flush()
        session.add(KneeLoadCase(job_id=job.id, organisation_id=tenant.organisation_id, loads=loads.to_dict(),
                                 ligaments="dm", initial_unknowns={"values": []},
                                 implant=session.get(KneeImplant, uuid.UUID(implant_id)).geometry))
        return job.id


def test_a_knee_evaluation_is_solved_with_the_uploaded_spheres(live, tenant, stack, shared_data):
    from sqlalchemy import select

    from backend.db.models import KneeLoadCase
    from backend.db.session import session_scope
    from engine.knee.dm_model import load_dm_model
    from engine.knee.evaluate import KneeCase, evaluate_case
    from engine.knee.implant import Implant, default_implant
    from engine.knee.ligaments import load_ligaments
    from engine.knee.synthetic_loads import synthetic_sit_to_stand

    implant = _upload(live, tenant, shared_data)
    spheres = {s["code"]: s for s in implant["spheres"]}
    default = default_implant()
    for plateau in ("MTP", "LTP"):  # the raised insert's plateaus, 1 mm up (DM's placement: y ~ 0.996 y)
        rise_mm = spheres[plateau]["centre_mm"][1] - default[plateau].centre_m[1] * 1000
        assert rise_mm == pytest.approx(RAISE_M * 1000 * 0.996, abs=0.01)
    loads = synthetic_sit_to_stand(n_frames=5)
    loads_job = _seed_loads_job(stack, tenant, implant["id"], loads)

    mismatch = live.post("/api/v1/jobs", json={"kind": "knee_evaluation", "parameters": {
        "height_m": 1.68, "mass_kg": 66.7, "loads_job_id": str(loads_job)}}, headers=tenant.surgeon)
    assert mismatch.status_code == 422  # loads of the uploaded implant, asked for the default one
    assert mismatch.json()["detail"][0]["loc"] == ["body", "parameters", "knee_implant_id"]

    created = live.post("/api/v1/jobs", json={"kind": "knee_evaluation", "parameters": {
        "height_m": 1.68, "mass_kg": 66.7, "loads_job_id": str(loads_job), "knee_implant_id": implant["id"]}},
        headers=tenant.surgeon)
    assert created.status_code == 202, created.text
    job = job_when(live, tenant.surgeon, created.json()["id"], lambda j: j["status"] not in ("queued", "running"),
                   timeout_s=600, interval_s=0.5, what="knee evaluation")
    assert job["status"] == "succeeded", job
    result = live.get(f"/api/v1/jobs/{job['id']}/result", headers=tenant.surgeon).json()["result"]
    geometry = result["implant_geometry"]
    assert geometry["geometry_source"] == "uploaded" and geometry["knee_implant_id"] == implant["id"]
    assert geometry["files_sha256"] == {c: f["sha256"] for c, f in implant["files"].items()}
    assert "raised tibial insert.stl" in result["implant"]
    _check_scene_shows_the_uploaded_meshes(live, tenant, job["id"])
    with session_scope() as session:
        stored = session.scalar(select(KneeLoadCase.implant).where(KneeLoadCase.job_id == uuid.UUID(job["id"])))
    uploaded = Implant.from_json_dict(stored)
    np.testing.assert_allclose(uploaded["MTP"].centre_m * 1000, spheres["MTP"]["centre_mm"], atol=1e-3)

    dm = load_dm_model()
    ligaments = load_ligaments("dm", dm=dm)
    mine = evaluate_case(KneeCase(loads, uploaded, ligaments, dm))
    np.testing.assert_allclose([f["I_LD"] for f in result["frames"]], mine.I_LD, atol=1e-9)
    with_default = evaluate_case(KneeCase(loads, default, ligaments, dm))
    assert np.max(np.abs(with_default.I_LD - mine.I_LD)) > 1e-4  # the raised insert changes the knee


def _check_scene_shows_the_uploaded_meshes(live, tenant, job_id: str) -> None:
    """The 3D view of a job with uploaded geometry draws the uploaded meshes: the raised insert's
    vertices sit 1 mm (× DM's 0.996 placement) above DM's, the femoral component where DM's is."""
    from engine.knee.scene import load_dm_meshes

    scene = live.get(f"/api/v1/jobs/{job_id}/artifacts/knee-scene.json", headers=tenant.surgeon)
    assert scene.status_code == 200, scene.text
    meshes = scene.json()["meshes"]
    dm = load_dm_meshes()
    rise_mm = np.mean(np.asarray(meshes["tibial"]["vertices_mm"])[:, 1]) - 1000 * np.mean(dm["tibial"].vertices_m[:, 1])
    assert rise_mm == pytest.approx(RAISE_M * 1000 * 0.996, abs=0.25)
    femoral_mm = np.mean(np.asarray(meshes["femoral"]["vertices_mm"]), axis=0)
    np.testing.assert_allclose(femoral_mm, 1000 * np.mean(dm["femoral"].vertices_m, axis=0), atol=0.25)
