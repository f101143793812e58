"""Fan-out of a knee job's independent 12-DoF solves (placements) across every live worker.

For each batch (the sensitivity's 24 perturbations; each gradient of the placement optimiser,
thesis eq. 5.16: 12 forward differences) the parent job stores the shared loads
(``KneeLoadCase``: the co-simulated ``KneeLoads``, the ligament set, the batch's warm start) and
one ``KneeSubtask`` row per placement, then publishes one Celery
message per row carrying only its id (``KNEE_SUBTASK_TASK``). Whoever claims a row first — another
worker's process, or the parent itself while it waits (so a single worker never deadlocks on its
own sub-tasks) — evaluates it and writes the per-frame indices back. The rows are the source of
truth: a claim is a conditional UPDATE (a redelivered message does nothing) that sets the row's
lease (``job_lease_s``, not renewed: one evaluation takes seconds); a row still running past its
lease (its worker was lost) is re-queued and published again, up to ``MAX_ATTEMPTS`` (a late
result of the lost attempt is then discarded: writes name the attempt); a cancelled parent cancels its queued rows, and a sub-task whose parent is no
longer running is cancelled instead of run.

Every database step here (claim, outcome, the batch's rows, each poll, the final read, a cancel)
waits out a transient outage as the job's own writes do (``worker.db_retry``, up to
``db_outage_retry_s``); each is safe to repeat: the claim and the outcome are conditional UPDATEs,
the batch's rows are replaced by position.
"""

from __future__ import annotations

import json
import logging
import time
import traceback
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from functools import lru_cache
from types import SimpleNamespace

import numpy as np
from sqlalchemy import delete, or_, select, update

from backend.db.models import Job, JobStatus, KneeLoadCase, KneeSubtask
from backend.db.session import session_scope
from backend.jobs.kinds.knee_sensitivity import FanOutSummary
from backend.jobs.queues import DEFAULT_QUEUE, KNEE_SUBTASK_TASK
from worker.celery_app import app
from worker.db_retry import retrying_database_writes
from worker.lease import claimed, lease_until
from worker.runners.context import JobCancelled, JobContext, JobFailed

log = logging.getLogger(__name__)

#: a sub-task is tried at most this many times (a worker lost while running it counts as one)
MAX_ATTEMPTS = 3
#: the parent's polling interval while others evaluate its sub-tasks, s
POLL_S = 0.05


# --- the sub-task: one placement evaluated -------------------------------------------------
@lru_cache(maxsize=4)
@retrying_database_writes
def _load_case(load_case_id: uuid.UUID):
    """(KneeCase, warm start) of a stored load case, built once per worker process. What does not
    change between a job's load cases (its batches: the optimiser stores one per gradient) is built
    once per job (``_job_knee``); only the loads and the warm start are read per load case."""
    from engine.knee.evaluate import KneeCase
    from engine.knee.loads import KneeLoads

    with session_scope() as session:
        row = session.get(KneeLoadCase, load_case_id)
        loads, ligaments, initial, implant = row.loads, row.ligaments, row.initial_unknowns["values"], row.implant
        job_id = row.job_id
    dm, knee_implant, ligament_set = _job_knee(job_id, ligaments, json.dumps(implant, sort_keys=True))
    return KneeCase(KneeLoads.from_dict(loads), knee_implant, ligament_set, dm), np.asarray(initial, dtype=float)


@lru_cache(maxsize=4)
@retrying_database_writes
def _job_knee(job_id: uuid.UUID, ligaments: str, implant_json: str):
    """(DM model, implant, ligament set) of a parent job's load cases: the named set, with the
    calibrated slack lengths of the evaluation whose loads the parent reused, if it calibrated."""
    from engine.knee.dm_model import load_dm_model
    from engine.knee.ligaments import load_ligaments
    from worker.runners.knee.calibration import loads_calibration
    from worker.runners.knee.jobs import calibrated_ligaments, implant_of_stored

    with session_scope() as session:
        calibration = loads_calibration(session, job_id)
    dm = load_dm_model()
    ligament_set = load_ligaments(ligaments, dm=dm)
    if calibration is not None:  # the parent's loads came from a calibrated evaluation: its ligaments
        ligament_set = calibrated_ligaments(ligament_set, calibration)
    return dm, implant_of_stored(json.loads(implant_json)), ligament_set


def _finite_or_none(values) -> list:
    """An index series for JSON: undefined (NaN) frames as null (``as_series`` reads them back as NaN)."""
    return [float(v) if np.isfinite(v) else None for v in np.asarray(values, float)]


@dataclass(frozen=True)
class SubtaskResult:
    """What a sub-task stores (``KneeSubtask.result``, ``to_json``): the per-frame indices
    (eqs. 5.11, 5.13, 5.15; null where undefined) and convergence of one placement's evaluation."""

    converged: bool
    frames_converged: list[bool]
    I_LD: list[float | None]
    I_LB: list[float | None]
    alpha_VV_deg: list[float]
    solve_time_s: float

    @classmethod
    def of(cls, evaluation) -> SubtaskResult:
        """The engine's ``KneeEvaluation`` of one placement, as stored."""
        return cls(evaluation.converged, evaluation.frames.converged.tolist(), _finite_or_none(evaluation.I_LD),
                   _finite_or_none(evaluation.I_LB), evaluation.alpha_VV_deg.tolist(), evaluation.solve_time_s)

    @classmethod
    def from_json(cls, stored: dict) -> SubtaskResult:
        return cls(**stored)

    def to_json(self) -> dict:
        return {"converged": self.converged, "frames_converged": self.frames_converged, "I_LD": self.I_LD,
                "I_LB": self.I_LB, "alpha_VV_deg": self.alpha_VV_deg, "solve_time_s": self.solve_time_s}

    def solver_converged(self, movement) -> bool:
        """Every frame of the movement (``movement``: (n,) bool) solved by the 12-DoF solver."""
        return bool(np.all(np.asarray(self.frames_converged, bool)[np.asarray(movement, bool)]))

    def undefined_frames(self, movement) -> dict[str, list[int]]:
        """Solved movement frames where I_LD / I_LB are undefined (null), as ``KneeEvaluation.undefined_frames``."""
        use = np.asarray(self.frames_converged, bool) & np.asarray(movement, bool)
        return {name: [int(k) for k in np.flatnonzero(use) if getattr(self, name)[k] is None] for name in ("I_LD", "I_LB")}

    def as_series(self, time_s):
        """What the optimiser's cost reads (eq. 5.16): the engine's ``IndexSeries`` on the load
        case's frame times ``time_s`` (s)."""
        from engine.knee.optimise import IndexSeries

        return IndexSeries(np.asarray(time_s, float), np.asarray(self.frames_converged, bool),
                           np.asarray(self.I_LD, float), np.asarray(self.I_LB, float),
                           np.asarray(self.alpha_VV_deg, float))

    def as_evaluation(self, baseline) -> SimpleNamespace:
        """The shape ``sensitivity.band_deltas`` reads (frames of the baseline's flexion; indices and
        convergence of the sub-task)."""
        frames = SimpleNamespace(converged=np.asarray(self.frames_converged, bool),
                                 knee_flexion_deg=baseline.frames.knee_flexion_deg)
        return SimpleNamespace(frames=frames, converged=self.converged, I_LD=np.asarray(self.I_LD, float),
                               I_LB=np.asarray(self.I_LB, float), alpha_VV_deg=np.asarray(self.alpha_VV_deg))


@retrying_database_writes
def _claim(subtask_id: uuid.UUID, host: str) -> KneeSubtask | None:
    """Mark a queued sub-task running on ``host`` if its parent job is still running; a sub-task
    whose parent has stopped is cancelled. None when there is nothing to run."""
    now = datetime.now(UTC)
    with session_scope() as session:
        row = session.get(KneeSubtask, subtask_id)
        if row is None or row.status != JobStatus.queued:
            return None
        parent = session.scalar(select(Job.status).where(Job.id == row.job_id))
        if parent != JobStatus.running:
            session.execute(update(KneeSubtask).where(KneeSubtask.id == subtask_id,
                                                      KneeSubtask.status == JobStatus.queued)
                            .values(status=JobStatus.cancelled, finished_at=now))
            return None
        return claimed(session, row, update(KneeSubtask).where(
            KneeSubtask.id == subtask_id, KneeSubtask.status == JobStatus.queued).values(
            status=JobStatus.running, worker_host=host, started_at=now, lease_expires_at=lease_until(),
            attempts=KneeSubtask.attempts + 1))


def run_subtask(subtask_id: uuid.UUID, host: str) -> str:
    """Claim and evaluate one sub-task; the outcome is written only while this host still owns it."""
    from engine.knee.evaluate import evaluate_case
    from engine.knee.placement import Placement

    row = _claim(subtask_id, host)
    if row is None:
        return "skipped"
    values: dict = {"finished_at": None}
    try:
        case, initial = _load_case(row.load_case_id)
        evaluation = evaluate_case(case, Placement(**row.placement), initial=initial)
        values.update(status=JobStatus.succeeded, result=SubtaskResult.of(evaluation).to_json())
    except Exception as exc:  # noqa: BLE001 - recorded on the row; the parent fails the job
        log.error("knee sub-task %s failed:\n%s", subtask_id, traceback.format_exc())
        values.update(status=JobStatus.failed, error=f"{type(exc).__name__}: {exc}")
    values["finished_at"] = datetime.now(UTC)
    won = _write_outcome(subtask_id, host, row.attempts, values)
    return values["status"].value if won else "already-finished"


@retrying_database_writes
def _write_outcome(subtask_id: uuid.UUID, host: str, attempt: int, values: dict) -> int:
    """The sub-task's outcome, only while ``host``'s ``attempt`` still owns it (rows changed: 0 or 1)."""
    with session_scope() as session:
        return session.execute(update(KneeSubtask).where(
            KneeSubtask.id == subtask_id, KneeSubtask.status == JobStatus.running, KneeSubtask.worker_host == host,
            KneeSubtask.attempts == attempt).values(**values)).rowcount


@app.task(name=KNEE_SUBTASK_TASK, bind=True)
def run_knee_subtask(self, subtask_id: str) -> str:
    return run_subtask(uuid.UUID(subtask_id), self.request.hostname or "unknown")


# --- the parent: store, publish, help, wait ------------------------------------------------
def publish(subtask_ids: list[uuid.UUID]) -> None:
    for subtask_id in subtask_ids:
        try:
            app.send_task(KNEE_SUBTASK_TASK, args=[str(subtask_id)], queue=DEFAULT_QUEUE, retry=True,
                          retry_policy={"max_retries": 2, "interval_start": 0.2, "interval_step": 0.5})
        except Exception:
            log.exception("could not publish knee sub-task %s; the parent job will run it", subtask_id)


def _requeue_lost(session, job_id: uuid.UUID) -> tuple[list[uuid.UUID], int]:
    """Running sub-tasks past their lease (their worker is gone): back to queued (to publish again),
    or failed after MAX_ATTEMPTS. Returns (ids to publish, how many were re-queued)."""
    now = datetime.now(UTC)
    lost = session.scalars(select(KneeSubtask).where(
        KneeSubtask.job_id == job_id, KneeSubtask.status == JobStatus.running,
        or_(KneeSubtask.lease_expires_at.is_(None), KneeSubtask.lease_expires_at < now))).all()
    again = []
    for row in lost:
        retry = row.attempts < MAX_ATTEMPTS
        values = ({"status": JobStatus.queued, "worker_host": None, "lease_expires_at": None} if retry else
                  {"status": JobStatus.failed, "finished_at": datetime.now(UTC),
                   "error": f"its worker was lost {row.attempts} times"})
        changed = session.execute(update(KneeSubtask).where(
            KneeSubtask.id == row.id, KneeSubtask.status == JobStatus.running,
            KneeSubtask.attempts == row.attempts).values(**values)).rowcount
        if changed and retry:
            log.warning("knee sub-task %s: worker %s lost; re-queued", row.id, row.worker_host)
            again.append(row.id)
    return again, len(again)


@retrying_database_writes
def cancel_subtasks(job_id: uuid.UUID) -> int:
    """Cancel a job's sub-tasks that have not finished (a running one's result is then discarded)."""
    with session_scope() as session:
        return session.execute(update(KneeSubtask).where(
            KneeSubtask.job_id == job_id, KneeSubtask.status.in_((JobStatus.queued, JobStatus.running)))
            .values(status=JobStatus.cancelled, finished_at=datetime.now(UTC))).rowcount


def evaluate_placements(ctx: JobContext, case, initial_unknowns: np.ndarray, ligaments: str,
                        placements: list, report: Callable[[int, int], None],
                        first_position: int = 0) -> tuple[list[SubtaskResult], FanOutSummary]:
    """Evaluate ``placements`` (engine ``Placement``s) under ``case``'s loads, each warm-started from
    ``initial_unknowns``, as sub-tasks spread over the live workers; ``report(done, total)`` after
    each poll (it may raise ``JobCancelled``). A job that fans out several batches (the optimiser:
    one per gradient) numbers its rows on from ``first_position``; the first batch (0) clears what a
    previous run of the job left. Returns (each placement's ``SubtaskResult``, in order; the
    fan-out summary)."""
    started = time.perf_counter()
    host, ids = _store_batch(ctx, case, initial_unknowns, ligaments, placements, first_position)
    publish(ids)
    retried = 0
    try:
        while True:
            statuses, again, n = _poll(ctx.job_id, ids)
            retried += n
            publish(again)
            done = sum(statuses[i].terminal for i in ids)
            report(done, len(ids))
            if done == len(ids):
                break
            queued = [i for i in ids if statuses[i] == JobStatus.queued]
            # help rather than wait: the parent's process is a worker too. From the end (the other
            # workers take from the front), on until a row is no longer queued (another worker has
            # reached it, or the job stopped), then poll again; progress (and a cancellation) after each
            for subtask_id in reversed(queued):
                if run_subtask(subtask_id, host) == "skipped":
                    break
                done += 1
                report(min(done, len(ids) - 1), len(ids))
            if not queued:
                time.sleep(POLL_S)
    except JobCancelled:
        cancel_subtasks(ctx.job_id)
        raise
    results, failed, workers = _outcomes(ids)
    if failed:
        raise JobFailed(f"{len(failed)} of {len(ids)} placement solves failed (first: {failed[0].error or failed[0].status.value})")
    summary = FanOutSummary(subtasks=len(ids), workers=workers, retried=retried,
                            wall_time_s=time.perf_counter() - started)
    return [SubtaskResult.from_json(r) for r in results], summary


@retrying_database_writes
def _store_batch(ctx: JobContext, case, initial_unknowns: np.ndarray, ligaments: str, placements: list,
                 first_position: int) -> tuple[str, list[uuid.UUID]]:
    """The batch's load case and one queued row per placement (positions ``first_position`` on), in
    one transaction. Repeated (a commit whose answer was lost in an outage), it replaces the rows of
    those positions. Returns (the parent's worker host, the rows' ids)."""
    with session_scope() as session:
        host = session.scalar(select(Job.worker_host).where(Job.id == ctx.job_id)) or "unknown"
        if first_position == 0:  # a job run again after its worker was lost starts its fan-out afresh
            session.execute(delete(KneeSubtask).where(KneeSubtask.job_id == ctx.job_id))
            session.execute(delete(KneeLoadCase).where(KneeLoadCase.job_id == ctx.job_id))
        else:
            session.execute(delete(KneeSubtask).where(KneeSubtask.job_id == ctx.job_id,
                                                      KneeSubtask.position >= first_position))
        load_case = KneeLoadCase(job_id=ctx.job_id, organisation_id=ctx.organisation_id, loads=case.loads.to_dict(),
                                 ligaments=ligaments, initial_unknowns={"values": np.asarray(initial_unknowns).tolist()},
                                 implant=case.implant.to_json_dict())
        session.add(load_case)
        session.flush()
        rows = [KneeSubtask(job_id=ctx.job_id, load_case_id=load_case.id, position=first_position + i,
                            placement=p.to_dict()) for i, p in enumerate(placements)]
        session.add_all(rows)
        session.flush()
        return host, [r.id for r in rows]


@retrying_database_writes
def _poll(job_id: uuid.UUID, ids: list[uuid.UUID]) -> tuple[dict, list[uuid.UUID], int]:
    """(each row's status, the lost rows re-queued to publish again, how many)."""
    with session_scope() as session:
        statuses = dict(session.execute(select(KneeSubtask.id, KneeSubtask.status)
                                        .where(KneeSubtask.id.in_(ids))).all())
        again, n = _requeue_lost(session, job_id)
    return statuses, again, n


@retrying_database_writes
def _outcomes(ids: list[uuid.UUID]) -> tuple[list, list, list[str]]:
    """(each row's result in order, the rows that did not succeed, the hosts that ran them)."""
    with session_scope() as session:
        rows = {r.id: r for r in session.scalars(select(KneeSubtask).where(KneeSubtask.id.in_(ids)))}
        for row in rows.values():
            session.expunge(row)
    return ([rows[i].result for i in ids], [rows[i] for i in ids if rows[i].status != JobStatus.succeeded],
            sorted({rows[i].worker_host for i in ids if rows[i].worker_host}))

