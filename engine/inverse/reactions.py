"""What a recorded motion's hip forces rest on: the ground reactions (measured by force plates or
estimated from the motion) and how far each kind was validated, in words for the plan page and the
report (for a recorded motion, the page says which reactions were measured).

The figures are those of the measured-plate validation (OpenCap LabValidation subject 4, five
normal rises of STS1; docs/validation.md "Measured plates: OpenCap LabValidation subject 4"):
``tests/engine/inverse/test_plates_sit_to_stand.py`` recomputes each one from the data.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PlatesValidation:
    """Validation figures of one recorded subject's normal rises with measured plates. Percentages
    are (lowest, highest) over the rises' peaks; BW = body weight; cm over the frames after
    seat-off."""

    rises: int
    #: our peak hip force against OpenSim 4.6's (static optimisation + JointReaction) on the same data, %
    opensim_peak_error_pct_right: tuple[float, float]
    opensim_peak_error_pct_left: tuple[float, float]
    #: our estimate (no plates) against the plates: centre of pressure RMS (cm, right and left foot), the
    #: right hip's force RMS (BW)
    estimate_cop_rms_cm: tuple[float, float]
    estimate_hip_rms_bw: float
    #: the estimate's hip force over the measured one at each measured peak (right hip)
    estimate_peak_ratio: tuple[float, float]
    source: str = ("one healthy adult's recorded rises with a force plate under each foot (OpenCap LabValidation, "
                   "Uhlrich et al. 2023, PLoS Comput Biol 19:e1011462)")


#: measured 2026-12-25 (``tools/inverse/plates_validation.py``; glmax as its three bundles,
#: ``engine.muscles.RECORDED_UNIT_SET``; with the lumped glmax: right +3…+13 %, left +0…+2 %, 0.85 BW, 1.4–1.7×)
PLATES_VALIDATION = PlatesValidation(
    rises=5, opensim_peak_error_pct_right=(-2.0, 0.0), opensim_peak_error_pct_left=(-3.0, -2.0),
    estimate_cop_rms_cm=(5.9, 6.3), estimate_hip_rms_bw=0.74, estimate_peak_ratio=(1.4, 1.5))


def _span(pair: tuple[float, float], fmt: str = ".0f") -> str:
    low, high = pair
    return f"{low:{fmt}}–{high:{fmt}}" if f"{low:{fmt}}" != f"{high:{fmt}}" else f"{low:{fmt}}"


def _signed(value: float) -> str:
    text = f"{value:+.0f}".replace("-", "\u2212")
    return "0" if text in ("+0", "\u22120") else text


def _signed_span(pair: tuple[float, float]) -> str:
    """A signed range in words, "−2 to 0" (a hyphen between signed numbers would read as a minus)."""
    low, high = (_signed(v) for v in pair)
    return low if low == high else f"{low} to {high}"


def reactions_statement(grf_source: str, chair_estimated: bool = False,
                        validation: PlatesValidation = PLATES_VALIDATION) -> str:
    """Which ground reactions the hip forces of a recorded motion used and how well that kind was
    validated: ``grf_source`` "measured" (force plates, ``chair_estimated`` when seat-offs were
    found and the chair's share before them was estimated) or "estimated" (from the kinematics,
    ``engine/inverse/grf.py``)."""
    v = validation
    if grf_source == "measured":
        chair = (" While seated, the chair's share of the weight was estimated (the chair had no force plate); "
                 "after seat-off only the plates act." if chair_estimated else "")
        return (f"Ground reactions: measured with force plates.{chair} Validation: on {v.rises} rises of "
                f"{v.source}, these hip forces differed from those of OpenSim 4.6, an independent musculoskeletal "
                f"program, by {_signed_span(v.opensim_peak_error_pct_left)} % (left hip) and "
                f"{_signed_span(v.opensim_peak_error_pct_right)} % (right hip) at each rise's peak.")
    if grf_source == "estimated":
        return ("Ground reactions: estimated from the motion (no force plates were recorded). Validation: on "
                f"{v.rises} rises of {v.source}, the estimate placed the centre of pressure "
                f"{_span(v.estimate_cop_rms_cm, '.1f')} cm (RMS) from the plates' and its hip force was "
                f"{_span(v.estimate_peak_ratio, '.1f')} × the measured one at the peaks "
                f"({v.estimate_hip_rms_bw:.2f} × body weight RMS after seat-off): read this recording's "
                "peak hip forces as likely overestimates.")
    raise ValueError(f"unknown ground-reaction source {grf_source!r} (measured or estimated)")
