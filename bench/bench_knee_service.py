"""Knee planning in the service: one ``knee_sensitivity`` job (24 perturbations fanned out as
sub-tasks) with 1 and with 2 worker processes, and a TKA plan from submit to result.

A fresh stack per run (SQLite file + kombu's filesystem broker under a temporary folder, migrated,
the demo organisation seeded), real Celery worker processes (concurrency 1 each), the API in this
process (FastAPI's TestClient). The patient is JW-like (1.68 m, 66.7 kg, 88 years). Figures:

- ``knee_service.sensitivity.workers_1`` / ``workers_2``: submit -> succeeded, s (co-simulation and
  baseline in the parent, then the fan-out);
- ``..._fan_out``: the fan-out part alone (the result's ``fan_out.wall_time_s``), s;
- ``knee_service.tka_plan``: ``POST /plans`` with a knee part -> ``GET /plans/{id}/result``, 2 workers, s;
- ``knee.placement.wall.1worker`` / ``2worker``: one ``knee_placement`` (preset 4, at most
  ``PLACEMENT_ITERATIONS`` L-BFGS-B iterations per round) on the stored loads of a knee_evaluation job run
  just before (not timed; one per worker, so no worker process is cold), submit -> succeeded, s;
  its gradients' solves are fanned out; since 2026-12-25 with its re-co-simulations (§5.7, the job's
  default of at most 4, its knee loop re-run once on the evaluation's stored prediction; the figures
  before were on fixed loads);
- ``knee.placement.fan_out.1worker`` / ``2worker``: the fanned-out part alone (the result's
  ``fan_out.wall_time_s``, summed over the gradients), s.

Worker start-up is not timed (the workers are up, heartbeat seen, before the submission).
"""

from __future__ import annotations

import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def _client_and_patient(stack):  # noqa: ANN001, ANN202
    from fastapi.testclient import TestClient

    from backend.db.migrate import upgrade_head
    from backend.db.session import session_scope
    from backend.main import create_app
    from backend.seed import DEMO_SURGEON_EMAIL, DEMO_SURGEON_PASSWORD, seed_demo
    from tests.conftest import activate

    activate(stack)
    upgrade_head()
    with session_scope() as session:
        seed_demo(session)
    client = TestClient(create_app())
    token = client.post("/api/v1/auth/token", data={"username": DEMO_SURGEON_EMAIL,
                                                     "password": DEMO_SURGEON_PASSWORD}).json()["access_token"]
    headers = {"Authorization": f"Bearer {token}"}
    response = client.post("/api/v1/patients", headers=headers, json={
        "external_id": f"BENCH-{time.time_ns()}", "sex": "male", "birth_year": datetime.now(UTC).year - 88,
        "height_m": 1.68, "mass_kg": 66.7, "operated_side": "right", "standing_pelvic_tilt_deg": 3.0,
        "sitting_pelvic_tilt_deg": -12.0, "hip_pain": False})
    if response.status_code != 201:
        raise RuntimeError(f"the benchmark's patient was refused: {response.status_code} {response.text}")
    return client, headers, response.json()["id"]


def _wait(client, headers, url: str, timeout_s: float = 1800) -> dict:  # noqa: ANN001
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        body = client.get(url, headers=headers).json()
        if body["status"] not in ("queued", "running"):
            return body
        time.sleep(0.2)
    raise TimeoutError(url)


def _with_workers(n: int, work):  # noqa: ANN001, ANN202
    from tests.conftest import make_stack, start_worker, stop_worker

    with tempfile.TemporaryDirectory() as tmp:
        stack = make_stack("sqlite", Path(tmp), redis_db=0)
        client, headers, patient_id = _client_and_patient(stack)
        workers = [start_worker(stack, f"bench{i}") for i in range(n)]
        try:
            deadline = time.monotonic() + 180
            while client.get("/api/v1/health").json()["workers"] < n:
                if time.monotonic() > deadline:
                    raise TimeoutError("workers did not come up:\n" + workers[0].log()[-2000:])
                time.sleep(0.2)
            return work(client, headers, patient_id)
        finally:
            for worker in workers:
                stop_worker(worker)


def _sensitivity(client, headers, patient_id):  # noqa: ANN001, ANN202
    started = time.perf_counter()
    job = client.post("/api/v1/jobs", headers=headers, json={"kind": "knee_sensitivity", "parameters": {},
                                                              "patient_id": patient_id}).json()
    job = _wait(client, headers, f"/api/v1/jobs/{job['id']}")
    elapsed = time.perf_counter() - started
    if job["status"] != "succeeded":
        raise RuntimeError(f"knee_sensitivity {job['status']}: {job['error']}")
    fan_out = client.get(f"/api/v1/jobs/{job['id']}/result", headers=headers).json()["result"]["fan_out"]
    print(f"sensitivity: {elapsed:.1f} s, fan-out {fan_out}")
    return elapsed, fan_out["wall_time_s"]


def _plan(client, headers, patient_id):  # noqa: ANN001, ANN202
    started = time.perf_counter()
    plan = client.post("/api/v1/plans", headers=headers, json={
        "patient_id": patient_id, "knee": {"preset": 4, "max_iterations": 5}}).json()
    plan = _wait(client, headers, f"/api/v1/plans/{plan['id']}")
    # a plan whose every step ran has a result to read; "needs review" (here: the placement search
    # stops at its 5 iterations) is such a plan, and its reasons are printed with the time
    if plan["status"] not in ("succeeded", "needs_review"):
        raise RuntimeError(f"TKA plan {plan['status']}: {plan['progress_message']}")
    result = client.get(f"/api/v1/plans/{plan['id']}/result", headers=headers)
    elapsed = time.perf_counter() - started
    print(f"TKA plan: {elapsed:.1f} s, {plan['progress_message']}; steps {[j['plan_step'] for j in plan['jobs']]}")
    return elapsed, result.json()


#: L-BFGS-B iterations of the timed placement (each one gradient of 12 solves or more)
PLACEMENT_ITERATIONS = 3


def _placement(client, headers, patient_id, n_workers: int):
    # one knee_evaluation per worker, side by side: its loads are reused, and every worker process has
    # made a knee solve before the timed job (whichever worker takes the parent, it is not cold)
    evaluations = [client.post("/api/v1/jobs", headers=headers, json={
        "kind": "knee_evaluation", "parameters": {}, "patient_id": patient_id}).json() for _ in range(n_workers)]
    evaluations = [_wait(client, headers, f"/api/v1/jobs/{e['id']}") for e in evaluations]
    for evaluation in evaluations:
        if evaluation["status"] != "succeeded":
            raise RuntimeError(f"knee_evaluation {evaluation['status']}: {evaluation['error']}")
    evaluation = evaluations[0]
    started = time.perf_counter()
    job = client.post("/api/v1/jobs", headers=headers, json={
        "kind": "knee_placement", "patient_id": patient_id,
        "parameters": {"preset": 4, "max_iterations": PLACEMENT_ITERATIONS, "loads_job_id": evaluation["id"]}}).json()
    job = _wait(client, headers, f"/api/v1/jobs/{job['id']}")
    elapsed = time.perf_counter() - started
    if job["status"] != "succeeded":
        raise RuntimeError(f"knee_placement {job['status']}: {job['error']}")
    result = client.get(f"/api/v1/jobs/{job['id']}/result", headers=headers).json()["result"]
    print(f"placement on {job['worker_host']} (evaluations on {sorted(e['worker_host'] for e in evaluations)}): "
          f"{elapsed:.1f} s, {result['iterations']} iterations, {result['evaluations']} solves, "
          f"cost {result['cost_before']:.4g} -> {result['cost_after']:.4g} re-co-simulated "
          f"({result['fixed_load_cost_after']:.4g} on fixed loads, "
          f"{len(result['recosimulation']['co_simulation_statuses'])} re-co-simulations), fan-out {result['fan_out']}")
    return elapsed, result["fan_out"]["wall_time_s"]


def run_placement() -> list[tuple[str, float, str]]:
    figures = []
    for n in (1, 2):
        wall, fan = _with_workers(n, lambda client, headers, patient_id, n=n: _placement(client, headers, patient_id, n))
        figures += [(f"knee.placement.wall.{n}worker", wall, "s"), (f"knee.placement.fan_out.{n}worker", fan, "s")]
    return figures


def run() -> list[tuple[str, float, str]]:
    one, one_fan = _with_workers(1, _sensitivity)
    two, two_fan = _with_workers(2, _sensitivity)
    figures = [("knee_service.sensitivity.workers_1", one, "s"), ("knee_service.sensitivity.workers_2", two, "s"),
               ("knee_service.sensitivity.workers_1_fan_out", one_fan, "s"),
               ("knee_service.sensitivity.workers_2_fan_out", two_fan, "s")]
    try:
        plan_s, _ = _with_workers(2, _plan)
        figures.append(("knee_service.tka_plan", plan_s, "s"))
    except Exception as exc:  # noqa: BLE001 - a plan failure must not hide the fan-out figures
        print(f"TKA plan not measured: {exc}")
    return figures + run_placement()


if __name__ == "__main__":  # ``placement``: the placement figures only
    for name, value, unit in (run_placement() if sys.argv[1:] == ["placement"] else run()):
        print(f"BENCH {name} {value:.4g} {unit}")
