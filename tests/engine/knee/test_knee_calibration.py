"""Slack-length calibration (eq. 5.10) on a synthetic case whose answer is known.

"Measured" forces are the model's own at known slack factors; calibration from the nominal slack
lengths must recover the factors and the forces. Runs on the bundled DM knee (data/dm_knee.json).
"""

import numpy as np
import pytest

from engine.knee.calibration import calibrate
from engine.knee.dm_model import load_dm_model
from engine.knee.equilibrium import KneeModel, solve_frames
from engine.knee.evaluate import KneeCase
from engine.knee.implant import default_implant
from engine.knee.ligaments import load_ligaments
from engine.knee.synthetic_loads import synthetic_sit_to_stand


@pytest.mark.parametrize("start", ["dm", "jw_calibrated"])
def test_recovers_known_slack_factors(start):
    """From DM's nominal strands, and from the calibrated set (a patient's own measured forces calibrate
    their plan starting from whichever set the plan uses): factors relative to the starting set."""
    dm = load_dm_model()
    implant = default_implant()
    ligaments = load_ligaments(start, dm=dm)
    loads = synthetic_sit_to_stand(n_frames=13)
    bundles = ("aPCL", "CAPl")  # DM strands of two bundles that are taut over much of the synthetic rise
    truth = {"aPCL": 0.98, "CAPl": 1.03}
    true_set = ligaments.with_slack_scale([truth.get(b, 1.0) for b in ligaments.bundle])
    frames = solve_frames(loads, KneeModel.build(dm, implant, true_set))
    assert frames.all_converged
    medial = np.linalg.norm(frames.medial_force_N, axis=1)
    lateral = np.linalg.norm(frames.lateral_force_N, axis=1)
    result = calibrate(KneeCase(loads, implant, ligaments, dm), medial, lateral, bundles=bundles)
    assert result.converged, result.message
    assert result.rms_before_N > 10.0  # the nominal slack lengths are visibly wrong ...
    assert result.rms_after_N < 0.05 * result.rms_before_N  # ... and the fit removes the error
    np.testing.assert_allclose(result.factors, [truth[b] for b in bundles], atol=0.01)
    assert np.all(np.abs(result.factors - 1) <= 0.1 + 1e-12)


def test_rejects_bad_measurements():
    dm = load_dm_model()
    case = KneeCase(synthetic_sit_to_stand(n_frames=3), default_implant(), load_ligaments("thesis", dm=dm), dm)
    with pytest.raises(ValueError):
        calibrate(case, [1.0, 2.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError):
        calibrate(case, [1.0, 2.0, 3.0], [1.0, 2.0, 3.0], bundles=("nope",))


def test_jw_measured_forces_lower_the_cost(shared_data):
    """The thesis patient's own instrumented-implant forces (JW, gait cycle og1, both layouts give
    the same magnitudes), phase-matched onto a sit-to-stand: calibration lowers eq. 5.10's cost
    within ±10 %. The motions differ (walking vs chair rise), so only the decrease is asserted."""
    from engine.knee.measured import read_measured_forces

    path = shared_data("grand-challenge-jw-knee-loads/jw_ngait_og1_contact_loads.csv")
    measured = read_measured_forces(path.read_text(), path.name)
    assert measured.layout == "grand-challenge" and measured.n_samples == 101
    assert 1000 < measured.medial_force_N.max() < 1150 and 550 < measured.lateral_force_N.max() < 650  # README peaks
    dm = load_dm_model()
    loads = synthetic_sit_to_stand(n_frames=13)
    medial, lateral = measured.on_phase(loads.time_s)
    assert medial[0] == measured.medial_force_N[0] and lateral[-1] == measured.lateral_force_N[-1]
    iterations = []
    result = calibrate(KneeCase(loads, default_implant(), load_ligaments("dm", dm=dm), dm), medial, lateral,
                       bundles=("aPCL", "CAPl", "aMCL", "pLCL"), max_iterations=3, max_function_evaluations=6,
                       on_solve=iterations.append)
    assert result.cost_after < 0.95 * result.cost_before
    assert result.rms_after_N < result.rms_before_N
    assert np.all(np.abs(result.factors - 1) <= 0.1 + 1e-12) and np.any(np.abs(result.factors - 1) > 0.01)
    assert result.final_frames_converged
    assert len(iterations) == result.evaluations and iterations[-1] == result.iterations


def test_reads_the_simple_layout_and_refuses_unit_slips():
    from engine.knee.measured import MeasuredForcesError, read_measured_forces

    good = read_measured_forces("time_s,medial_N,lateral_N\n0,400,200\n0.5,800,300\n1.0,500,250\n")
    np.testing.assert_allclose(good.on_phase([10.0, 10.25, 11.0])[0], [400, 600, 500])
    with pytest.raises(MeasuredForcesError, match="medial_N.*body weights or kN"):
        read_measured_forces("time_s,medial_N,lateral_N\n0,1.2,0.6\n0.5,2.4,0.9\n1.0,1.5,0.7\n")
