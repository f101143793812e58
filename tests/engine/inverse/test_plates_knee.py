"""The 12-DoF knee on a recorded sit-to-stand with MEASURED plates (OpenCap LabValidation subject 4,
STS1; ``engine.knee.recorded``): the loads from the whole-body inverse dynamics, the loop's
convergence, and the tibiofemoral force of the five rises against Kutzner 2010's instrumented knees
standing up. Needs ``../shared/data``: fails when it is missing. Figures: docs/validation.md, "The
knee on the measured-plate rises" (``tools/inverse/plates_validation.py --knee`` prints them)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from engine.knee.validation_statements import KUTZNER_STANDING_UP_BW, RECORDED_RISE_PEAK_FORCE_BW

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tools" / "inverse"))
import plates_validation  # noqa: E402


@pytest.fixture(scope="module")
def knees(plates_dir):
    assert plates_validation.DATA == plates_dir, "the tool reads the same shared data"
    return {side: plates_validation.knee_rises("STS1", side) for side in ("right", "left")}


def test_the_recorded_loop_converges_on_every_frame(knees):
    for side, knee in knees.items():
        assert knee.result.status == "converged", side
        assert np.all(knee.result.frames.converged), side


def test_the_planar_knee_moment_is_the_whole_body_inverse_dynamics_one(knees):
    """The sagittal moment the thigh applies to the shank (what the knee muscles balance) against the
    generalised force of the model's own knee coordinate (whose axis and coupled translations differ
    a little from the planar z): within 5 % of the peak extension moment (measured 3.4 / 3.2 %)."""
    for side, knee in knees.items():
        d = knee.knee_flexion_moment_Nm - knee.generalised_knee_force_Nm
        peak = -knee.knee_flexion_moment_Nm.min()
        assert 0.9 < peak / knee.result.body.mass_kg < 1.3, side  # N·m/kg of a vigorous rise (measured 1.07 / 1.16)
        assert np.sqrt(np.mean(d**2)) <= 0.05 * peak, side


def test_the_peaks_come_just_after_seat_off_in_deep_flexion(knees):
    for side, knee in knees.items():
        assert len(knee.rises) == 5, side
        for t_off, _, t_peak, flexion in knee.rises:
            assert 0.0 <= t_peak - t_off <= 0.2, (side, t_off)
            assert 85 <= flexion <= 100, (side, t_off)


def test_stated_recorded_rise_figures_are_measured(knees):
    """The figures the knee page and the PDF state (``validation_statements``), and their distance to
    Kutzner 2010's mean standing-up peak of instrumented knees (2.46 BW): every rise 14–28 % above it
    (15–28 % before the co-simulation's standing balance, 2026-12-25)."""
    peaks = np.array([p for knee in knees.values() for _, p, _, _ in knee.rises])
    assert (round(peaks.min(), 2), round(peaks.max(), 2)) == RECORDED_RISE_PEAK_FORCE_BW
    above = peaks / KUTZNER_STANDING_UP_BW - 1
    assert 0.14 <= above.min() and above.max() <= 0.29
