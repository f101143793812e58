"""The knee placement optimiser through real workers with its gradients fanned out: each
gradient's 12 forward-difference solves are sub-task rows evaluated by whichever worker claims
them, in every round of re-co-simulation (§5.7); the first round's optimum equals the engine's
serial optimisation of the same stored loads, the reported cost is the re-co-simulated one,
progress names the round and the iteration and never goes back, and a cancelled placement job
cancels its sub-tasks. The loads are a knee_evaluation job's (``loads_job_id``), so the full
co-simulation runs once per test (the placement job re-runs its loop once, on the stored prediction)."""

from __future__ import annotations

import json
import uuid

import numpy as np
import pytest

from engine.knee.evaluate import movement_mask
from engine.knee.loads import KneeLoads

from tests.conftest import activate, wait_for
from tests.integration.conftest import job_when
from tests.integration.test_knee_jobs import (  # noqa: F401 - second_worker is a fixture
    TIMEOUT_S,
    URL,
    finished,
    jw_like,
    kill_the_second_worker_during_a_subtask,
    second_worker,
    submit,
)

pytestmark = pytest.mark.slow


def stored_loads(live, tenant) -> tuple[str, str]:
    """A JW-like patient and a succeeded knee_evaluation job of theirs: (patient id, the job's id,
    whose loads are reused)."""
    patient_id = jw_like(live, tenant)
    evaluation_id = submit(live, tenant, "knee_evaluation", {}, patient_id)
    job = finished(live, tenant, evaluation_id)
    assert job["status"] == "succeeded", job
    return patient_id, evaluation_id


def subtasks(job_id: str) -> list[tuple[int, str, str | None, dict | None]]:
    from sqlalchemy import select

    from backend.db.models import KneeSubtask
    from backend.db.session import session_scope

    with session_scope() as session:
        return [(r.position, r.status.value, r.worker_host, r.result) for r in session.scalars(
            select(KneeSubtask).where(KneeSubtask.job_id == uuid.UUID(job_id)).order_by(KneeSubtask.position))]


def load_cases(job_id: str) -> list[str]:
    """The loads of a job's stored load cases (one per fanned-out batch), oldest first, as JSON text."""
    import json

    from sqlalchemy import select

    from backend.db.models import KneeLoadCase
    from backend.db.session import session_scope

    with session_scope() as session:
        return [json.dumps(r.loads, sort_keys=True) for r in session.scalars(
            select(KneeLoadCase).where(KneeLoadCase.job_id == uuid.UUID(job_id)).order_by(KneeLoadCase.created_at))]


def test_a_placement_fans_out_its_gradients_and_equals_the_serial_optimum(live, tenant, stack, second_worker):  # noqa: F811
    from engine.knee.optimise import PRESETS, optimise
    from worker.runners.knee.jobs import job_implant, stored_case

    patient_id, loads_job_id = stored_loads(live, tenant)
    parameters = {"preset": 4, "max_iterations": 2, "bounds_mm": 1.5, "loads_job_id": loads_job_id,
                  "max_recosimulations": 1}
    job_id = submit(live, tenant, "knee_placement", parameters, patient_id)
    seen: set[str] = set()
    fractions: list[float] = []
    job = job_when(live, tenant.surgeon, job_id, lambda j: seen.add(j["progress_message"]) or fractions.append(
        j["progress"]) or j["status"] not in ("queued", "running"), timeout_s=TIMEOUT_S, interval_s=0.5,
        what="knee job")
    assert job["status"] == "succeeded", job
    assert fractions == sorted(fractions), fractions  # progress never went back
    result = live.get(f"{URL}/{job_id}/result", headers=tenant.surgeon).json()["result"]
    print("PLACEMENT", {"duration_s": job["duration_s"], "cost_before": result["cost_before"],
                        "fixed_load_cost_after": result["fixed_load_cost_after"],
                        "cost_after": result["cost_after"], "status": result["optimiser_status"],
                        "recosimulation": {k: v for k, v in result["recosimulation"].items() if k != "rounds"},
                        "rounds": [(r["cost_fixed_loads"], r["cost_recosimulated"]) for r in result["recosimulation"]["rounds"]]})

    fan_out = result["fan_out"]
    activate(stack)
    rows = subtasks(job_id)
    assert fan_out["batches"] >= 2 and fan_out["subtasks"] == 12 * fan_out["batches"] == len(rows)
    assert [p for p, *_ in rows] == list(range(len(rows))) and {s for _, s, *_ in rows} == {"succeeded"}
    hosts = {h for _, _, h, _ in rows}
    assert set(fan_out["workers"]) == hosts and any(h.startswith("itest2-") for h in hosts)  # the other worker
    assert len(hosts) == 2 and fan_out["retried"] == 0  # ...and the parent's own process took part
    # the rounds (§5.7): the first on the stored loads, one re-co-simulation at its optimum, a second
    # round on those loads, and (the placement not settled) one at the final placement to price it
    record = result["recosimulation"]
    # the loop re-run on the evaluation's stored prediction (it is what predicting again gives, to the
    # bit: tests/integration/test_knee_prediction_store.py)
    assert record["max_recosimulations"] == 1 and record["base"] == "stored loads and prediction, knee loop re-run"
    assert len(record["co_simulation_statuses"]) in (1, 2) and len(record["rounds"]) == 2
    assert result["cost_after"] == pytest.approx(record["rounds"][-1]["cost_recosimulated"], rel=1e-12)
    assert result["fixed_load_cost_after"] == record["rounds"][0]["cost_fixed_loads"] != result["cost_after"]
    assert record["wall_time_s"] > 0 and result["converged"] is (result["optimiser_status"] == "converged")
    if not record["settled"]:
        assert "still moving after 1 re-simulation of" in result["optimiser_status"] and not result["converged"]
    # both rounds fanned their gradients out, each on its own loads: the stored ones, then the re-co-simulated
    batch_loads = load_cases(job_id)
    assert len(batch_loads) == fan_out["batches"] and len(set(batch_loads)) == 2
    # the first on the stored loads' movement frames (what eq. 5.16 reads), as the engine's serial optimiser
    stored_loads_ = KneeLoads.from_dict(json.loads(load_cases(loads_job_id)[0]))
    movement = stored_loads_.frames(np.flatnonzero(movement_mask(stored_loads_)))
    assert batch_loads[0] == json.dumps(movement.to_dict(), sort_keys=True)
    assert movement.n_frames < stored_loads_.n_frames

    # per-iteration progress is checked in tests/engine/knee/test_knee_optimise_batch.py; a poll here
    # sees only some of the messages (the next gradient's replace them within milliseconds)
    assert any(m.startswith("placement optimisation") and "iteration " in m for m in seen), seen
    assert any("nearby placements solved" in m for m in seen), seen
    assert any(m.startswith("Re-simulating the sit-to-stand at the") for m in seen), seen

    # the first round, serial, in this process, on the same stored loads and warm start
    prepared = stored_case(uuid.UUID(loads_job_id), "dm", job_implant(None, None))
    # the fan-out solves the movement's frames, as the serial default does
    serial = optimise(prepared.case, PRESETS[4], bounds_mm=1.5, max_iterations=2, initial=prepared.initial_unknowns)
    for component, dofs in serial.placement.to_dict().items():
        assert record["rounds"][0]["displacement"][component] == pytest.approx(dofs, abs=1e-6), component
    assert result["fixed_load_cost_after"] == pytest.approx(serial.cost_after, rel=1e-9)
    assert result["cost_before"] == pytest.approx(serial.cost_before, rel=1e-12)
    assert result["evaluations"] > serial.evaluations and result["iterations"] >= serial.iterations


def cancelled_when(live, tenant, parameters: dict, seen, what: str) -> str:
    """A placement on stored loads cancelled once ``seen(progress message)``: its id, once it stopped."""
    patient_id, loads_job_id = stored_loads(live, tenant)
    job_id = submit(live, tenant, "knee_placement", parameters | {"preset": 4, "loads_job_id": loads_job_id},
                    patient_id)
    job_when(live, tenant.surgeon, job_id, lambda j: seen(j["progress_message"])
             or j["status"] not in ("queued", "running"), timeout_s=TIMEOUT_S, interval_s=0.1, what=what)
    assert live.post(f"{URL}/{job_id}/cancel", headers=tenant.surgeon).status_code == 200
    job = job_when(live, tenant.surgeon, job_id, lambda j: j["duration_s"] is not None, timeout_s=120,
                   what="the parent to stop")
    assert job["status"] == "cancelled"
    return job_id


def test_a_cancelled_placement_cancels_its_subtasks(live, tenant, stack):
    job_id = cancelled_when(live, tenant, {"max_iterations": 10}, lambda m: "nearby placements solved" in m,
                            "a gradient's fan-out to start")
    activate(stack)
    final = wait_for(lambda: (s := [r[1] for r in subtasks(job_id)]) and all(
        x in ("succeeded", "cancelled", "failed") for x in s) and s, timeout_s=60, what="sub-tasks to stop")
    assert len(final) % 12 == 0 and "cancelled" in final


def test_a_placement_cancelled_while_it_re_simulates_stops(live, tenant, stack):
    """Cancelled during a re-co-simulation (no sub-tasks then), the job stops within a few of its passes."""
    cancelled_when(live, tenant, {"max_iterations": 1, "max_recosimulations": 2},
                   lambda m: m.startswith("Re-simulating the sit-to-stand"), "a re-co-simulation to start")


def test_a_placement_subtask_whose_worker_dies_is_retried(live, tenant, stack, second_worker):  # noqa: F811
    """SIGKILL the second worker while it solves one of a gradient's sub-tasks: once the row's lease
    has expired the parent re-queues it (and solves it itself), and the optimisation still succeeds."""
    patient_id, loads_job_id = stored_loads(live, tenant)
    job_id = submit(live, tenant, "knee_placement", {"preset": 4, "max_iterations": 2, "loads_job_id": loads_job_id,
                                                     "max_recosimulations": 1}, patient_id)
    activate(stack)

    kill_the_second_worker_during_a_subtask(job_id, second_worker, interval_s=0.02)
    job = finished(live, tenant, job_id)
    assert job["status"] == "succeeded", job
    result = live.get(f"{URL}/{job_id}/result", headers=tenant.surgeon).json()["result"]
    assert result["fan_out"]["retried"] >= 1
    rows = subtasks(job_id)
    assert {s for _, s, *_ in rows} == {"succeeded"} and len(rows) == result["fan_out"]["subtasks"]
