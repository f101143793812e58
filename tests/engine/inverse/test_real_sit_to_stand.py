"""The recorded OpenCap sit-to-stand (five rises of one 79.4 kg adult, Lai–Arnold model, OpenSim IK)
with estimated ground and seat reactions, against the OrthoLoad standing-up peaks. Needs
``../shared/data``: fails when it is missing. Measured figures: docs/validation.md, "Hip inverse
dynamics: real sit-to-stand" (``tools/inverse/sts_validation.py`` prints them)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from engine.inverse import HipForcesSettings, hip_forces
from engine.inverse.grf import GrfEstimationSettings


@pytest.fixture(scope="module")
def orthoload_bw(orthoload_dir):
    with open(orthoload_dir / "orthoload_hip_peaks.csv") as f:
        return np.array([float(r["resultant_pBW"]) / 100 for r in csv.DictReader(f) if r["activity"] == "SU"])


@pytest.fixture(scope="module")
def recorded(sts_dir):
    return hip_forces(
        sts_dir / "STS1.mot", HipForcesSettings(side="right"),
        model_osim=sts_dir / "LaiArnoldModified2017_poly_withArms_weldHand_scaled.osim",
    )  # fmt: skip


def _peaks_after_seat_off(result) -> np.ndarray:
    bw = result.hip_force_magnitude_bw
    return np.array([bw[(result.time_s >= t) & (result.time_s < t + 1.0)].max() for t in result.seat_off_s])


def test_five_seat_offs_are_detected_from_the_motion(recorded):
    """Thighs near horizontal at the seated hip level for ≥ 0.3 s = seated; the pelvis then rises
    within 0.1 s of each detected seat-off (measured 0.54, 3.12, 5.84, 8.49, 11.26 s)."""
    assert len(recorded.seat_off_s) == 5
    np.testing.assert_allclose(recorded.seat_off_s, [0.54, 3.12, 5.84, 8.49, 11.26], atol=0.05)
    seated = recorded.seat.any(axis=1)
    for t in recorded.seat_off_s:
        assert seated[(recorded.time_s > t - 0.3) & (recorded.time_s < t - 0.02)].all()
        assert not seated[(recorded.time_s >= t) & (recorded.time_s < t + 0.5)].any()


def test_feet_are_in_contact_on_every_frame_of_a_seated_subject(recorded):
    """Before: 126 frames without contact while sitting down (the pelvis moving backwards made the
    planted feet look like swinging ones)."""
    assert recorded.support.all()
    assert not any("without foot contact" in note for note in recorded.notes)


def test_the_seat_carries_the_seated_subject(recorded):
    """While seated the chair takes most of the weight and the hip force is low (measured median
    0.58–0.67 BW before each seat-off; 4–6 BW without the seat)."""
    bw = recorded.hip_force_magnitude_bw
    for t in recorded.seat_off_s:
        seated = (recorded.time_s > t - 0.8) & (recorded.time_s < t - 0.05) & recorded.seat.any(axis=1)
        assert np.median(bw[seated]) < 1.0
    standing = ~recorded.seat.any(axis=1)
    feet = recorded.grf_force_N["r"][:, 1] + recorded.grf_force_N["l"][:, 1]
    assert np.median(feet[recorded.seat.all(axis=1)]) < 0.5 * recorded.body_weight_N
    assert np.median(feet[standing]) == pytest.approx(recorded.body_weight_N, rel=0.1)


def test_without_the_seat_the_seated_hip_force_is_several_body_weights(sts_dir, recorded):
    no_seat = hip_forces(
        sts_dir / "STS1.mot", HipForcesSettings(grf=GrfEstimationSettings(detect_seat=False)),
        model_osim=sts_dir / "LaiArnoldModified2017_poly_withArms_weldHand_scaled.osim",
    )  # fmt: skip
    before = (recorded.time_s > 0.1) & (recorded.time_s < 0.45)
    assert np.median(no_seat.hip_force_magnitude_bw[before]) > 2.0
    assert np.median(recorded.hip_force_magnitude_bw[before]) < 1.0


OPENSIM = Path(__file__).parent / "data" / "sts_opencap" / "opensim_real_sts_p3.json"


def test_opensim_static_optimisation_of_the_same_rises_is_as_far_above_orthoload(recorded, orthoload_bw):
    """OpenSim 4.6's own StaticOptimization + JointReaction (``tools/inverse/make_opensim_real_sts_golden.py``:
    all 80 Lai–Arnold muscles with their wrapped paths, exponent 3 = eq. 3.13, no physiology) on the
    same motion and the same estimated ground and seat reactions. Where OpenSim finds a solution
    (1306 of 1331 frames; of the 25 without, 10 are within 0.2 s after a seat-off) it puts every
    post-seat-off peak above OrthoLoad's maximum too (measured 6.77, 5.85, 5.21, 4.91, 5.35 BW);
    ours is 2–14 % below it on the same frames (5.83, 5.11, 4.47, 4.65, 5.27), RMS 0.44 BW over
    the trial, direction median 2.4° (mean 8.3°). With the thesis set's lumped glmax ours was
    4–35 % above it (9.11, 7.17, 6.13, 5.10, 6.22), RMS 0.42 BW."""
    golden = json.loads(OPENSIM.read_text())
    time = np.array(golden["time_s"])
    theirs = np.array(golden["hip_force_on_femur_femur_N"])
    weight = golden["mass_kg"] * 9.81
    solved = np.array([min(abs(t - f) for f in golden["failed_time_s"]) > 0.004 for t in time])
    assert solved.sum() > 0.95 * len(time)
    ours = np.stack([np.interp(time, recorded.time_s, recorded.hip_force_on_head_femur_N[:, k]) for k in range(3)], 1)
    magnitude_ours, magnitude_theirs = (np.linalg.norm(f, axis=1) / weight for f in (ours, theirs))
    for t0 in recorded.seat_off_s:
        window = (time >= t0) & (time < t0 + 1.0) & solved
        assert magnitude_theirs[window].max() > orthoload_bw.max()
        assert magnitude_ours[window].max() == pytest.approx(magnitude_theirs[window].max(), rel=0.2)
    assert np.sqrt(np.mean(np.sum((ours - theirs)[solved] ** 2, axis=1))) / weight < 0.5
    cosine = np.sum(ours * theirs, axis=1) / np.linalg.norm(ours, axis=1) / np.linalg.norm(theirs, axis=1)
    assert np.median(np.degrees(np.arccos(np.clip(cosine[solved], -1.0, 1.0)))) < 5.0


def test_peak_after_seat_off_against_orthoload(recorded, orthoload_bw):
    """Was a strict xfail (every cycle inside OrthoLoad's 1.72–3.90 BW), resolved by the measured-plate
    subject of the same study (issue 23, ``test_plates_sit_to_stand.py``, docs/validation.md):
    (1) with that subject's own plates its rises give 3.4–4.8 BW (right hip) and OpenSim 4.6's SO +
    JointReaction the same level: a healthy adult rising with 104–110° hip flexion at seat-off and
    0.8–1.0 N·m/kg hip extension moment is not OrthoLoad's hip-replacement patients; (2) our estimate
    overshoots those plates 1.4–1.5× at the peaks (1.4–1.7× with the lumped glmax), its centre of pressure 8–10 cm anterior of the
    plates', where the recorded motion and the model's inertia put it. So this estimate is not held to
    OrthoLoad's range; the measured state is: every peak above its maximum (5.84, 5.11, 4.47, 4.65,
    5.27 BW; with the thesis set's lumped glmax 9.11, 7.17, 6.13, 5.10, 6.22 BW — glmax split into
    its bundles lowered them and was checked against the plates). A change that brings them down
    fails here and is to be checked against the plates."""
    peaks = _peaks_after_seat_off(recorded)
    assert len(peaks) == 5
    assert (peaks > orthoload_bw.max()).all()
    np.testing.assert_allclose(peaks, [5.84, 5.11, 4.47, 4.65, 5.27], atol=0.05)
