"""A plan with a predicted sit-to-stand: the prediction runs in the worker (simulations queue), then
the cup optimisation over the predicted motion; and a running prediction can be cancelled."""

from __future__ import annotations

import pytest

from tests.conftest import wait_for
from tests.factories import patient_body, pdf_text, pdf_words
from tests.integration.conftest import job_when

pytestmark = pytest.mark.slow


def test_plan_with_a_predicted_sit_to_stand(live, tenant):
    patient = live.post("/api/v1/patients", json=patient_body(hip_pain=False, chair_height_m=0.45),
                        headers=tenant.surgeon).json()
    created = live.post("/api/v1/plans", json={"patient_id": patient["id"], "tilt_offsets_deg": [0, 10],
                                               "activities": [{"type": "predicted", "activity": "sit-to-stand"}]},
                        headers=tenant.surgeon)
    assert created.status_code == 202, created.text
    plan_id = created.json()["id"]
    prediction = created.json()["jobs"][0]
    assert prediction["kind"] == "predictive_simulation" and prediction["queue"] == "simulations"
    assert prediction["parameters"]["chair_height_m"] == 0.45 and prediction["parameters"]["conditions"] == []
    seen_progress = set()

    def finished():
        plan = live.get(f"/api/v1/plans/{plan_id}", headers=tenant.surgeon).json()
        seen_progress.add(round(plan["progress"], 2))
        return plan if plan["status"] != "running" else None

    plan = wait_for(finished, timeout_s=300, interval_s=0.5, what="predictive plan")
    assert plan["status"] == "succeeded", plan
    assert len(seen_progress) >= 2  # progress was reported while it ran
    assert [j["plan_step"] for j in plan["jobs"]] == ["predict:sit-to-stand", "cup"]
    result = live.get(f"/api/v1/plans/{plan_id}/result", headers=tenant.surgeon).json()
    motion = result["predicted_motions"]["sit-to-stand"]
    assert motion["converged"] is True and 1.0 < motion["duration_s"] < 3.5
    assert len(motion["series"]["time_s"]) == len(motion["series"]["joint_angles_deg"]["hip"])
    assert {r["activity"] for r in result["optima_table"]} == {"sit-to-stand"}
    # the cup searched every node: the frames and the lift-off's second node (the job's join_frames)
    assert "frames" not in motion and "join_frames" not in motion
    assert result["cup"]["frames"] == {"sit-to-stand": len(motion["series"]["time_s"]) + 1}
    # the series end with the movement, so every limiting instant of the cup lies inside it
    assert motion["series"]["time_s"][-1] == motion["movement_end_s"] == motion["series_until_s"]
    assert motion["duration_s"] < motion["movement_end_s"] < motion["simulated_until_s"] == pytest.approx(6.0)
    instants = [row["limiting_frames"][index]["time_s"] for row in result["optima_table"] if row["feasible"]
                for index in ("aid", "aed") if row["limiting_frames"].get(index)]
    assert instants and max(instants) <= motion["movement_end_s"] + 1e-9
    assert (motion["hip_load_limitation"] is None) == (not motion["hip_load_check"]["above_measured"])
    # how such a predicted rise compares with measured rises, with the figures (plausibility.MOTION_COMPARISONS)
    assert motion["motion_comparison"].startswith("Predicted against measured motion: for a healthy adult")
    # the patient's own tilts (factory: standing 3, sitting -12 deg) set the pelvis at rest
    assert motion["pelvic_tilts"] == {"standing_pelvic_tilt_deg": 3.0, "sitting_pelvic_tilt_deg": -12.0}
    assert abs(motion["start_pelvic_tilt_deg"] + 12.0) < 1e-4 and abs(motion["end_pelvic_tilt_deg"] - 3.0) < 1e-4
    assert result["cup"]["spinopelvic"]["mobility_deg"] == 15.0
    assert result["cup"]["spinopelvic"]["mobility_class"] == "normal"
    assert result["cup"]["mobility_effect"] is None  # a normally mobile pelvis is the comparison itself
    assert result["cup"]["tilt_sweep"]["reference_pelvic_tilt_deg"] == 3.0
    assert result["cup"]["tilt_sweep"]["standing_tilts_deg"] == [3.0, 13.0]
    job = plan["jobs"][0]
    mot = live.get(f"/api/v1/jobs/{job['id']}/artifacts/motion.mot", headers=tenant.surgeon)
    assert mot.status_code == 200 and b"inDegrees=yes" in mot.content
    png = live.get(f"/api/v1/jobs/{job['id']}/artifacts/motion.png", headers=tenant.surgeon)
    assert png.status_code == 200 and png.content.startswith(b"\x89PNG")
    # the report shows the motion behind the limiting instants, and its plain-words load check
    report = live.get(f"/api/v1/plans/{plan_id}/report.pdf", headers=tenant.surgeon)
    assert report.status_code == 200
    text = pdf_text(report.content)
    assert "Motion of each predicted activity" in text
    assert "Spinopelvic mobility" in text
    words = pdf_words(report.content)
    assert "Predicted against measured motion" in words and "IPOPT" not in words


def test_a_stiff_pelvis_says_how_it_moved_the_recommended_cup(live, tenant):
    """Standing 3°, sitting −2° (5°: stiff): the cup job predicts the sit-to-stand again with 20°
    between standing and sitting and says how far the stiff pelvis moved the recommendation, on the
    API (full and summary), and in the report; the reference cup is one the search found."""
    patient = live.post("/api/v1/patients", json=patient_body(hip_pain=False, chair_height_m=None,
                                                              standing_pelvic_tilt_deg=3, sitting_pelvic_tilt_deg=-2),
                        headers=tenant.surgeon).json()
    created = live.post("/api/v1/plans", json={"patient_id": patient["id"], "tilt_offsets_deg": [],
                                               "activities": [{"type": "predicted", "activity": "sit-to-stand"}]},
                        headers=tenant.surgeon)
    assert created.status_code == 202, created.text
    plan_id = created.json()["id"]
    plan = wait_for(lambda: (p := live.get(f"/api/v1/plans/{plan_id}", headers=tenant.surgeon).json())["status"]
                    != "running" and p, timeout_s=400, interval_s=0.5, what="the stiff patient's plan")
    assert plan["status"] == "succeeded", plan
    result = live.get(f"/api/v1/plans/{plan_id}/result", headers=tenant.surgeon).json()
    effect = result["cup"]["mobility_effect"]
    assert effect["mobility_class"] == "stiff" and effect["mobility_deg"] == 5.0
    assert effect["reference_mobility_deg"] == 20.0
    recommended, reference = result["recommendation"]["optimum"], effect["reference_optimum"]
    assert reference is not None
    assert effect["change_anteversion_deg"] == pytest.approx(recommended["anteversion_deg"] - reference["anteversion_deg"])
    assert effect["change_inclination_deg"] == pytest.approx(recommended["inclination_deg"] - reference["inclination_deg"])
    grid = result["cup"]["combined"]
    assert reference["anteversion_deg"] in grid["anteversion_deg"] and reference["inclination_deg"] in grid["inclination_deg"]
    assert effect["words"].startswith("This patient's stiff pelvis (5° between standing and sitting")
    summary = live.get(f"/api/v1/plans/{plan_id}/result", params={"view": "summary"}, headers=tenant.surgeon).json()
    assert summary["mobility_effect"] == effect
    report = live.get(f"/api/v1/plans/{plan_id}/report.pdf", headers=tenant.surgeon)
    assert "This patient's stiff pelvis (5° between standing and sitting" in pdf_words(report.content)
    print(f"MOBILITY stiff 5 deg: recommended {recommended['anteversion_deg']:.0f}/{recommended['inclination_deg']:.0f}, "
          f"with 20 deg {reference['anteversion_deg']:.0f}/{reference['inclination_deg']:.0f}: {effect['words']}")


def test_running_prediction_is_cancelled_cooperatively(live, tenant):
    created = live.post("/api/v1/jobs", json={"kind": "predictive_simulation", "parameters": {
        "activity": "stoop", "height_m": 1.8, "mass_kg": 85, "warm_start": False, "mesh_intervals": 40}},
        headers=tenant.surgeon)
    assert created.status_code == 202, created.text
    job_id = created.json()["id"]
    job_when(live, tenant.surgeon, job_id, lambda j: j["status"] == "running" and "iteration" in j["progress_message"],
             timeout_s=120, interval_s=0.1, what="the solver to iterate")
    assert live.post(f"/api/v1/jobs/{job_id}/cancel", headers=tenant.surgeon).status_code == 200
    job = job_when(live, tenant.surgeon, job_id, lambda j: j["duration_s"] is not None, timeout_s=60,
                   what="the worker to stop the solve")
    assert job["status"] == "cancelled"


def test_cancelled_plan_can_be_retried(live, tenant):
    patient = live.post("/api/v1/patients", json=patient_body(), headers=tenant.surgeon).json()
    created = live.post("/api/v1/plans", json={"patient_id": patient["id"], "tilt_offsets_deg": [0],
                                               "activities": [{"type": "predicted", "activity": "stoop",
                                                               "conditions": []}]}, headers=tenant.surgeon)
    plan_id = created.json()["id"]
    cancelled = live.post(f"/api/v1/plans/{plan_id}/cancel", headers=tenant.surgeon)
    assert cancelled.status_code == 200 and cancelled.json()["status"] == "cancelled"
    assert live.post(f"/api/v1/plans/{plan_id}/cancel", headers=tenant.surgeon).status_code == 409
    retried = live.post(f"/api/v1/plans/{plan_id}/retry", headers=tenant.surgeon)
    assert retried.status_code == 202 and retried.json()["status"] == "running", retried.text
    plan = wait_for(lambda: (p := live.get(f"/api/v1/plans/{plan_id}", headers=tenant.surgeon).json())
                    and p["status"] != "running" and p, timeout_s=300, interval_s=0.5, what="retried plan")
    assert plan["status"] == "succeeded", plan
    assert [j["plan_step"] for j in plan["jobs"]] == ["predict:stoop", "cup"]
    assert live.post(f"/api/v1/plans/{plan_id}/retry", headers=tenant.surgeon).status_code == 409
