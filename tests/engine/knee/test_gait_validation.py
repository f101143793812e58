"""JW's gait validation (issue 22 item 1): the reader, the loads handed to the 12-DoF knee, and the
scores reached against JW's measured compartment forces as a regression floor.

Needs ../shared/data (JW's gait data set and DM.osim's strengths): without them these tests FAIL.
The floors are the values reached (docs/validation.md, "Knee: JW's gait, predicted against measured
contact forces"), not the goal of issue 22 (RMS <= 150 N, R² >= 0.9 medial / 0.8 lateral), which
the lateral R² does not reach.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from engine.cli import main
from engine.knee.dm_model import load_dm_model
from engine.knee.equilibrium import solve_frames
from engine.knee.gait_validation import (
    DM_OSIM,
    SO_COORDINATES,
    CycleResult,
    _moment_from_generalised,
    dm_strengths_N,
    gait_loads,
    gait_model,
    load_calibrated_ligaments,
    phase_residuals,
    static_optimisation,
)
from engine.knee.implant import default_implant
from engine.knee.jw_gait import CYCLES, JW_DATA_DIR, JWDataError, read_cycle
from engine.knee.ligaments import load_ligaments

#: peaks of |Fy| per cycle (N) as the data set's README states them
README_PEAKS_N = {"og1": (1076, 597), "og2": (1023, 647), "og3": (1007, 584), "og4": (936, 668),
                  "og5": (1045, 584), "og7": (973, 815)}


@pytest.fixture(scope="module")
def dm():
    if not JW_DATA_DIR.is_dir() or not DM_OSIM.is_file():
        pytest.fail(f"shared data missing: {JW_DATA_DIR} and {DM_OSIM} are needed")
    return load_dm_model()


@pytest.fixture(scope="module")
def og5(dm):
    return read_cycle("og5")


def test_reads_the_six_cycles(dm):
    for name in CYCLES:
        c = read_cycle(name)
        assert c.n_frames == 101 and len(c.muscles) == 44
        medial, lateral = README_PEAKS_N[name]
        # the loads are resampled onto the inverse dynamics' grid (10 ms): peaks within 2 %
        assert c.measured_medial_axial_N.max() == pytest.approx(medial, rel=0.02)
        assert c.measured_lateral_axial_N.max() == pytest.approx(lateral, rel=0.02)
        assert np.all(c.measured_medial_N >= c.measured_medial_axial_N - 1e-9)
        assert 55 < c.knee_flexion_deg.max() < 75 and c.knee_flexion_deg.min() < 5  # a gait cycle's swing


def test_missing_data_is_an_error(tmp_path):
    with pytest.raises(JWDataError):
        read_cycle("og1", tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(JWDataError):
        read_cycle("og1", tmp_path / "empty")
    with pytest.raises(ValueError):
        read_cycle("og6")


def test_static_optimisation_balances_the_net_loads(og5):
    strengths = dm_strengths_N(og5.muscles)
    so = static_optimisation(og5, strengths)
    forces = so.muscle_forces_N
    assert np.all(forces >= -1e-9) and np.all(forces <= strengths * (1 + 1e-6))
    for k, name in enumerate(SO_COORDINATES):
        produced = np.sum(og5.moment_arms[name] * forces, axis=1)
        np.testing.assert_allclose(produced, og5.net_load[name], atol=0.05)  # N m, no reserves needed
    assert np.abs(so.reserve_torques_Nm).max() < 0.05


def test_femur_load_is_the_net_load_less_the_shank_muscles(dm, og5):
    model = gait_model(dm, default_implant(), load_ligaments("dm", dm=dm))
    gait = gait_loads(og5, model, dm_strengths_N(og5.muscles))
    loads = gait.loads
    shank = np.array([m not in ("recfem", "vasmed", "vasint", "vaslat") for m in og5.muscles])
    expected_ty = og5.net_load["knee_ty"] - np.sum(og5.moment_arms["knee_ty"][:, shank] * gait.muscle_force_N[:, shank], 1)
    np.testing.assert_allclose(loads.femur_force_N[:, 1], -expected_ty)
    # stance (measured total above 1 BW): the load presses the femur onto the tibia
    weight = 66.7 * 9.80665
    stance = og5.measured_medial_N + og5.measured_lateral_N > weight
    assert np.all(loads.femur_force_N[stance, 1] < 0)
    # the moment's components on knee_r's axes are the generalised forces (DM's signs)
    g = np.array([[3.0, -20.0, 5.0], [-1.0, 2.0, 0.5]])
    flex = np.radians([10.0, 60.0])
    m = _moment_from_generalised(model, flex, g)
    q = np.tile(model.initial_knee_q, (2, 1))
    q[:, model.flex_index] = flex
    _, _, axes = model.knee_joint.pose(q)
    np.testing.assert_allclose(np.stack([np.einsum("ni,ni->n", m, a) for a in axes], 1), g, atol=1e-9)
    # the rectus femoris's reaction acts on the femur (its pull on the patella is external to the knee)
    assert model.muscles["recfem_r"].reaction_on_b


def _scores(dm, ligaments, name):
    cycle = read_cycle(name)
    model = gait_model(dm, default_implant(), ligaments)
    gait = gait_loads(cycle, model, dm_strengths_N(cycle.muscles))
    frames = solve_frames(gait.loads, model)
    return CycleResult(name, "validation", gait, frames)


# the values reached (docs/validation.md: og5 nominal 86.2 / 117.6 N, R² 0.950 / 0.526; calibrated
# og4 62.6 / 100.5 N, 0.972 / 0.824; og7 125.1 / 114.9 N, 0.943 / 0.764), each with 3 N / 0.01 margin;
# the goal (RMS <= 150 N, R² >= 0.9 / 0.8) is not met by the lateral R² of og5 and og7
FLOORS_NOMINAL = {"og5": {"rms_medial_N": 89.2, "rms_lateral_N": 120.6, "r2_medial": 0.940, "r2_lateral": 0.516}}
VALIDATION_CYCLES = ("og4", "og5", "og7")
FLOORS_CALIBRATED = {"og4": {"rms_medial_N": 65.7, "rms_lateral_N": 103.5, "r2_medial": 0.961, "r2_lateral": 0.813},
                     "og7": {"rms_medial_N": 128.2, "rms_lateral_N": 118.0, "r2_medial": 0.933, "r2_lateral": 0.753}}


def test_nominal_dm_ligaments_og5_floor(dm):
    result = _scores(dm, load_ligaments("dm", dm=dm), "og5")
    assert result.frames.all_converged
    s, floor = result.scores(), FLOORS_NOMINAL["og5"]
    assert s["rms_medial_N"] <= floor["rms_medial_N"] and s["rms_lateral_N"] <= floor["rms_lateral_N"]
    assert s["r2_medial"] >= floor["r2_medial"] and s["r2_lateral"] >= floor["r2_lateral"]


@pytest.fixture(scope="module")
def calibrated_validation(dm):
    """The validation cycles (og4, og5, og7) with the shipped ligaments calibrated on og1-og3."""
    ligaments = load_calibrated_ligaments("jw_calibrated", dm=dm)
    return {name: _scores(dm, ligaments, name) for name in VALIDATION_CYCLES}


@pytest.mark.parametrize("name", sorted(FLOORS_CALIBRATED))
def test_calibrated_ligaments_validation_floor(calibrated_validation, name):
    result = calibrated_validation[name]
    assert result.frames.all_converged
    s, floor = result.scores(), FLOORS_CALIBRATED[name]
    assert s["rms_medial_N"] <= floor["rms_medial_N"] and s["rms_lateral_N"] <= floor["rms_lateral_N"]
    assert s["r2_medial"] >= floor["r2_medial"] and s["r2_lateral"] >= floor["r2_lateral"]


def test_stated_gait_validation_is_measured(calibrated_validation):
    """What the page and the PDF state (engine.knee.validation_statements): the mean over the three
    validation cycles of the RMS errors and R² of the compartment forces, and of the RMS of the A/P
    translation and I/E rotation against JW's fluoroscopy, each to the digit it prints (these solves
    do not vary from run to run: no co-simulation loop)."""
    from engine.knee import validation_statements as stated
    from engine.knee.gait_validation import GRAND_CHALLENGE, secondary_scores

    results = [calibrated_validation[name] for name in VALIDATION_CYCLES]
    assert all(r.frames.all_converged for r in results)
    scores = [r.scores() for r in results]
    mean = {k: float(np.mean([s[k] for s in scores])) for k in scores[0]}
    assert mean["rms_medial_N"] == pytest.approx(stated.GAIT_RMS_MEDIAL_N, abs=0.5)
    assert mean["rms_lateral_N"] == pytest.approx(stated.GAIT_RMS_LATERAL_N, abs=0.5)
    assert mean["r2_medial"] == pytest.approx(stated.GAIT_R2_MEDIAL, abs=0.005)
    assert mean["r2_lateral"] == pytest.approx(stated.GAIT_R2_LATERAL, abs=0.005)
    secondary = [secondary_scores(r.gait.cycle, r.frames) for r in results]
    assert np.mean([s["ap_translation_mm"]["rms"] for s in secondary]) == pytest.approx(
        stated.FLUOROSCOPY_AP_RMS_MM, abs=0.05)
    assert np.mean([s["ie_rotation_deg"]["rms"] for s in secondary]) == pytest.approx(
        stated.FLUOROSCOPY_IE_RMS_DEG, abs=0.05)
    assert GRAND_CHALLENGE is stated.GRAND_CHALLENGE


@pytest.mark.xfail(strict=True, reason="issue 22 goal: validation-mean lateral R² >= 0.8; measured 0.743 "
                   "(docs/validation.md: the loading-response lateral peak)")
def test_validation_lateral_r2_meets_the_goal(calibrated_validation):
    from engine.knee.gait_validation import GOAL_R2_LATERAL

    r2 = np.mean([calibrated_validation[name].scores()["r2_lateral"] for name in VALIDATION_CYCLES])
    assert r2 >= GOAL_R2_LATERAL


def test_phase_residuals_locate_an_error():
    t = np.linspace(0, 1, 101)
    measured = 400 + 300 * np.sin(np.pi * t / 0.62) * (t < 0.62)
    predicted = measured.copy()
    predicted[(t >= 0.02) & (t < 0.10)] += 200.0  # an error in the loading response only
    out = phase_residuals(predicted, measured)
    lr = out["phases"]["loading_response"]
    assert lr["share_of_ss_res"] == pytest.approx(1.0) and lr["mean_N"] > 100
    assert lr["r2_if_exact"] == pytest.approx(1.0) and out["r2"] < 0.9
    assert out["phases"]["mid_stance"]["share_of_ss_res"] == 0.0
    assert sum(p["share_of_ss_res"] for p in out["phases"].values()) == pytest.approx(1.0)
    assert out["first_peak"]["predicted_fraction"] < 0.12 < out["first_peak"]["measured_fraction"]


def test_lateral_error_lies_in_the_loading_response(calibrated_validation):
    """docs/validation.md (2026-12-25): in every validation cycle the loading response (0–12 % of the
    cycle) holds the largest share of the lateral squared residual, the model's first lateral peak
    comes there (measured: at ~30 %), and predicting that phase exactly would lift the lateral R²
    over the goal's 0.8 in every validation cycle."""
    for name in VALIDATION_CYCLES:
        result = calibrated_validation[name]
        out = phase_residuals(result.lateral_N, result.gait.cycle.measured_lateral_N)
        shares = {k: v["share_of_ss_res"] for k, v in out["phases"].items()}
        assert max(shares, key=shares.get) == "loading_response", (name, shares)
        assert out["phases"]["loading_response"]["mean_N"] > 100  # too much on the lateral side
        assert out["first_peak"]["predicted_fraction"] < 0.12 and out["first_peak"]["measured_fraction"] > 0.25
        assert out["phases"]["loading_response"]["r2_if_exact"] > 0.8


def test_so_with_the_knee_adduction_moment_balances_it(og5):
    strengths = dm_strengths_N(og5.muscles)
    coordinates = SO_COORDINATES + ("knee_adduction",)
    so = static_optimisation(og5, strengths, coordinates=coordinates)
    produced = np.sum(og5.moment_arms["knee_adduction"] * so.muscle_forces_N, axis=1)
    np.testing.assert_allclose(produced, og5.net_load["knee_adduction"], atol=0.05)
    assert np.abs(so.reserve_torques_Nm).max() < 0.05
    with pytest.raises(ValueError):
        static_optimisation(og5, strengths, coordinates=("knee_nothing",))


def test_calibrated_set_is_within_eq_5_10_bounds(dm):
    nominal = load_ligaments("dm", dm=dm)
    calibrated = load_calibrated_ligaments("jw_calibrated", dm=dm)
    ratio = np.asarray(calibrated.slack_length_m) / np.asarray(nominal.slack_length_m)
    assert np.all(np.abs(ratio - 1) <= 0.1 + 1e-9)
    assert np.any(np.abs(ratio - 1) > 1e-3)  # the calibration moved something
    with pytest.raises(ValueError):
        load_calibrated_ligaments("nobody")


def test_cli_validate_gait_json(dm, tmp_path):
    out = tmp_path / "gait.json"
    plot = tmp_path / "gait.png"
    code = main(["knee", "validate-gait", "--cycles", "og5", "--calibrate-on", "none", "--json", str(out),
                 "--plot", str(plot)])
    assert code == 0
    data = json.loads(out.read_text())
    assert data["calibration"] is None and data["ligaments"] == "dm"
    (cycle,) = data["cycles"]
    assert cycle["cycle"] == "og5" and cycle["role"] == "validation"
    for key in ("time_s", "medial_N", "lateral_N", "measured_medial_N", "measured_lateral_N"):
        assert len(cycle[key]) == 101
    for key in ("rms_medial_N", "rms_lateral_N", "r2_medial", "r2_lateral"):
        assert np.isfinite(cycle[key])
    assert {"ap_translation_mm", "ml_translation_mm", "ie_rotation_deg", "aa_rotation_deg"} == set(cycle["secondary"])
    assert len(cycle["axial"]["medial_N"]) == 101 and np.isfinite(cycle["axial"]["r2_lateral"])
    assert cycle["secondary"]["ml_translation_mm"]["measured"] is False  # JW's knee_tz is locked
    assert set(data["goal_met"]) == {"rms_medial", "rms_lateral", "r2_medial", "r2_lateral"}
    assert plot.stat().st_size > 1000
    assert main(["knee", "validate-gait", "--cycles", "og6", "--json", str(out)]) == 2
