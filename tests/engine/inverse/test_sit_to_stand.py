"""Synthetic sit-to-stand (seat-off → standing) through the whole pipeline, estimated GRFs.

Measured for a 1.72 m, 91.3 kg patient (the OrthoLoad cohort means of thesis §3.3.4), rise
1.2 s: 3.2 BW at seat-off, peak 4.5 BW 0.15 s later, 0.30 BW standing. OrthoLoad reports
roughly 1.5–2.5 BW: the seat-off value is above that range (see the xfail test).
"""

from __future__ import annotations

import numpy as np
import pytest

from worker.engine.inverse import hip_forces
from worker.engine.inverse.readers import coordinates_mot_text
from worker.engine.inverse.scaled import scaled_model
from worker.engine.inverse.synthetic import sit_to_stand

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


def test_hip_force_peaks_near_seat_off_and_falls_when_standing(sts):
    bw = sts.hip_force_magnitude_bw
    assert sts.time_s[np.argmax(bw)] < 0.4
    assert bw[0] > 1.5
    assert bw[sts.time_s > 1.4].max() < 0.6
    assert sts.hip_moment_Nm[0, 0] < 0  # extension moment at seat-off


def test_slower_rise_lowers_the_peak(tmp_path, sts):
    slow = _run(tmp_path, 2.0)
    assert slow.hip_force_magnitude_bw.max() < sts.hip_force_magnitude_bw.max()


@pytest.mark.xfail(strict=True, reason="measured 3.2 BW at seat-off: the fitted Rajagopal extensor moment "
                   "arms shrink to 2–3.5 cm at 100° hip flexion")  # fmt: skip
def test_seat_off_force_in_orthoload_range(sts):
    assert 1.5 <= sts.hip_force_magnitude_bw[0] <= 2.5
