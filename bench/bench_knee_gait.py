"""JW's gait, Knee Grand Challenge scoring: ``knee.gc_jw.*``.

``gait_validation.validate_gait("dm")``: static optimisation of JW's 44 muscles on his own net joint
loads, the 12-DoF knee on the six cycles, ligament slack lengths calibrated by eq. 5.10 on og1–og3;
the figures are the means over the validation cycles og4, og5, og7 of the RMS error (N) and R²
(squared Pearson r) of the predicted against the measured medial and lateral contact forces. Goal
(docs/validation.md): RMS <= 150 N, R² >= 0.9 medial / >= 0.8 lateral; the Grand Challenge winners had
229–312 N / 238–326 N and R² 0.91 / 0.70 at best (Kinney et al. 2013). ``knee.gc_jw.run_s``: wall
clock of the whole call (reading the data, SO, calibration, six cycles), one run (it takes minutes),
one core. Needs ../shared/data.
"""

from __future__ import annotations

import time


def run() -> list[tuple[str, float, str]]:
    from engine.knee.gait_validation import validate_gait

    started = time.perf_counter()
    result = validate_gait("dm")
    elapsed = time.perf_counter() - started
    scores = result.validation_scores()
    calibration = result.calibration
    converged = all(c.frames.all_converged for c in result.cycles)
    print(f"knee.gc_jw: all 12-DoF frames converged: {converged}; calibration {calibration.message!r}, "
          f"{calibration.evaluations} solves, RMS {calibration.rms_before_N:.0f} -> {calibration.rms_after_N:.0f} N")
    for c in result.cycles:
        s = c.scores()
        print(f"  {c.cycle} {c.role:11s} RMS medial {s['rms_medial_N']:6.1f} N lateral {s['rms_lateral_N']:6.1f} N  "
              f"R2 medial {s['r2_medial']:.3f} lateral {s['r2_lateral']:.3f}")
    return [
        ("knee.gc_jw.rms_medial_N", scores["rms_medial_N"], "N"),
        ("knee.gc_jw.rms_lateral_N", scores["rms_lateral_N"], "N"),
        ("knee.gc_jw.r2_medial", scores["r2_medial"], "1"),
        ("knee.gc_jw.r2_lateral", scores["r2_lateral"], "1"),
        ("knee.gc_jw.run_s", elapsed, "s"),
    ]
