"""A knee_evaluation keeps its co-simulation's prediction with its loads, and a knee_placement on
those loads re-runs Fig. 5.5's loop on it instead of predicting the sit-to-stand again (issue 22
item 7: a TKA plan's time). That changes no result only if (1) predicting again gives the same
motion to the bit and (2) the stored copy is that motion to the bit; both are checked here, and
that a prediction made for another patient is not reused."""

from __future__ import annotations

import json

import numpy as np
import pytest

from engine.knee.cosimulation import CHAIR_FRICTION_COEFFICIENT
from engine.knee.dm_model import load_dm_model
from engine.knee.motion_loads import knee_loads_from_solution
from engine.knee.sek import SEKJoint
from engine.predictive import HEALTHY, PatientBody, solve_sit_to_stand, strength_for_age
from worker.runners.knee.jobs import PreparedCase, prediction_bytes, prediction_fits, prediction_of_bytes

pytestmark = pytest.mark.slow

JW = PatientBody(1.68, 66.7, "male")
JW_AGE = 88.0


def prepared_for(age_years: float | None) -> PreparedCase:
    """Only the fields ``prediction_fits`` reads."""
    return PreparedCase(case=None, initial_unknowns=None, co_simulation=None, ligaments="dm", body=JW,
                        condition=HEALTHY, age_years=age_years)


def test_a_stored_prediction_is_the_one_predicting_again_would_give():
    aged = HEALTHY.with_(strength_scale=strength_for_age(JW_AGE))  # as co_simulate folds the age in
    first = solve_sit_to_stand(JW, aged, chair_friction_coefficient=CHAIR_FRICTION_COEFFICIENT)
    again = solve_sit_to_stand(JW, aged, chair_friction_coefficient=CHAIR_FRICTION_COEFFICIENT)
    stored = prediction_of_bytes(prediction_bytes(first))
    assert first.converged and again.converged and stored.converged
    for name, block in first.decision_blocks.items():  # the same motion, to the bit, three ways
        assert np.array_equal(block, again.decision_blocks[name]), name
        assert np.array_equal(block, stored.decision_blocks[name]), name
    # ...and the same knee loads from it (what the re-co-simulation reads)
    dm = load_dm_model()
    loads = [json.dumps(knee_loads_from_solution(s, age_years=JW_AGE, sek=SEKJoint.default(dm), dm=dm).loads.to_dict(),
                        sort_keys=True) for s in (first, again, stored)]
    assert loads[0] == loads[1] == loads[2]
    # reused only for the patient it was made for
    assert prediction_fits(stored, prepared_for(JW_AGE))
    assert not prediction_fits(stored, prepared_for(70.0)) and not prediction_fits(stored, prepared_for(None))
