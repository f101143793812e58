"""One status vocabulary and honest progress: a plan whose solves did not all converge ends
``needs_review`` with the reason; progress is weighted by the steps' measured cost and never goes back."""

from __future__ import annotations

import uuid
from datetime import UTC, datetime, timedelta

from backend.db.models import Job, JobStatus, Plan, PlanStatus
from backend.jobs import plans as flow
from worker.runners.context import JobContext

NOW = datetime(2026, 12, 24, 12, 0, tzinfo=UTC)
KNEE_SPEC = {"activities": [], "knee": {"placement": {}}}


def _job(step: str, kind: str, status: JobStatus, result: dict | None = None, progress: float = 0.0,
         started_s_ago: float | None = None) -> Job:
    return Job(id=uuid.uuid4(), plan_step=step, kind=kind, status=status, result=result, progress=progress,
               started_at=NOW - timedelta(seconds=started_s_ago) if started_s_ago is not None else None)


def _effects(unsolved=(), undefined_I_LB=()) -> list[dict]:
    """A sensitivity result's 72 effects: 24 small moves × 3 bands; the moves numbered in ``unsolved``
    leave a position unsolved, those in ``undefined_I_LB`` are solved with I_LB undefined at frame 38."""
    moves = [(c, d, s) for c in ("femoral", "tibial") for d in ("anterior", "superior", "lateral", "abduction",
                                                                "internal", "flexion") for s in (1.0, -1.0)]
    return [{"component": c, "dof": d, "step": s, "band": band, "solver_converged": k not in unsolved,
             "undefined_frames": {"I_LD": [], "I_LB": [38] if k in undefined_I_LB else []},
             "converged": k not in unsolved and k not in undefined_I_LB}
            for k, (c, d, s) in enumerate(moves) for band in ("low", "mid", "high")]


def _knee_jobs(co_converged=True, frames=(), sensitivity=True, placement=True) -> list[Job]:
    evaluation = {"co_simulation": {"converged": co_converged, "iterations": 10, "last_sek_change_mm": 3.09},
                  "unconverged_frames": list(frames), "frames": [{}] * 26}
    effects = _effects(unsolved=() if sensitivity else range(0, 24, 3))
    return [_job("knee:evaluation", "knee_evaluation", JobStatus.succeeded, evaluation),
            _job("knee:sensitivity", "knee_sensitivity", JobStatus.succeeded, {"converged": sensitivity, "effects": effects}),
            _job("knee:placement", "knee_placement", JobStatus.succeeded,
                 {"converged": placement, "optimiser_status": "stopped at its iteration limit"})]


def test_converged_knee_solves_need_no_review():
    assert flow.review_reasons(_knee_jobs()) == []


def test_each_unconverged_solve_is_a_reason_in_words():
    reasons = flow.review_reasons(_knee_jobs(co_converged=False, frames=[3, 4], sensitivity=False, placement=False))
    assert len(reasons) == 4, reasons
    assert "still moving by 3.09 mm (tolerance 0.1 mm)" in reasons[0]
    assert reasons[1].startswith("2 of 26 knee positions")
    assert reasons[2].startswith("8 of the 24 small moves of the sensitivity study leave knee positions that could "
                                 "not be solved")
    assert "iteration limit" in reasons[3]
    for text in reasons:  # surgeon-facing: no internal names
        assert not any(word in text for word in ("SEK", "IPOPT", "L-BFGS-B", "_mm", "knee:"))


def test_a_solved_move_with_an_undefined_index_is_not_called_unsolved():
    """A small move solved at every position but with one side's ligaments slack at some (I_LB
    undefined there, thesis eq. 5.13's logarithm) is reported as that, not as positions that could not
    be solved; a move both unsolved and undefined counts once, as unsolved."""
    jobs = _knee_jobs()
    jobs[1].result = {"converged": False, "effects": _effects(unsolved=(0,), undefined_I_LB=(0, 5, 7, 9))}
    reasons = flow.review_reasons(jobs)
    assert reasons == [
        "1 of the 24 small moves of the sensitivity study leaves knee positions that could not be solved (the band "
        "means leave them out)",
        "in 3 of the 24 small moves of the sensitivity study one side's ligaments are all slack at some knee "
        "positions, where the ligament balance is undefined (the band means leave those positions out)"]


def test_progress_is_weighted_by_measured_cost_and_estimates_the_time_left():
    plan = Plan(specification=KNEE_SPEC, status=PlanStatus.running)
    costs = {"knee_evaluation": 20.0, "knee_sensitivity": 30.0, "knee_placement": 50.0}
    jobs = [_job("knee:evaluation", "knee_evaluation", JobStatus.succeeded),
            _job("knee:sensitivity", "knee_sensitivity", JobStatus.running, progress=0.5, started_s_ago=20),
            _job("knee:placement", "knee_placement", JobStatus.queued)]
    fraction, message, left_s = flow.progress(plan, jobs, costs, NOW)
    assert fraction == (20 + 15) / 100
    assert left_s == 20 * 0.5 / 0.5 + 50  # the running step's own rate, then the queued step's cost
    assert message.startswith("Knee: effect of each placement change")


def test_a_plan_ended_needing_review_says_so_with_its_reason():
    plan = Plan(specification=KNEE_SPEC, status=PlanStatus.needs_review, review_reason="The knee loads did not settle.")
    fraction, message, left_s = flow.progress(plan, _knee_jobs(co_converged=False), None, NOW)
    assert (fraction, left_s) == (1.0, None)
    assert message == "Plan complete, needs review: The knee loads did not settle."
    assert flow.FINISHED_WORDS[PlanStatus.succeeded] == "Plan complete"


def test_job_progress_never_goes_back(monkeypatch):
    written = []
    ctx = JobContext(job_id=uuid.uuid4(), organisation_id=uuid.uuid4(), min_interval_s=0.0)

    class Session:
        def execute(self, statement):
            written.append(statement.compile().params["progress"])
            return type("R", (), {"rowcount": 1})()

    from contextlib import contextmanager

    @contextmanager
    def scope():
        yield Session()

    monkeypatch.setattr("worker.runners.context.session_scope", scope)
    for fraction in (0.05, 0.18, 0.02, 0.10, 0.30):  # a solver restarting its own count at 0.02
        ctx.progress(fraction, "solving")
    assert written == [0.05, 0.18, 0.18, 0.18, 0.30]

