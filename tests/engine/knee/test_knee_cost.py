"""Eq. 5.16 as issue 22 reads it: the cost over the movement only, a regulariser in which 1 mm weighs
as much as 3° and Table 5.3's displacement costs a tenth of the start's index cost, undefined
indices kept away from, and the re-co-simulated optimisation that stops when the placement settles
(with a scripted re-co-simulation: loads that depend on the placement, so the fixed-load optimum
is not the final one)."""

from dataclasses import replace

import numpy as np
import pytest

from engine.knee.dm_model import load_dm_model
from engine.knee.evaluate import KneeCase, evaluate_case, movement_mask
from engine.knee.implant import default_implant
from engine.knee.ligaments import load_ligaments
from engine.knee.optimise import (
    PRESETS,
    REGULARISATION_SHARE,
    TABLE_5_3_DISPLACEMENT,
    UNDEFINED_INDEX,
    IndexSeries,
    cost,
    index_cost,
    optimise_recosimulated,
    regularisation_scale,
    weighted_norm2,
)
from engine.knee.placement import VECTOR_LAYOUT, Placement
from engine.knee.synthetic_loads import synthetic_sit_to_stand


def series(time_s, i_ld, converged=None):
    n = len(time_s)
    return IndexSeries(np.asarray(time_s, float), np.ones(n, bool) if converged is None else np.asarray(converged),
                       np.asarray(i_ld, float), np.zeros(n), np.zeros(n))


def test_the_cost_integrates_over_the_movement_window_only():
    t = [0.0, 1.0, 2.0, 3.0, 4.0]
    inside = series(t, [9.0, 1.0, 1.0, 1.0, 9.0])  # large values in the "seated" and "standing" frames
    assert index_cost(inside, (1, 0, 0), (0, 0, 0), window_s=(1.0, 3.0)) == pytest.approx(1.0)
    assert index_cost(inside, (1, 0, 0), (0, 0, 0)) > 1.0  # without the window they count
    # trapezoid over the window, divided by its duration
    ramp = series(t, [0.0, 0.0, 1.0, 2.0, 0.0])
    expected = np.trapezoid([0.0, 1.0, 4.0], [1.0, 2.0, 3.0]) / 2.0
    assert index_cost(ramp, (1, 0, 0), (0, 0, 0), window_s=(1.0, 3.0)) == pytest.approx(expected)


def test_an_undefined_index_counts_as_far_from_its_target_never_as_a_free_frame():
    t = [0.0, 1.0, 2.0]
    lifted = series(t, [0.0, np.nan, 0.0])
    defined = series(t, [0.0, 0.0, 0.0])
    assert index_cost(defined, (1, 0, 0), (0, 0, 0)) == 0.0
    assert index_cost(lifted, (1, 0, 0), (0, 0, 0)) == pytest.approx(UNDEFINED_INDEX**2 / 2)


def test_a_millimetre_weighs_as_much_as_three_degrees():
    one_mm = np.zeros(12)
    one_mm[VECTOR_LAYOUT.index(("femoral", "superior"))] = 1.0
    three_deg = np.zeros(12)
    three_deg[VECTOR_LAYOUT.index(("tibial", "abduction"))] = 3.0
    assert weighted_norm2(one_mm) == pytest.approx(1.0) == pytest.approx(weighted_norm2(three_deg))


@pytest.mark.parametrize("preset", [1, 2, 3, 4])
def test_table_5_3s_displacement_costs_a_tenth_of_the_start(preset):
    start = 3.1
    scale = regularisation_scale(start, PRESETS[preset])
    assert scale * weighted_norm2(TABLE_5_3_DISPLACEMENT[preset]) == pytest.approx(REGULARISATION_SHARE * start)
    # eq. 5.16 with ||X||^2 in mm^2 and deg^2 as printed priced Table 5.3 #1's move at 36 (issue 22)
    if preset == 1:
        assert float(np.dot(TABLE_5_3_DISPLACEMENT[1], TABLE_5_3_DISPLACEMENT[1])) == pytest.approx(36.07, abs=0.01)


@pytest.fixture(scope="module")
def case():
    dm = load_dm_model()
    loads = synthetic_sit_to_stand(n_frames=9)
    loads = replace(loads, movement_window_s=(float(loads.time_s[1]), float(loads.time_s[-2])))
    return KneeCase(loads, default_implant(), load_ligaments("dm", dm=dm), dm)


def test_the_evaluation_reports_each_frames_band_and_the_window(case):
    evaluation = evaluate_case(case)
    data = evaluation.to_json()
    assert [f["in_movement"] for f in data["frames"]] == movement_mask(case.loads).tolist()
    assert data["movement_window_s"] == list(case.loads.movement_window_s)
    assert {f["band"] for f in data["frames"]} <= {"low", "mid", "high"}
    assert sum(data["band_frames"][b]["n_frames"] for b in data["band_frames"]) == 7  # the 7 frames inside
    assert all(isinstance(f["itb_moment_Nm"], float) for f in data["frames"])  # dm: the ITB, apart from I_LB


def test_the_recosimulated_optimum_reports_the_recosimulated_cost(case):
    """A scripted re-co-simulation: the femur force grows with the femoral component's superior shift.
    The loop re-optimises on each new load set until the placement moves < 0.05 mm/deg, and the
    reported cost is that of the final placement on loads made at that placement."""
    calls = []

    def recosimulate(placement: Placement):
        calls.append(placement)
        shift = placement.femoral["superior"]
        force = case.loads.femur_force_N * (1.0 + 0.05 * shift)
        return replace(case.loads, femur_force_N=force), None, "converged"

    result = optimise_recosimulated(case, recosimulate, PRESETS[1], max_iterations=3, max_rounds=3)
    record = result.recosimulation
    assert calls and record["rounds"][-1]["cost_recosimulated"] == pytest.approx(result.cost_after)
    final_loads, _, _ = recosimulate(result.placement)
    final = evaluate_case(replace(case, loads=final_loads), result.placement)
    assert result.cost_after == pytest.approx(cost(final, PRESETS[1], (0, 0, 0), result.placement.as_vector(),
                                                   result.regularisation_scale, final_loads.movement_window_s),
                                              rel=1e-6)
    if record["settled"]:
        steps = [np.abs(Placement(**a["displacement"]).as_vector()
                        - Placement(**b["displacement"]).as_vector()).max()
                 for a, b in zip(record["rounds"][-2:-1], record["rounds"][-1:])]
        assert all(s < 0.05 + 1e-9 for s in steps)
    else:
        assert not result.converged and "still moving" in result.optimiser_message


def test_the_status_separates_rounds_the_optimiser_converged_in_from_those_it_did_not():
    """Preset 3 re-co-simulated (measured 2026-12-25): every round's L-BFGS-B met its convergence test
    but I_LB was undefined at each optimum; the status said those rounds 'did not converge (CONVERGENCE:
    ...)'. Now it says what failed; a round whose line search failed is still named as not converged."""
    from tests.factories import LBFGSB_CONVERGED, recosimulated_placement

    result = recosimulated_placement([LBFGSB_CONVERGED, "ABNORMAL: ", LBFGSB_CONVERGED, "ABNORMAL: "])
    words = result.status_words()
    assert "did not converge (CONVERGENCE" not in words
    assert "met its convergence test in round(s) 1, 3" in words
    assert "round(s) 2 did not converge (ABNORMAL: )" in words  # not the confirming last round
    assert "an index is undefined at the optimum" in words
