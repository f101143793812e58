"""Synthetic sit-to-stand (seat-off → standing) through the whole pipeline, estimated GRFs.

Measured for a 1.72 m, 91.3 kg patient (the OrthoLoad cohort means of thesis §3.3.4), rise
1.2 s, centre of mass kept over the feet: whole-leg balance 3.42 BW at seat-off, peak 3.94 BW
at 0.24 s, 0.30 BW standing (hip-only balance 3.23 / 3.85 BW; 2.0 s rise: peak 3.53 BW).
Before the balance condition (every joint on one minimum-jerk profile) the centre of pressure
had to lie behind the heel on 32 of 170 frames and the peak was 4.5 BW. OrthoLoad reports
roughly 1.5–2.5 BW: the seat-off value stays above that range (see the xfail test). The seat-off
frame is a static posture (hip flexion 100°, hip extension moment 0.57 N·m/kg), so its force does
not depend on the rise speed: the hip extensors' moment arms there are 2.8–5.2 cm in OpenSim's
own Rajagopal model (checked: our fit agrees to < 0.1 cm; gait2392 gives 0.1–5.2 cm).
"""

from __future__ import annotations

import numpy as np
import pytest

from worker.engine.inverse import hip_forces
from worker.engine.inverse.readers import coordinates_mot_text
from worker.engine.inverse.scaled import scaled_model
from worker.engine.inverse.synthetic import _com_ahead_of_ankle_m, sit_to_stand

HEIGHT_M, MASS_KG = 1.72, 91.3


def _run(tmp_path, rise_s: float):
    model, feet = scaled_model(HEIGHT_M, MASS_KG)
    path = tmp_path / f"sts_{rise_s}.mot"
    path.write_text(coordinates_mot_text(sit_to_stand(model, feet, rise_s=rise_s)))
    return hip_forces(path, height_m=HEIGHT_M, mass_kg=MASS_KG)


@pytest.fixture(scope="module")
def sts(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("sts"), 1.2)


def test_feet_stay_in_contact_and_carry_body_weight_when_standing(sts):
    assert sts.support.all()
    standing = sts.time_s > 1.4
    total = sts.grf_force_N["r"][standing, 1] + sts.grf_force_N["l"][standing, 1]
    np.testing.assert_allclose(total, MASS_KG * 9.80665, rtol=0.01)


def test_centre_of_pressure_stays_inside_the_feet(sts):
    """Balance: the estimated CoP lies within each foot's heel-toe span on every frame and the
    double-support QP converges everywhere (it failed on 32 frames before the CoM condition)."""
    _, feet = scaled_model(HEIGHT_M, MASS_KG)
    foot = feet["r"]
    assert not any("did not converge" in note for note in sts.notes)
    ankle_x = sts.grf_cop_m["r"][-1, 0]  # standing still: CoM and CoP over the ankle (< 2 mm)
    cop = sts.grf_cop_m["r"][:, 0] - ankle_x
    assert (cop > foot.heel_m[0] - 1e-3).all() and (cop < foot.toe_m[0] + 1e-3).all()


def test_uniform_profile_would_need_a_cop_behind_the_heel(tmp_path, sts):
    """Why the trunk lean is solved for: with every joint on one profile the centre of mass swings
    back and forth mid-rise and the QP cannot keep the CoP inside the feet (32 of 170 frames);
    the balanced motion moves the centre of mass monotonically from seat-off to standing."""
    model, feet = scaled_model(HEIGHT_M, MASS_KG)
    uniform = sit_to_stand(model, feet, keep_com_over_feet=False)
    path = tmp_path / "uniform.mot"
    path.write_text(coordinates_mot_text(uniform))
    result = hip_forces(path, height_m=HEIGHT_M, mass_kg=MASS_KG)
    assert any("did not converge" in note for note in result.notes)
    heel = result.grf_cop_m["r"][-1, 0] + feet["r"].heel_m[0]
    assert result.grf_cop_m["r"][:, 0].min() < heel - 0.03
    com = _com_ahead_of_ankle_m(model, sit_to_stand(model, feet).coordinates)
    assert (np.diff(com) <= 1e-6).all() and com[0] == pytest.approx(0.020, abs=0.003)


def test_hip_force_peaks_near_seat_off_and_falls_when_standing(sts):
    bw = sts.hip_force_magnitude_bw
    assert sts.time_s[np.argmax(bw)] < 0.4
    assert bw[0] > 1.5
    assert bw[sts.time_s > 1.4].max() < 0.6
    assert sts.hip_moment_Nm[0, 0] < 0  # extension moment at seat-off


def test_slower_rise_lowers_the_peak(tmp_path, sts):
    slow = _run(tmp_path, 2.0)
    assert slow.hip_force_magnitude_bw.max() < sts.hip_force_magnitude_bw.max()


@pytest.mark.xfail(strict=True, reason="measured 3.42 BW at seat-off (hip-only balance 3.23 BW), static "
                   "posture at 100° hip flexion where OpenSim's own extensor moment arms are 2.8–5.2 cm")  # fmt: skip
def test_seat_off_force_in_orthoload_range(sts):
    assert 1.5 <= sts.hip_force_magnitude_bw[0] <= 2.5
