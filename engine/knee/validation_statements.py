"""What the knee page and the PDF state about the knee model as measured: each figure once, as a named
constant, and the sentences that print them (a leaf module, no imports: the API serves the sentences
from ``GET /api/v1/reference`` without loading the knee solvers; ``backend.reports`` prints them).

Each measured figure is checked against what the model gives now by the test that computes it
(docs/validation.md, "Knee co-simulation" and "Knee: JW's gait"):

- peak force, its flexion, the seat-off knee moment, rollback, shear, the standing moment, the
  medial share: ``tests/engine/knee/test_cosimulation.py::test_jw_stated_figures_are_measured``;
- RMS, R² and fluoroscopy of JW's gait: ``tests/engine/knee/test_gait_validation.py::
  test_stated_gait_validation_is_measured``;
- the per-millimetre stiffness of each side: ``tests/engine/knee/test_ligaments.py::
  test_per_millimetre_the_lateral_ligaments_are_the_stiffer_on_dms_attachments``;
- the knee on one adult's recorded rises with measured plates: ``tests/engine/inverse/test_plates_knee.py::
  test_stated_recorded_rise_figures_are_measured``;
- that the set calibrated on JW's gait settles in the co-simulated rise of a patient like his as DM's set
  does (measured 2026-12-25: 5 passes each): ``tests/engine/knee/test_cosimulation.py::
  test_jw_calibrated_co_simulation_converges_like_dm`` and ``::test_jw_calibrated_movement_converges``;
- how many of the thesis's stated directions hold: ``tests/engine/knee/test_knee_placement_directions.py::
  test_stated_count_of_directions_that_hold`` (with the strict xfails of the cases that do not).

The published ranges beside them are the literature's (cited in the sentences).
"""

from __future__ import annotations

# --- measured: the co-simulated sit-to-stand of a patient like the thesis's ---------------------------
#: the patient: height, mass, age
JW_HEIGHT_M, JW_MASS_KG, JW_AGE_YEARS = 1.68, 66.7, 88
#: peak total tibiofemoral force, body weights: DM's ligaments (the default), the thesis's bundles
PEAK_FORCE_DM_BW = 3.06
PEAK_FORCE_THESIS_BW = 2.62
#: the knee flexion at that peak (seat-off), degrees
PEAK_FORCE_FLEXION_DEG = 95
#: the predicted knee moment at seat-off, per leg, N·m per kg of body mass
SEAT_OFF_KNEE_MOMENT_NM_PER_KG = 1.10
#: posterior rollback of each compartment's centre of pressure from extension to the rise's deepest
#: flexion (DM's ligaments), mm, and that flexion, degrees
ROLLBACK_MEDIAL_MM = 11.5
ROLLBACK_LATERAL_MM = 19.5
ROLLBACK_FLEXION_DEG = 97
#: front-to-back shear over the axial force at the rise's peak (DM's ligaments)
SHEAR_TO_AXIAL_AT_PEAK = 0.20
#: flexion moment left unbalanced in quiet standing after the rise (DM's ligaments), N·m, once the quadriceps
#: balance it (the co-simulation's flexion balance), and the quadriceps' largest activation doing so, %
STANDING_UNBALANCED_MOMENT_NM = 0.1
STANDING_QUADRICEPS_ACTIVATION_PERCENT = 2
#: medial share of the tibiofemoral force near extension (knee < 10°): DM's ligaments, the thesis's bundles
MEDIAL_SHARE_EXTENDED_DM = (0.64, 0.72)
MEDIAL_SHARE_EXTENDED_THESIS = (0.53, 0.66)

# --- measured: JW's gait (three validation cycles, ligaments calibrated on three others) ---------------
GAIT_RMS_MEDIAL_N = 86
GAIT_RMS_LATERAL_N = 110
GAIT_R2_MEDIAL = 0.96
GAIT_R2_LATERAL = 0.74
#: secondary motion against JW's fluoroscopy: front-to-back translation and axial rotation RMS
FLUOROSCOPY_AP_RMS_MM = 4.9
FLUOROSCOPY_IE_RMS_DEG = 7.4

# --- measured: one adult's recorded rises with a force plate under each foot ----------------------------
#: peak total tibiofemoral force after each seat-off (OpenCap LabValidation subject 4, STS1, five rises,
#: right and left knee; DM implant and ligaments), body weights: lowest, highest
RECORDED_RISE_PEAK_FORCE_BW = (2.81, 3.14)

# --- measured: the implant, the ligaments, the thesis's sensitivity study -----------------------------
#: RMS residuals of the seven contact spheres fitted to DM's component meshes, mm
IMPLANT_SPHERE_RESIDUAL_MM = (0.46, 0.83)
#: the thesis's tibiofemoral bundles on DM's attachments, Σ k / l0 per side, N/mm
LATERAL_STIFFNESS_N_PER_MM = 136
MEDIAL_STIFFNESS_N_PER_MM = 127
#: the thesis's stated directions of the placement's effects, and how many hold with the default ligaments
DIRECTIONS_STATED = 40
DIRECTIONS_HOLD = 26

# --- published (cited in the sentences) ----------------------------------------------------------------
#: peak tibiofemoral force in chair rise with instrumented knees, BW (D'Lima 2007: 2.5)
CHAIR_RISE_PEAK_FORCE_BW = (1.8, 3.3)
DLIMA_CHAIR_RISE_PEAK_FORCE_BW = 2.5
#: knee moment of measured elderly rises, N·m/kg (Turcot 2012)
TURCOT_KNEE_MOMENT_NM_PER_KG = 0.72
#: the Knee Grand Challenge's best entries (Kinney 2013): RMS ranges, N, and the best R²
GRAND_CHALLENGE = {"rms_medial_N": (229.0, 312.0), "rms_lateral_N": (238.0, 326.0), "best_r2_medial": 0.91,
                   "best_r2_lateral": 0.70}
#: peak resultant tibiofemoral force standing up, instrumented knees (Kutzner 2010, n = 5), BW
KUTZNER_STANDING_UP_BW = 2.46
#: shear over axial force of instrumented knees: below this (Kutzner 2010: 0.1–0.2)
SHEAR_TO_AXIAL_MAX = 0.2
#: medial share measured at the peaks of the thesis's patient walking, %
JW_GAIT_MEDIAL_SHARE_PERCENT = (54, 63)


def _range(bounds: tuple[float, float], digits: int = 2) -> str:
    return f"{bounds[0]:.{digits}f}–{bounds[1]:.{digits}f}"


def _percent_range(fractions: tuple[float, float]) -> str:
    return f"{100 * fractions[0]:.0f}–{100 * fractions[1]:.0f}"


def _percent_above(value: float, reference: float) -> str:
    return f"{100 * (value / reference - 1):.0f}"


def sensitivity_note() -> str:
    """Where this model's sensitivity and the thesis's study disagree (the page's note, one of the PDF's)."""
    return (
        f"Where this model and the thesis's sensitivity study disagree: with the default ligaments "
        f"{DIRECTIONS_HOLD} of the thesis's {DIRECTIONS_STATED} stated directions hold. Moving the femoral component "
        "anteriorly or proximally, or the tibial component proximally, changes the load distribution the other way "
        "from the thesis, because on this implant's attachments the lateral ligaments are the stiffer per "
        f"millimetre ({LATERAL_STIFFNESS_N_PER_MM} against {MEDIAL_STIFFNESS_N_PER_MM} N/mm), although the "
        "thesis's medial ones are stiffer per unit strain; each condyle is one sphere, so femoral rotations act at "
        "every flexion angle; and the varus/valgus angle of a flexed knee also reads the femur's axial rotation. "
        "The sensitivity shown here is this model's, not the thesis's.")


def limitations() -> list[str]:
    """The knee model's limitations with the validation figures behind them, in the surgeon's words."""
    gc = GRAND_CHALLENGE
    low, high = CHAIR_RISE_PEAK_FORCE_BW
    return [
        ("Implant: seven contact spheres fitted to the components' meshes, as in the thesis: the Knee Grand Challenge "
        f"DM implant (RMS residuals {_range(IMPLANT_SPHERE_RESIDUAL_MM)} mm) unless the implant record holds "
        "uploaded meshes, whose fitted spheres and residuals the implant page lists. The model is a right knee; a "
        "left knee is its mirror image (medial, lateral, internal and abduction keep their anatomical meaning, so "
        "every index and displacement holds as it is); ligament attachments are DM's for either."),
        ("Ligaments: straight-line, tension-only springs as in the thesis (matching OpenSim 4.6's "
        "ligament model to 4e-12 N); attachments and slack lengths of the DM knee model, not of this patient. "
        "By default the DM model's ligaments at their nominal slack lengths; the patient's own measured knee "
        "forces, when given, calibrate them for the plan. The set calibrated on the measured knee forces of the "
        "thesis's patient walking can be chosen instead: its calibration is on gait, not on rising from a chair "
        "(a use across activities), and the figures stated here were measured with the DM model's ligaments."),
        ("Loads: a predicted sit-to-stand of a sagittal, symmetric model (thesis chapter 4) co-simulated with a "
        "knee model free in 12 directions (tibia and kneecap, 6 each), with the frontal-plane knee load of a "
        "symmetric stance added and the muscle tensions set so that this knee balances its flexion moment (in "
        "quiet standing too). For a "
        f"patient like the thesis's ({JW_HEIGHT_M:.2f} m, {JW_MASS_KG:.1f} kg, {JW_AGE_YEARS} years): peak "
        f"tibiofemoral force {PEAK_FORCE_DM_BW:.2f} body weights with the DM model's ligaments "
        f"({PEAK_FORCE_THESIS_BW:.2f} with the thesis's ligament bundles) at seat-off, {PEAK_FORCE_FLEXION_DEG}° "
        f"of flexion, within {low:.1f}–{high:.1f} body weights measured in chair rise with instrumented knees "
        f"(D'Lima 2007: {DLIMA_CHAIR_RISE_PEAK_FORCE_BW:.1f}). The predicted knee moment at seat-off, "
        f"{SEAT_OFF_KNEE_MOMENT_NM_PER_KG:.2f} N·m/kg, is above that of measured elderly rises "
        f"({TURCOT_KNEE_MOMENT_NM_PER_KG:.2f} N·m/kg, Turcot 2012)."),
        ("Checked against measurement: on the gait of the thesis's own patient (Knee Grand Challenge, six cycles, "
        "the DM model's ligaments calibrated on three: the selectable calibrated set), the predicted medial and "
        "lateral contact forces of the other three cycles "
        f"are within {GAIT_RMS_MEDIAL_N} N and {GAIT_RMS_LATERAL_N} N RMS of the instrumented implant's "
        f"(R² {GAIT_R2_MEDIAL:.2f} medial, {GAIT_R2_LATERAL:.2f} lateral; the best challenge entries: "
        f"{gc['rms_medial_N'][0]:.0f} N and {gc['rms_lateral_N'][0]:.0f} N, R² {gc['best_r2_medial']:.2f} and "
        f"{gc['best_r2_lateral']:.2f}, Kinney 2013). The knee's secondary motion does not match that patient's "
        f"fluoroscopy (front-to-back RMS {FLUOROSCOPY_AP_RMS_MM:.1f} mm, rotation {FLUOROSCOPY_IE_RMS_DEG:.1f}°). "
        "On one healthy adult's recorded rises from a chair with a force plate under each foot (OpenCap "
        "LabValidation), this knee model gives a peak tibiofemoral force of "
        f"{_range(RECORDED_RISE_PEAK_FORCE_BW)} body weights just after seat-off, "
        f"{_percent_above(RECORDED_RISE_PEAK_FORCE_BW[0], KUTZNER_STANDING_UP_BW)}–"
        f"{_percent_above(RECORDED_RISE_PEAK_FORCE_BW[1], KUTZNER_STANDING_UP_BW)} % above the mean of instrumented "
        f"knees standing up ({KUTZNER_STANDING_UP_BW:.2f} body weights, Kutzner 2010)."),
        ("Outside published in vivo ranges (flagged, not fixed): posterior rollback of the contact from extension "
        f"to {ROLLBACK_FLEXION_DEG}° is {ROLLBACK_MEDIAL_MM:.1f} mm medially and {ROLLBACK_LATERAL_MM:.1f} mm "
        "laterally, against 3–4 mm ± 3 mm in fluoroscopy of cruciate-retaining knees (Scott 2016); front-to-back "
        f"shear is {SHEAR_TO_AXIAL_AT_PEAK:.2f} of the axial force at the rise's peak (instrumented knees: below "
        f"0.1–{SHEAR_TO_AXIAL_MAX:.1f}, Kutzner 2010). Inside them: the medial share of the tibiofemoral force "
        f"near extension is {_percent_range(MEDIAL_SHARE_EXTENDED_DM)} % with the DM ligaments and "
        f"{_percent_range(MEDIAL_SHARE_EXTENDED_THESIS)} % with the thesis's bundles (their slack lengths "
        "re-referenced to the DM knee's geometry), against "
        f"{JW_GAIT_MEDIAL_SHARE_PERCENT[0]}–{JW_GAIT_MEDIAL_SHARE_PERCENT[1]} % measured at the peaks of the "
        "thesis's patient walking; in quiet standing the quadriceps, at up to "
        f"{STANDING_QUADRICEPS_ACTIVATION_PERCENT} % of their strength, balance the knee's flexion moment (to "
        f"{STANDING_UNBALANCED_MOMENT_NM} N·m)."),
        sensitivity_note(),
        ("The optimiser of the placement may stop at its iteration limit, or at a placement where an index is "
        "undefined (one side's ligaments all slack); the report says whether it converged and, if not, why. "
        "A planning aid, not a prescription: the surgeon remains responsible for the implant position."),
    ]
