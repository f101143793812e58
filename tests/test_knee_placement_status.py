"""The knee_placement job's ``optimiser_status`` words for a round whose optimiser met its convergence test
but whose optimum did not hold (preset 3 re-co-simulated, 2026-12-25: I_LB undefined at each round's
optimum; the words were "stopped before converging")."""

from __future__ import annotations

from types import SimpleNamespace

from engine.knee.optimise import OptimisationResult
from engine.knee.placement import Placement
from worker.runners.knee_placement import placement_status


def _round(message: str) -> dict:
    return {"displacement": {}, "optimiser_message": message, "optimiser_converged": False, "cost_fixed_loads": 1.0,
            "cost_recosimulated": 1.0, "co_simulation_status": "converged"}


def test_a_round_that_met_the_convergence_test_is_not_called_stopped() -> None:
    met = "CONVERGENCE: RELATIVE REDUCTION OF F <= FACTR*EPSMCH"
    undefined = SimpleNamespace(solver_converged=True, indices_defined=False)
    best = OptimisationResult(
        placement=Placement(), cost_before=2.0, cost_after=1.0, before=undefined, after=undefined, converged=False,
        optimiser_message=met, iterations=3, evaluations=10, solve_time_s=1.0,
        recosimulation={"settled": True, "tolerance": 0.05, "co_simulation_statuses": ["converged"] * 2,
                        "rounds": [_round(met), _round("ABNORMAL: "), _round(met)]})
    words = placement_status(best, 4, {})
    assert "stopped before converging" not in words
    assert ("the optimiser met its convergence test, but at that optimum an index was undefined or a knee solve "
            "did not converge (round 1, 3)") in words
    assert "stopped: no lower cost found along the search direction (round 2)" in words
    assert "an index is undefined at the placement found" in words
