"""Sit-to-stand with MEASURED plates under each foot (OpenCap LabValidation subject 4, scaled
Rajagopal model, marker-based IK): seat-off from the data, the chair's reaction estimated before
it, the feet alone after it; against OpenSim 4.6's own SO + JointReaction on the same model, motion
and loads, against OrthoLoad, and our ground-reaction estimate against the plates. Needs
``../shared/data``: fails when it is missing. Figures: docs/validation.md, "Hip inverse dynamics:
real sit-to-stand" (``tools/inverse/plates_validation.py`` prints them)."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from engine.inverse import HipForcesSettings, hip_forces
from engine.inverse.reactions import PLATES_VALIDATION

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tools" / "inverse"))
from plates_validation import WITHOUT_FLOOR, feet_setup_xml, grf_comparison, opensim_comparison  # noqa: E402

GOLDEN = Path(__file__).parent / "data" / "sts_plates"


@pytest.fixture(scope="module")
def orthoload_bw(orthoload_dir):
    with open(orthoload_dir / "orthoload_hip_peaks.csv") as f:
        return np.array([float(r["resultant_pBW"]) / 100 for r in csv.DictReader(f) if r["activity"] == "SU"])


def _run(plates_dir: Path, tmp: Path, trial: str, side: str = "right", measured: bool = True):
    """``arthroplan hip forces`` as a new user runs it: plate 1 → calcn_r, plate 2 → calcn_l."""
    kw = {}
    if measured:
        setup = tmp / f"{trial}_feet.xml"
        setup.write_text(feet_setup_xml(trial))
        kw = {"grf_mot": plates_dir / "ID" / f"{trial}_grf.mot", "grf_xml": setup}
    return hip_forces(plates_dir / "IK" / f"{trial}_ik.mot", HipForcesSettings(side=side),
                      model_osim=plates_dir / "Models" / "optimized_scale_and_markers.osim", **kw)  # fmt: skip


@pytest.fixture(scope="module")
def measured_run(plates_dir, tmp_path_factory):
    """``(trial, side) -> _run(...)`` with the plates, each computed once for the module."""
    cache: dict = {}

    def run(trial: str, side: str = "right"):
        if (trial, side) not in cache:
            cache[(trial, side)] = _run(plates_dir, tmp_path_factory.mktemp(f"{trial}_{side}"), trial, side)
        return cache[(trial, side)]

    return run


@pytest.fixture(scope="module")
def sts1(measured_run):
    return measured_run("STS1")


@pytest.fixture(scope="module")
def sts1_estimated(plates_dir, tmp_path_factory):
    return _run(plates_dir, tmp_path_factory.mktemp("sts1e"), "STS1", measured=False)


def test_seat_off_is_found_from_the_feet_and_the_pelvis(sts1):
    """Seat-off: the seat's share of the body's vertical force (pelvis residual with the plates)
    drops below 10 % BW; the feet then carry the weight (seated: 0–100 N) and the rise begins."""
    np.testing.assert_allclose(sts1.seat_off_s, [0.85, 3.53, 6.14, 8.75, 11.44], atol=0.03)
    feet = sts1.grf_force_N["r"][:, 1] + sts1.grf_force_N["l"][:, 1]
    for t in sts1.seat_off_s:
        k = int(np.searchsorted(sts1.time_s, t))
        assert feet[k] > 0.9 * sts1.body_weight_N  # seated the feet carry 0–100 N
        assert feet[k - 20] < 0.6 * sts1.body_weight_N
        assert sts1.phase[k - 1] == "seated" and sts1.phase[k] == "rising"
    order = [p for k, p in enumerate(sts1.phase) if k == 0 or p != sts1.phase[k - 1]]
    assert order[:5] == ["seated", "rising", "standing", "sitting", "seated"]


def test_before_seat_off_the_seat_carries_the_residual_after_it_only_the_plates(sts1):
    seated = sts1.phase == "seated"
    seat = sts1.seat_force_N["r"] + sts1.seat_force_N["l"]
    assert np.median(seat[seated, 1]) > 0.7 * sts1.body_weight_N
    assert not seat[~seated].any()
    residual = np.abs(sts1.pelvis_residuals["pelvis_ty"])
    rising = sts1.phase == "rising"
    assert np.median(residual[seated]) < 0.05 * sts1.body_weight_N  # the seat took it
    assert np.percentile(residual[rising], 95) < 0.15 * sts1.body_weight_N  # model vs measured mass: 2.6 kg


def test_the_shipped_setup_with_every_plate_on_talus_r_is_flagged(plates_dir):
    result = hip_forces(plates_dir / "IK" / "STS1_ik.mot", grf_mot=plates_dir / "ID" / "STS1_grf.mot",
                        grf_xml=plates_dir / "ID" / "STS1_external_forces.xml",
                        model_osim=plates_dir / "Models" / "optimized_scale_and_markers.osim")  # fmt: skip
    assert any("is it assigned to the right body" in note and "talus_r" in note for note in result.notes)


def test_the_cli_prints_each_rise(plates_dir, tmp_path, capsys):
    from engine.cli import main

    setup = tmp_path / "feet.xml"
    setup.write_text(feet_setup_xml("STS1"))
    code = main(["hip", "forces", "--motion", str(plates_dir / "IK" / "STS1_ik.mot"),
                 "--grf", str(plates_dir / "ID" / "STS1_grf.mot"), "--grf-setup", str(setup),
                 "--model", str(plates_dir / "Models" / "optimized_scale_and_markers.osim"),
                 "--frames", str(tmp_path / "f.csv")])  # fmt: skip
    assert code == 0
    assert capsys.readouterr().out.count("seat-off at") == 5


def _golden(trial: str, suffix: str = "") -> dict:
    return json.loads((GOLDEN / f"opensim_{trial}{suffix}.json").read_text())



def test_against_opensim_static_optimisation_and_joint_reaction(sts1):
    """OpenSim 4.6 (all 80 wrapped muscles, exponent 3, no physiology; ``make_opensim_plates_sts_golden.py``)
    on the same model, motion, plates and seat, right hip: peaks −2…−0 % (4.25/4.27, 3.70/3.79,
    3.93/3.97, 3.30/3.37, 3.14/3.19 BW), RMS 0.52 BW over the rising frames (ours up to 1.4 BW below
    OpenSim's in the second half of the first rise), direction median 2.7°. With the thesis set's
    lumped glmax: +3…+13 % (4.81/4.27 …), RMS 0.42 BW, 2.0°."""
    c = opensim_comparison(sts1, _golden("STS1"))
    assert len(c["peak_error_pct"]) == 5
    assert -5.0 < min(c["peak_error_pct"]) and max(c["peak_error_pct"]) < 2.0
    # as the plan page and the report state it for measured plates (engine.inverse.reactions)
    assert (round(min(c["peak_error_pct"])), round(max(c["peak_error_pct"]))) == \
        PLATES_VALIDATION.opensim_peak_error_pct_right
    assert len(sts1.rise_peaks()) == PLATES_VALIDATION.rises
    assert c["rms_bw"] < 0.6
    assert c["median_angle_deg"] < 3.0


@pytest.mark.parametrize("trial", ["STS1", "STSweakLegs1", "STSAsym1"])
def test_the_right_hips_meet_the_opensim_peak_goal(measured_run, trial):
    """Right hips, glmax as its three bundles (``engine.muscles.RECORDED_UNIT_SET``): peaks −2…−0,
    −3…+2 and −6…−1 % of OpenSim's (the thesis set's lumped glmax: +3…+13, +12…+34, −1…+15 %);
    RMS over the rising frames 0.52, 0.49, 0.34 BW (goal ≤ 0.3 missed: the strict xfail below)."""
    c = opensim_comparison(measured_run(trial), _golden(trial))
    assert len(c["peak_error_pct"]) == 5
    assert np.abs(c["peak_error_pct"]).max() <= 10.0


@pytest.mark.parametrize("trial, rms_bw", [("STS1", 0.3), ("STSweakLegs1", 0.3), ("STSAsym1", 0.38)])
def test_the_left_hips_meet_the_opensim_peak_goal(measured_run, trial, rms_bw):
    """Left hips: peaks within −3…−0 % of OpenSim's in every trial; RMS over the rising frames 0.25,
    0.28 BW (goal ≤ 0.3 met) and 0.37 BW on the asymmetric rise (goal missed by 0.07 BW). With the
    thesis set's lumped glmax: +0…+3 %, RMS 0.26, 0.22 and 0.35 BW."""
    c = opensim_comparison(measured_run(trial, "left"), _golden(trial))
    assert len(c["peak_error_pct"]) == 5
    assert np.abs(c["peak_error_pct"]).max() <= 10.0
    if trial == "STS1":  # the normal rises, as the plan page and the report state them
        assert (round(min(c["peak_error_pct"])), round(max(c["peak_error_pct"]))) == \
            PLATES_VALIDATION.opensim_peak_error_pct_left
    assert c["rms_bw"] <= rms_bw


@pytest.mark.xfail(strict=True, reason="issue 23 goal against OpenSim's default set-up, measured on the right hip of "
                   "STS1 with glmax as its three bundles: peak errors −2…−0 % (goal met on every hip of every trial), "
                   "RMS 0.52 BW over the rising frames (STSweakLegs1 0.49, STSAsym1 0.34; left hips 0.25, 0.28, 0.37): "
                   "ours up to 1.4 BW below OpenSim's in the second half of each rise. Measured cause: OpenSim's SO "
                   "keeps every muscle at ≥ 1 % activation (the model's Millard minimum_activation 0.01); that floor's "
                   "small internal-rotation moment is balanced by biceps femoris + rectus femoris co-contraction and "
                   "raises OpenSim's hip force by 0.1–0.7 BW; without it the goal is met on every hip (next test). "
                   "With the lumped glmax peaks +3…+13 %, RMS 0.42 BW; docs/validation.md")
def test_against_opensim_goal_peak_10pct_rms_0_3_bw(sts1):
    c = opensim_comparison(sts1, _golden("STS1"))
    assert np.abs(c["peak_error_pct"]).max() <= 10.0
    assert c["rms_bw"] <= 0.3


@pytest.mark.parametrize("side", ["right", "left"])
@pytest.mark.parametrize("trial", ["STS1", "STSweakLegs1", "STSAsym1"])
def test_against_opensim_without_its_activation_floor_the_goal_is_met(measured_run, trial, side):
    """The issue-23 goal (peak within 10 %, RMS ≤ 0.3 BW over the rise) against OpenSim's SO with
    every muscle's activation bound at 0 instead of the model's 1 % floor, i.e. the same problem
    as ours (eq. 3.15): right hips RMS 0.16, 0.16, 0.18 BW (STS1, STSweakLegs1, STSAsym1; against
    OpenSim's default 0.52, 0.49, 0.34), peaks +1…+4, +3…+5, +1…+3 %; left hips 0.20, 0.10, 0.10 BW
    (default 0.25, 0.28, 0.37), +1…+2, +1…+3, +1…+3 %."""
    c = opensim_comparison(measured_run(trial, side), _golden(trial, WITHOUT_FLOOR))
    assert len(c["peak_error_pct"]) == 5
    assert np.abs(c["peak_error_pct"]).max() <= 10.0
    assert c["rms_bw"] <= 0.3
    assert c["median_angle_deg"] < 2.5


@pytest.mark.parametrize("trial", ["STS1", "STSweakLegs1", "STSAsym1"])
def test_opensims_activation_floor_raises_its_own_hip_force_after_seat_off(trial):
    """OpenSim against itself, right hip, frames both set-ups solved: its default 1 % activation
    floor adds 0.11–0.15 BW on every frame of the rise windows and on average 0.48, 0.49, 0.32 BW
    0.1–0.5 s after seat-off (STS1 by time after seat-off, 0–0.1 / 0.1–0.2 / 0.2–0.3 / 0.3–0.5 s:
    +0.14 / +0.60 / +0.63 / +0.36 BW; our deficit against the default there: −0.05 / −0.51 / −0.53 /
    −0.38 BW)."""
    floor, free = _golden(trial), _golden(trial, WITHOUT_FLOOR)
    assert free["min_activation"] == 0.0 and floor.get("min_activation") is None

    def by_time(g):
        failed = np.round(g["failed_time_s"], 2)
        return {t: f for t, f in zip(np.round(g["time_s"], 2), g["hip_r_on_femur_femur_N"]) if t not in failed}

    a, b = by_time(floor), by_time(free)
    common = sorted(set(a) & set(b))
    bw = floor["mass_kg"] * 9.81
    difference = np.array([np.linalg.norm(a[t]) - np.linalg.norm(b[t]) for t in common]) / bw
    offs = np.array(floor["seat_off_s"])
    after = np.array([t - offs[offs <= t + 1e-6].max() if (offs <= t + 1e-6).any() else -1.0 for t in common])
    late = (after >= 0.1) & (after < 0.5)
    assert len(common) > 150
    assert 0.2 < difference[late].mean() < 0.6
    assert difference.min() > 0.05  # the floor only adds force


def test_opensim_on_the_same_rises_is_above_orthoload_too(orthoload_bw):
    """The oracle, not our implementation, sets the level: OpenSim's own peaks after seat-off
    exceed OrthoLoad's standing-up maximum (3.90 BW) in the first rises of STS1."""
    golden = _golden("STS1")
    time = np.array(golden["time_s"])
    bw = np.linalg.norm(np.array(golden["hip_r_on_femur_femur_N"]), axis=1) / (golden["mass_kg"] * 9.80665)
    peaks = [bw[(time >= t) & (time < t + 0.5)].max() for t in golden["seat_off_s"]]
    assert np.median(peaks) > 1.25 * np.median(orthoload_bw)


def test_rise_peaks_and_the_hip_extension_moment_behind_them(sts1, orthoload_bw):
    """Every rise's peak follows seat-off within 0.1 s at 103–110° hip flexion with a hip
    extension moment of 0.8–1.0 N·m/kg (healthy normal rises: 0.52–0.71 N·m/kg, Inai et al. 2018,
    BioMed Eng OnLine 17:177, Table 2); the peaks (3.2–4.3 BW; 3.4–4.8 with the lumped glmax) are
    above OrthoLoad's median."""
    rises = sts1.rise_peaks()
    assert len(rises) == 5
    for t_off, peak, t_peak in rises:
        k = int(np.searchsorted(sts1.time_s, t_peak))
        assert 0.0 <= t_peak - t_off < 0.1
        assert 100.0 < sts1.hip_flexion_deg[k] < 112.0
        assert 0.8 < -sts1.hip_moment_Nm[k, 0] / sts1.mass_kg < 1.05
        assert np.median(orthoload_bw) < peak < 5.0


@pytest.mark.xfail(strict=True, reason="issue 23 goal, measured with the plates (STS1, right hip): 4.25, 3.72, "
                   "3.94, 3.31, 3.17 BW, median 3.72 = 2.0x OrthoLoad's (OrthoLoad 1.72–3.90, median 1.86; lumped glmax: "
                   "4.81, 4.10, 4.20, 3.48, 3.44, median 4.10): a healthy young adult rising with 104–110° "
                   "hip flexion at seat-off and 0.8–1.0 N·m/kg hip extension moment, vs hip-replacement patients; "
                   "OpenSim gives the same level on the same data (docs/validation.md)")
def test_every_rise_inside_orthoload_range_with_measured_plates(sts1, orthoload_bw):
    peaks = np.array([p for _, p, _ in sts1.rise_peaks()])
    assert ((peaks >= orthoload_bw.min()) & (peaks <= orthoload_bw.max())).all()
    assert abs(np.median(peaks) / np.median(orthoload_bw) - 1.0) <= 0.25


def test_our_ground_reaction_estimate_against_the_plates(sts1, sts1_estimated):
    """After seat-off (rising and standing frames of the plates' phases): the vertical force per foot
    meets the goal (measured 4.3 / 3.4 %BW RMS, right / left); centre of pressure 5.9 / 6.3 cm RMS,
    hip force from estimated vs measured reactions 0.74 BW RMS (0.85 with the lumped glmax)."""
    g = grf_comparison(sts1, sts1_estimated)
    assert max(g["vertical_rms_pctBW_r"], g["vertical_rms_pctBW_l"]) <= 10.0
    assert max(g["cop_rms_cm_r"], g["cop_rms_cm_l"]) < 7.0
    assert g["hip_rms_bw"] < 1.0
    # as the plan page and the report state them for estimated reactions (engine.inverse.reactions)
    assert (round(g["cop_rms_cm_r"], 1), round(g["cop_rms_cm_l"], 1)) == PLATES_VALIDATION.estimate_cop_rms_cm
    assert round(g["hip_rms_bw"], 2) == PLATES_VALIDATION.estimate_hip_rms_bw


@pytest.mark.xfail(strict=True, reason="issue 23 goal, measured (STS1): centre of pressure 5.9 / 6.3 cm RMS, hip "
                   "force from estimated vs measured reactions 0.74 BW RMS (the vertical forces meet theirs); the "
                   "cause: test_the_estimate_overshoots_the_plates_at_the_peaks, docs/validation.md")
def test_our_ground_reaction_estimate_goal(sts1, sts1_estimated):
    g = grf_comparison(sts1, sts1_estimated)
    assert max(g["cop_rms_cm_r"], g["cop_rms_cm_l"]) <= 3.0
    assert g["hip_rms_bw"] <= 0.3


def test_the_estimate_overshoots_the_plates_at_the_peaks(sts1, sts1_estimated):
    """Why the estimated rises (here and on the OpenCap trial) are high: at each measured peak the
    estimate's centre of pressure lies 8–10 cm anterior of the plates' (where the motion and the
    model's inertia require it: with the plates a sagittal pelvis residual remains), which trades
    knee for hip extension moment (1.22–1.49 vs 0.83–1.01 N·m/kg); the estimated hip force there is
    1.4–1.5× the measured one (1.4–1.7× with the lumped glmax)."""
    ratios = []
    for side in ("r",):
        for _, peak, t_peak in sts1.rise_peaks():
            k = int(np.searchsorted(sts1.time_s, t_peak))
            forward_m = sts1_estimated.grf_cop_m[side][k, 0] - sts1.grf_cop_m[side][k, 0]
            assert 0.07 < forward_m < 0.11
            assert -sts1_estimated.hip_moment_Nm[k, 0] > 1.25 * -sts1.hip_moment_Nm[k, 0]
            ratios.append(sts1_estimated.hip_force_magnitude_bw[k] / peak)
            assert 1.35 < ratios[-1] < 1.8
    # as the plan page and the report state it for estimated reactions
    assert (round(min(ratios), 1), round(max(ratios), 1)) == PLATES_VALIDATION.estimate_peak_ratio
