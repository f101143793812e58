"""Knee jobs through real workers: a co-simulated evaluation, the sensitivity's 24 perturbations
fanned out over two worker processes (checked against the engine evaluating the same stored
loads), a lost sub-task re-queued, a cancelled sensitivity cancelling its sub-tasks, and a
placement optimisation. The patient is JW-like (1.68 m, 66.7 kg, 88 years)."""

from __future__ import annotations

import os
import signal
import uuid
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest

from tests.backfill import refilled
from tests.conftest import start_worker, stop_worker, wait_for
from tests.factories import patient_body
from tests.integration.conftest import job_when

pytestmark = pytest.mark.slow
URL = "/api/v1/jobs"
#: co-simulation (tens of seconds on a loaded machine) + the knee solves
TIMEOUT_S = 600


def jw_like(client, tenant) -> str:
    body = patient_body(sex="male", birth_year=datetime.now(UTC).year - 88, height_m=1.68, mass_kg=66.7,
                        hip_pain=False, chair_height_m=None)
    return client.post("/api/v1/patients", json=body, headers=tenant.surgeon).json()["id"]


def submit(client, tenant, kind, parameters, patient_id):
    created = client.post(URL, json={"kind": kind, "parameters": parameters, "patient_id": patient_id},
                          headers=tenant.surgeon)
    assert created.status_code == 202, created.text
    return created.json()["id"]


def finished(client, tenant, job_id, seen=None):
    def done(job):
        if seen is not None:
            seen.add(job["progress_message"])
        return job["status"] not in ("queued", "running")

    return job_when(client, tenant.surgeon, job_id, done, timeout_s=TIMEOUT_S, interval_s=0.5, what="knee job")


@pytest.fixture
def second_worker(stack, live):
    """A worker of the ``default`` queue only: it takes sub-tasks, never a parent knee job (those run
    on ``simulations``), so the parent is on the session's worker."""
    process = start_worker(stack, f"itest2-{stack.name}-{uuid.uuid4().hex[:6]}", queues="default")
    try:
        wait_for(lambda: live.get("/api/v1/health").json()["workers"] >= 2, timeout_s=120, what="second worker")
    except AssertionError:
        stop_worker(process)
        raise AssertionError("second worker did not come up:\n" + process.log()[-3000:]) from None
    yield process
    stop_worker(process)


def test_knee_evaluation_job_reports_frames_bands_and_provenance(live, tenant):
    patient_id = jw_like(live, tenant)
    seen: set[str] = set()
    job_id = submit(live, tenant, "knee_evaluation", {"placement": {"tibial": {"superior_mm": 1}}}, patient_id)
    job = finished(live, tenant, job_id, seen)
    assert job["status"] == "succeeded", job
    assert job["worker_host"] and job["code_version"] and job["duration_s"] > 0 and job["attempts"] == 1
    assert any("Predicting the sit-to-stand" in m for m in seen) or any("Fitting the knee" in m for m in seen)  # live progress
    result = live.get(f"{URL}/{job_id}/result", headers=tenant.surgeon).json()["result"]
    assert result["co_simulation"]["status"] == "converged" and result["co_simulation"]["age_years"] == 88
    assert result["placement"]["tibial"]["superior"] == 1.0
    frames = result["frames"]
    assert len(frames) > 20 and result["converged"] is all(f["converged"] for f in frames)
    flexion = np.array([f["knee_flexion_deg"] for f in frames])
    assert flexion.max() > 60 and flexion.min() < 30  # the sit-to-stand crosses the three bands
    weight_N = 66.7 * 9.80665
    total = np.array([f["medial_force_N"] + f["lateral_force_N"] for f in frames])
    assert 1.0 < total.max() / weight_N < 8.0  # loads of a chair rise, body weights
    for band in ("low", "mid", "high"):
        assert all(np.isfinite(result["bands"][band][k]) for k in ("I_LD", "I_LB", "alpha_VV_deg"))
    # migration 0011 gives a result stored before these fields existed what the runner writes now
    added = ("solver_converged", "undefined_frames", "band_frames")
    filled = refilled("knee_evaluation", result, added)
    assert {k: filled[k] for k in added} == {k: result[k] for k in added}
    _scene_matches_the_result(live, tenant, job_id, frames, result["placement"])


def _scene_matches_the_result(client, tenant, job_id, frames, placement):
    """The job's 3D scene (``knee-scene.json``): at most 30 of the result's converged frames, at
    their flexion, each ligament line carrying the tension the result reports, the placement's."""
    response = client.get(f"{URL}/{job_id}/artifacts/knee-scene.json", headers=tenant.surgeon)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"].startswith("application/json")
    scene = response.json()
    for component in ("femoral", "tibial"):  # the result rounds the optimiser's displacement to 1e-6
        assert scene["placement"][component] == pytest.approx(placement[component], abs=1e-6)
    assert set(scene["meshes"]) == {"femoral", "tibial", "patellar"} and len(scene["spheres"]) == 7
    shown = [f["frame"] for f in scene["frames"]]
    assert 10 <= len(shown) <= 30 and shown == sorted(shown)
    assert all(frames[k]["converged"] for k in shown)
    names = scene["ligaments"]["names"]
    for item in scene["frames"]:
        frame = frames[item["frame"]]
        assert item["knee_flexion_deg"] == frame["knee_flexion_deg"]
        np.testing.assert_allclose(item["ligament_tension_N"], [frame["ligament_force_N"][n] for n in names], atol=0.006)


def _sensitivity_matches_the_engine(stack, job_id, result):
    """Re-evaluate two perturbations in this process from the stored loads (same inputs, so the
    same per-frame indices) and check the stored band deltas against them."""
    from sqlalchemy import select

    from backend.db.models import KneeLoadCase, KneeSubtask
    from backend.db.session import session_scope
    from tests.conftest import activate
    from engine.knee import indices
    from engine.knee.dm_model import load_dm_model
    from engine.knee.evaluate import KneeCase, evaluate_case
    from engine.knee.implant import default_implant
    from engine.knee.ligaments import load_ligaments
    from engine.knee.loads import KneeLoads
    from engine.knee.placement import Placement
    from engine.knee.sensitivity import perturbations

    activate(stack)
    with session_scope() as session:
        load_case = session.scalar(select(KneeLoadCase).where(KneeLoadCase.job_id == uuid.UUID(job_id)))
        rows = session.scalars(select(KneeSubtask).where(KneeSubtask.job_id == uuid.UUID(job_id))
                               .order_by(KneeSubtask.position)).all()
        loads, initial = load_case.loads, np.asarray(load_case.initial_unknowns["values"])
        stored = [(r.position, r.status.value, r.placement, r.result, r.worker_host) for r in rows]
    assert [p for p, *_ in stored] == list(range(24)) and {s for _, s, *_ in stored} == {"succeeded"}
    dm = load_dm_model()
    case = KneeCase(KneeLoads.from_dict(loads), default_implant(), load_ligaments("dm", dm=dm), dm)
    baseline = evaluate_case(case, Placement(), initial=initial)
    items = perturbations()
    for position in (2, 9):  # femoral superior +1 mm, tibial anterior -1 mm
        component, dof, step, placement = items[position]
        assert stored[position][2] == placement.to_dict()
        mine = evaluate_case(case, placement, initial=initial)
        # an undefined index is stored as null (issue 22): read back as NaN
        np.testing.assert_array_equal(np.asarray(stored[position][3]["I_LD"], float), mine.I_LD)
        np.testing.assert_array_equal(stored[position][3]["alpha_VV_deg"], mine.alpha_VV_deg)
        both = baseline.frames.converged & mine.frames.converged & baseline.movement  # the movement's frames
        expected = indices.band_means(baseline.frames.knee_flexion_deg,
                                      {"d_I_LD": mine.I_LD - baseline.I_LD}, use=both)
        for band in indices.BANDS:
            effect = next(e for e in result["effects"] if (e["component"], e["dof"], e["step"], e["band"])
                          == (component, dof, step, band))
            if expected[band]["d_I_LD"] is None:
                assert effect["d_I_LD"] is None
            else:  # the baseline here is re-solved from the stored (its own) solution: 12-DoF tolerance
                assert abs(effect["d_I_LD"] - expected[band]["d_I_LD"]) < 2e-3, (position, band)
    return {host for *_, host in stored}


def test_knee_sensitivity_fans_out_over_two_workers(live, tenant, stack, second_worker):
    patient_id = jw_like(live, tenant)
    job_id = submit(live, tenant, "knee_sensitivity", {}, patient_id)
    job = finished(live, tenant, job_id)
    assert job["status"] == "succeeded", job
    result = live.get(f"{URL}/{job_id}/result", headers=tenant.surgeon).json()["result"]
    assert len(result["effects"]) == 72
    fan_out = result["fan_out"]
    assert fan_out["subtasks"] == 24 and fan_out["retried"] == 0
    hosts = _sensitivity_matches_the_engine(stack, job_id, result)
    assert len(hosts) == 2 and set(fan_out["workers"]) == hosts  # both worker processes evaluated some
    assert any(h.startswith("itest2-") for h in hosts)


def test_a_running_sensitivity_cancels_its_subtasks(live, tenant, stack):
    from sqlalchemy import select

    from backend.db.models import KneeSubtask
    from backend.db.session import session_scope
    from tests.conftest import activate

    patient_id = jw_like(live, tenant)
    job_id = submit(live, tenant, "knee_sensitivity", {}, patient_id)
    job_when(live, tenant.surgeon, job_id, lambda j: "Small moves of the components" in j["progress_message"]
             or j["status"] != "running" and j["status"] != "queued", timeout_s=TIMEOUT_S, interval_s=0.2,
             what="the fan-out to start")
    assert live.post(f"{URL}/{job_id}/cancel", headers=tenant.surgeon).status_code == 200
    job = job_when(live, tenant.surgeon, job_id, lambda j: j["duration_s"] is not None, timeout_s=120,
                   what="the parent to stop")
    assert job["status"] == "cancelled"
    activate(stack)

    def statuses():
        with session_scope() as session:
            return [r.status.value for r in session.scalars(
                select(KneeSubtask).where(KneeSubtask.job_id == uuid.UUID(job_id)))]

    final = wait_for(lambda: (s := statuses()) and all(x in ("succeeded", "cancelled", "failed") for x in s) and s,
                     timeout_s=60, what="sub-tasks to stop")
    assert len(final) == 24 and "cancelled" in final


def test_a_lost_subtask_is_queued_again_then_failed_after_its_attempts(live, tenant, stack):
    """A sub-task left ``running`` past its lease goes back to the queue; after MAX_ATTEMPTS it is
    failed instead (the parent then fails the job); one within its lease is left alone."""
    from backend.db.models import Job, JobStatus, KneeLoadCase, KneeSubtask
    from backend.db.session import session_scope
    from engine.knee.implant import default_implant
    from tests.conftest import activate
    from worker.runners.knee.fanout import MAX_ATTEMPTS, _requeue_lost

    activate(stack)
    with session_scope() as session:
        job = Job(organisation_id=tenant.organisation_id, kind="knee_sensitivity", parameters={},
                  status=JobStatus.failed, queue="simulations")  # not a job for the reaper to re-run
        session.add(job)
        session.flush()
        case = KneeLoadCase(job_id=job.id, organisation_id=tenant.organisation_id, loads={}, ligaments="dm",
                            initial_unknowns={"values": []}, implant=default_implant().to_json_dict())
        session.add(case)
        session.flush()
        now = datetime.now(UTC)
        lost, spent, alive = (
            KneeSubtask(job_id=job.id, load_case_id=case.id, position=i, placement={}, status=JobStatus.running,
                        worker_host="ghost@nowhere", started_at=now, attempts=attempts,
                        lease_expires_at=now + timedelta(seconds=lease_s))
            for i, (attempts, lease_s) in enumerate(((1, -1), (MAX_ATTEMPTS, -1), (1, 30))))
        session.add_all([lost, spent, alive])
        session.flush()
        again, n = _requeue_lost(session, job.id)
        assert again == [lost.id] and n == 1
        for row in (lost, spent, alive):
            session.refresh(row)
        assert lost.status == JobStatus.queued and lost.worker_host is None
        assert spent.status == JobStatus.failed and "lost" in spent.error
        assert alive.status == JobStatus.running


def test_a_subtask_whose_worker_dies_is_retried_elsewhere(live, tenant, stack, second_worker):
    """SIGKILL the second worker while it evaluates a sub-task: once the row's lease has expired the
    parent re-queues it and the job still succeeds, with the retry counted."""

    from tests.conftest import activate

    patient_id = jw_like(live, tenant)
    job_id = submit(live, tenant, "knee_sensitivity", {}, patient_id)
    activate(stack)

    kill_the_second_worker_during_a_subtask(job_id, second_worker)
    job = finished(live, tenant, job_id)
    assert job["status"] == "succeeded", job
    result = live.get(f"{URL}/{job_id}/result", headers=tenant.surgeon).json()["result"]
    assert result["fan_out"]["retried"] >= 1 and len(result["effects"]) == 72


def test_knee_placement_job_moves_the_components_within_bounds(live, tenant):
    patient_id = jw_like(live, tenant)
    job_id = submit(live, tenant, "knee_placement", {"preset": 4, "max_iterations": 2, "bounds_mm": 1.5,
                                                     "max_recosimulations": 1}, patient_id)
    job = finished(live, tenant, job_id)
    assert job["status"] == "succeeded", job
    result = live.get(f"{URL}/{job_id}/result", headers=tenant.surgeon).json()["result"]
    assert result["weights"] == {"w_LD": 4.0, "w_LB": 4.0, "w_VV": 1.0}
    assert result["cost_after"] <= result["cost_before"] + 1e-9
    for component in ("femoral", "tibial"):
        for dof, value in result["displacement"][component].items():
            limit = 3.0 if dof in ("abduction", "internal", "flexion") else 1.5
            assert abs(value) <= limit + 1e-6, (component, dof, value)
    assert len(result["frames_before"]) == len(result["frames_after"]) > 20
    assert result["evaluations"] > 13  # at least one gradient (12 solves) + the start
    # §5.7: re-co-simulated from this job's own co-simulation; the cost reported is the re-co-simulated one
    record = result["recosimulation"]
    assert record["base"] == "this job's co-simulation" and 1 <= len(record["co_simulation_statuses"]) <= 2
    assert result["cost_after"] == pytest.approx(record["rounds"][-1]["cost_recosimulated"], rel=1e-12)
    assert result["fixed_load_cost_after"] == record["rounds"][0]["cost_fixed_loads"]
    # two iterations do not converge: the outcome is said in words, not as L-BFGS-B's message
    if record["rounds"][0]["optimiser_message"].startswith("STOP: TOTAL NO. OF ITERATIONS"):
        assert result["optimiser_status"].startswith("stopped at its iteration limit")
        assert not result["converged"]
    assert result["optimiser_status"] and not any(c.isupper() for c in result["optimiser_status"])
    # migration 0011 gives a result stored before these fields existed what the runner writes now
    added = ("indices_defined", "at_bounds")
    filled = refilled("knee_placement", result, added)
    assert {k: filled[k] for k in added} == {k: result[k] for k in added}
    # the 3D scene shows the optimised placement
    _scene_matches_the_result(live, tenant, job_id, result["frames_after"], result["displacement"])


def kill_the_second_worker_during_a_subtask(job_id: str, worker, interval_s: float = 0.05) -> None:
    """SIGKILL the second worker (``itest2-…``) once it runs one of ``job_id``'s knee sub-tasks."""
    from sqlalchemy import select

    from backend.db.models import JobStatus, KneeSubtask
    from backend.db.session import session_scope

    def running_on_second():
        with session_scope() as session:
            return session.scalar(select(KneeSubtask.id).where(
                KneeSubtask.job_id == uuid.UUID(job_id), KneeSubtask.status == JobStatus.running,
                KneeSubtask.worker_host.like("itest2-%")))

    wait_for(running_on_second, timeout_s=TIMEOUT_S, interval_s=interval_s, what="a sub-task on the second worker")
    os.killpg(worker.proc.pid, signal.SIGKILL)
    worker.proc.wait()
