"""A predicted hip contact force set against what instrumented hip implants measure in vivo.

The predictive model (thesis: *Predictive Dynamic Simulation of Human Movement Following Hip and
Knee Replacement*, PhD thesis, §4.4) can predict loads no patient has been measured to carry; such a
load is flagged, with the source of the range, rather than shown as a fact.

The range is the spread of the peak resultant forces of the OrthoLoad "Hip III" patients (Bergmann
et al. 2016, "Standardized loads acting in hip implants", PLoS One 11:e0155612) in standing up,
level walking and one-legged stance: the lowest and highest patient peak over those activities, in
body weights (BW). ``tests/engine/predictive/test_predict_plausibility.py`` derives it from the data
(``../shared/data/orthoload-hip-peaks``).
"""

from __future__ import annotations

from dataclasses import dataclass

#: lowest and highest peak resultant hip contact force of the OrthoLoad patients, BW
IN_VIVO_HIP_PEAK_RANGE_BW = (1.72, 3.90)
IN_VIVO_HIP_PEAK_SOURCE = ("Bergmann et al. 2016, Standardized loads acting in hip implants, PLoS One "
                           "11:e0155612 (OrthoLoad, 10 patients with instrumented hip implants: standing up, "
                           "level walking, one-legged stance)")


@dataclass(frozen=True)
class HipLoadCheck:
    """A predicted peak hip contact force (BW) and whether it lies in the measured range."""

    peak_bw: float
    range_bw: tuple[float, float] = IN_VIVO_HIP_PEAK_RANGE_BW
    source: str = IN_VIVO_HIP_PEAK_SOURCE

    @property
    def above_measured(self) -> bool:
        return self.peak_bw > self.range_bw[1]

    def limitation(self, activity_label: str, recorded: bool = False) -> str | None:
        """A sentence for the surgeon (page and report) when the peak exceeds the measured range;
        None when it does not. ``recorded``: the load was computed from a recorded motion, not predicted."""
        if not self.above_measured:
            return None
        low, high = self.range_bw
        what = f"peak hip load computed from the recorded {activity_label}" if recorded else \
            f"predicted peak hip load of the {activity_label}"
        return (f"The {what} ({self.peak_bw:.1f} × body weight) is "
                f"above what instrumented hip implants have measured in daily activities ({low:.1f}–{high:.1f} × "
                f"body weight; {self.source}). Read it as a limitation of the model, not as this patient's "
                "load.")

    def to_json(self) -> dict:
        low, high = self.range_bw
        return {"peak_bw": self.peak_bw, "in_vivo_range_bw": [low, high], "above_measured": self.above_measured,
                "source": self.source}


#: how the surgeon-facing sentence names each activity of the engine
ACTIVITY_LABELS = {"sit_to_stand": "sit-to-stand", "stoop": "stoop"}


def hip_load_limitation(activity: str, peak_bw: float) -> str | None:
    """The limitation sentence for a predicted motion (``activity`` as in ``Solution.activity``,
    ``peak_bw`` its ``peak_hip_contact_force_bw``), or None when the load is within the range."""
    return HipLoadCheck(peak_bw).limitation(ACTIVITY_LABELS.get(activity, activity.replace("_", "-")))


@dataclass(frozen=True)
class MotionComparison:
    """How the model's predicted healthy motion of an activity compares with measured motions of a
    person: the predicted rise for the recorded subject's size against each of the subject's
    recorded rises, both time-normalised over the rise (``tools/inverse/sts_validation.py``,
    docs/validation.md "Predicted healthy sit-to-stand vs the five recorded rises"). Angles in
    degrees, times in seconds; ranges are (lowest, highest) over the recorded rises.
    ``tests/engine/predictive/test_motion_comparison.py`` recomputes every figure from the data."""

    measured: str
    height_m: float
    mass_kg: float
    rises: int
    predicted_peak_hip_flexion_deg: float
    measured_peak_hip_flexion_deg: tuple[float, float]
    predicted_duration_s: float
    measured_duration_s: tuple[float, float]
    hip_rms_deg: tuple[float, float]
    knee_rms_deg: tuple[float, float]

    def sentence(self) -> str:
        """The comparison in words, for the plan page and the report."""
        (f0, f1), (d0, d1) = self.measured_peak_hip_flexion_deg, self.measured_duration_s
        return (f"Predicted against measured motion: for a healthy adult of {self.height_m:.2f} m and "
                f"{self.mass_kg:.0f} kg the model's rise peaks at {self.predicted_peak_hip_flexion_deg:.0f}° hip "
                f"flexion where {self.rises} recorded rises of that adult peak at {f0:.0f}–{f1:.0f}°, and it takes "
                f"{self.predicted_duration_s:.1f} s where they take {d0:.1f}–{d1:.1f} s; over the rise the hip "
                f"and knee angles differ by {self.hip_rms_deg[0]:.0f}–{self.hip_rms_deg[1]:.0f}° and "
                f"{self.knee_rms_deg[0]:.0f}–{self.knee_rms_deg[1]:.0f}° RMS ({self.measured}). Read the "
                "predicted joint angles and timing as approximate.")


#: per predicted activity: its comparison with measured motion (measured 2026-12-25,
#: ``tools/inverse/sts_validation.py``)
MOTION_COMPARISONS = {
    "sit_to_stand": MotionComparison(
        measured="OpenCap, smartphone video and OpenSim inverse kinematics; Uhlrich et al. 2023, PLoS Comput "
                 "Biol 19:e1011462",
        height_m=1.86, mass_kg=79.4, rises=5, predicted_peak_hip_flexion_deg=80.0,
        measured_peak_hip_flexion_deg=(83.1, 86.8), predicted_duration_s=2.31, measured_duration_s=(0.82, 0.94),
        hip_rms_deg=(19.8, 23.9), knee_rms_deg=(23.2, 29.0)),
}
#: per predicted activity without a measured motion to compare with: what the surgeon is told
NOT_COMPARED = {
    "stoop": "Predicted against measured motion: no recorded stoop of a person was available to compare this "
             "predicted motion with; only its hip load is checked, against in vivo measurements.",
}


def motion_comparison(activity: str) -> str | None:
    """The sentence comparing a predicted ``activity`` (as ``Solution.activity``) with measured
    motion; None for an activity the engine has no statement for."""
    comparison = MOTION_COMPARISONS.get(activity)
    return comparison.sentence() if comparison is not None else NOT_COMPARED.get(activity)
