"""The knee_placement job's ``optimiser_status`` words for a round whose optimiser met its convergence test
but whose optimum did not hold (preset 3 re-co-simulated, 2026-12-25: I_LB undefined at each round's
optimum; the words were "stopped before converging")."""

from __future__ import annotations

from tests.factories import LBFGSB_CONVERGED, recosimulated_placement
from worker.runners.knee.calibration import status_words
from worker.runners.knee_placement import placement_status


def test_a_round_that_met_the_convergence_test_is_not_called_stopped() -> None:
    best = recosimulated_placement([LBFGSB_CONVERGED, "ABNORMAL: ", LBFGSB_CONVERGED])
    words = placement_status(best, 4, {})
    assert "stopped before converging" not in words
    assert ("the optimiser met its convergence test, but at that optimum an index was undefined or a knee solve "
            "did not converge (round 1, 3)") in words
    assert "stopped: no lower cost found along the search direction (round 2)" in words
    assert "an index is undefined at the placement found" in words


def test_a_calibration_that_met_the_convergence_test_says_what_failed() -> None:
    """The same words are the calibration's (one ``status_words``): L-BFGS-B met its test but a knee
    solve did not converge, which is not "stopped before converging"."""
    assert status_words(False, False, LBFGSB_CONVERGED) == (
        "the optimiser met its convergence test, but at that optimum not every knee solve converged")
    assert status_words(False, False, "ABNORMAL: ") == (
        "stopped: no lower cost found along the search direction; some knee solves did not converge")
    assert status_words(True, True, LBFGSB_CONVERGED) == "converged"
