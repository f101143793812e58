"""Solves: physical checks of the healthy sit-to-stand, the directions the thesis reports,
stooping, sealing of failed solves, progress and cancellation, exports.

Each solve takes 0.5-2 s once its NLP is built (under a second per problem structure);
module-scoped fixtures share the solutions between tests.
"""

import numpy as np
import pytest

from engine.hip.implant import Implant
from engine.hip.indices import indices
from engine.hip.readers import read_frames_csv
from engine.predictive import (
    CONDITIONS,
    SolverSettings,
    UnconvergedSolutionError,
    solve_sit_to_stand,
    solve_stoop,
)
from engine.predictive.body import JOINTS
from engine.predictive.problems import STOOP_HAND_HEIGHT_FRACTION

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def sts():
    """Sit-to-stand per condition, solved on first use."""
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = solve_sit_to_stand(condition=CONDITIONS[name])
            assert cache[name].converged, f"{name}: {cache[name].ipopt_status}"
        return cache[name]

    return get


@pytest.fixture(scope="module")
def stoop():
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = solve_stoop(condition=CONDITIONS[name])
            assert cache[name].converged, f"{name}: {cache[name].ipopt_status}"
        return cache[name]

    return get


# --- physical checks of the healthy sit-to-stand ------------------------------------------------------
def test_healthy_sit_to_stand_lasts_about_two_seconds(sts):
    s = sts("healthy")
    assert 1.7 <= s.duration_s <= 2.5  # thesis 2.1 s, healthy adults 1.7-2.3 s
    assert 0.15 * s.duration_s < s.lift_off_s < 0.5 * s.duration_s  # lift-off in the first third or so


def test_chair_carries_about_80_percent_at_the_start_and_nothing_after_lift_off(sts):
    s = sts("healthy")
    weight = s.body.weight_N
    chair = s.chair_force_N[:, 1]
    assert chair[0] / weight == pytest.approx(0.8, abs=0.05)
    after = s.time_s >= s.lift_off_s
    assert np.all(np.abs(chair[after]) < 0.01 * weight)
    # feet + chair carry the body weight at rest
    assert (chair[0] + s.foot_force_N[0, 1]) / weight == pytest.approx(1.0, abs=1e-3)


def test_final_posture_is_quiet_standing(sts):
    s = sts("healthy")
    for joint, angles in s.joint_angles_deg.items():
        assert abs(angles[-1]) < 0.5, joint
    assert s.foot_force_N[-1, 1] / s.body.weight_N == pytest.approx(1.0, abs=1e-3)
    cop = s.centre_of_pressure_m
    assert np.all(cop > -0.06) and np.all(cop < 0.21)  # inside the foot (heel -5 cm, toe +19 cm)


def test_hip_contact_force_is_physiological(sts):
    """Measured sit-to-stand peaks (OrthoLoad, Bergmann 2001) are about 1.9-2.5 BW per hip."""
    s = sts("healthy")
    peak_bw = s.summary()["peak_hip_contact_force_bw"]
    assert 1.2 < peak_bw < 4.0
    # the force on the head points mostly down the femur (compression): negative femur-frame Y
    f = s.hip_force_on_head_femur_N
    k = int(np.argmax(np.linalg.norm(f, axis=1)))
    assert f[k, 1] < -0.7 * np.linalg.norm(f[k])


# --- directions reported by the thesis ------------------------------------------------------------------
def _peak(s, joint):
    return float(s.joint_angles_deg[joint].max())


def test_lower_chair_flexes_the_hip_more(sts):
    assert _peak(sts("low-chair"), "hip") > _peak(sts("healthy"), "hip") > _peak(sts("high-chair"), "hip")


def test_lumbar_fusion_flexes_the_hip_more(sts):
    fused = sts("lumbar-fusion")
    assert np.all(np.abs(fused.joint_angles_deg["lumbar"]) < 1e-6)
    assert _peak(fused, "hip") > _peak(sts("healthy"), "hip")


def test_knee_pain_leans_the_trunk_further_forward(sts):
    assert float(sts("knee-pain").trunk_lean_deg.max()) > float(sts("healthy").trunk_lean_deg.max()) + 3.0


def test_hip_pain_flexes_the_hip_less(sts):
    assert _peak(sts("hip-pain"), "hip") < _peak(sts("healthy"), "hip")


def test_minimum_aid_and_aed_occur_near_lift_off(sts, tmp_path):
    """Thesis §4.5 at the Lewinnek centre (RA 15, RI 40): the riskiest moment is lift-off.

    Both minima over the whole simulation, quiet standing included. Measured (1.75 m, 75 kg): lift-off
    0.59 s, min AID 29.2 deg and min AED 48.6 deg both at 0.59 s; quiet standing AED 53.0 deg (with
    the generic passive curve the standing AED was 44.5 deg, below lift-off's 48.4 deg).
    """
    s = sts("healthy")
    path = tmp_path / "frames.csv"
    s.to_frames_csv(path)
    motion = read_frames_csv(path, name="sit-to-stand")
    frame = indices(motion, Implant(), 15.0, 40.0)
    t_aid = frame.time_s[int(np.argmin(frame.aid_deg))]
    aed = np.where(np.isfinite(frame.aed_deg), frame.aed_deg, np.inf)
    t_aed = frame.time_s[int(np.argmin(aed))]
    window = 0.25 * s.duration_s
    assert abs(t_aid - s.lift_off_s) < window
    assert abs(t_aed - s.lift_off_s) < window
    standing = frame.time_s > s.settling_time_s
    assert aed[standing].min() > aed.min() + 2.0


def test_movement_only_series_end_with_the_movement(sts):
    """The job's series and frames end at ``movement_end_s``; what is left out is quiet standing:
    joints slower than 5 deg/s, the posture within a few degrees of the final one."""
    import json

    from engine.frames import TIME_COLUMN

    s = sts("healthy")
    data = json.loads(s.to_json(movement_only=True))
    t = data["series"]["time_s"]
    assert t[-1] == data["movement_end_s"] == data["series_until_s"] < data["simulated_until_s"] == s.end_time_s
    assert t[-2] < s.settling_time_s <= t[-1]
    assert s.duration_s < t[-1]
    assert all(len(v) == len(t) for v in data["series"]["joint_angles_deg"].values())
    assert len(data["series"]["hip_force_on_head_femur_N"]) == len(t)
    assert s.frames_columns(movement_only=True)[TIME_COLUMN].size == len(t)
    n = len(t)
    speeds = np.abs(np.vstack(list(s.joint_velocities_deg_s.values())))[:, n:]
    assert speeds.max() < s.negligible_speed_deg_s
    angles = np.vstack(list(s.joint_angles_deg.values()))
    assert np.abs(angles[:, n - 1:] - angles[:, -1:]).max() < 5.0
    full = json.loads(s.to_json())
    assert len(full["series"]["time_s"]) == s.time_s.size and full["series_until_s"] == s.end_time_s


@pytest.mark.parametrize("activity", ["sit-to-stand", "stoop"])
def test_join_frames_are_the_later_phases_first_nodes(sts, stoop, activity):
    """The frames keep one value per instant (the join's first); ``join_frames_columns`` gives each
    join's second node: the later phase's first, at the same instant, same hip flexion (q is
    continuous), its own hip force. Merged, time is non-decreasing with the join twice."""
    from engine.frames import COLUMNS, FORCE_COLUMNS, TIME_COLUMN, merge_frames

    s = (sts if activity == "sit-to-stand" else stoop)("healthy")
    joins = s.join_frames_columns()
    later = s.phases[1:]
    assert joins[TIME_COLUMN].tolist() == [float(p.time_s[0]) for p in later]
    force = np.column_stack([joins[c] for c in FORCE_COLUMNS])
    np.testing.assert_array_equal(force, np.array([p.hip_force_head_femur_N[:, 0] for p in later]))
    np.testing.assert_allclose(joins["hip_flexion"], [np.degrees(p.q_rad[JOINTS.index("hip"), 0]) for p in later], rtol=0, atol=1e-9)
    assert set(joins) == set(s.frames_columns())
    assert s.join_frames_columns(movement_only=True)[TIME_COLUMN].tolist() == joins[TIME_COLUMN].tolist()
    frames = s.frames_columns(movement_only=True)
    merged = merge_frames(frames, s.join_frames_columns(movement_only=True))
    assert merged[TIME_COLUMN].size == frames[TIME_COLUMN].size + len(later) and set(merged) <= set(COLUMNS)
    k = int(np.searchsorted(frames[TIME_COLUMN], later[0].time_s[0]))
    assert merged[TIME_COLUMN][k] == merged[TIME_COLUMN][k + 1]  # the join twice, first value first
    assert merged["force_y"][k] == frames["force_y"][k] and merged["force_y"][k + 1] == joins["force_y"][0]
    assert np.all(np.diff(merged[TIME_COLUMN]) >= 0)


def test_the_cup_indices_see_the_worst_instant_at_the_join(sts, stoop):
    """At the Lewinnek centre (RA 15, RI 40), default implant: the join's second hip force gives the
    movement's smallest AED, which the frames alone (one value per instant) miss. Measured 2026-12-25
    (1.75 m, 75 kg): sit-to-stand 47.32 -> 44.09 deg, now at lift-off; stoop 36.76 -> 36.53 deg; AID
    unchanged (docs/validation.md, "The cup search over every node"). Through the service's path:
    ``frames_lists`` -> ``motion_from_frames``, which takes the repeated instant."""
    from backend.jobs.motions import motion_from_frames
    from engine.frames import frames_lists, merge_frames

    for s, series_aed, every_aed in ((sts("healthy"), 47.32, 44.09), (stoop("healthy"), 36.76, 36.53)):
        frames = s.frames_columns(movement_only=True)
        merged = merge_frames(frames, s.join_frames_columns(movement_only=True))
        found = {}
        for label, columns in (("series", frames), ("every", merged)):
            frame = indices(motion_from_frames(s.activity, frames_lists(columns), None), Implant(), 15.0, 40.0)
            aed = np.where(np.isfinite(frame.aed_deg), frame.aed_deg, np.inf)
            found[label] = (float(aed.min()), float(frame.time_s[int(np.argmin(aed))]), float(frame.aid_deg.min()))
        assert found["series"][0] == pytest.approx(series_aed, abs=0.01)
        assert found["every"][0] == pytest.approx(every_aed, abs=0.01)
        assert found["every"][1] == float(s.phases[0].time_s[-1])  # at the join: lift-off, pick-up
        assert found["every"][2] == found["series"][2]


def test_sit_to_stand_hip_load_is_within_the_in_vivo_range(sts):
    check = sts("healthy").summary()["hip_load_check"]
    assert check["above_measured"] is False and check["in_vivo_range_bw"][0] <= check["peak_bw"]


# --- stooping ------------------------------------------------------------------------------------------
def test_stoop_reaches_the_target_and_returns_to_standing(stoop):
    s = stoop("healthy")
    hand_height = s.phases[0].hand_m[1, -1]
    assert hand_height == pytest.approx(STOOP_HAND_HEIGHT_FRACTION * s.body.height_m, abs=1e-4)
    for joint, angles in s.joint_angles_deg.items():
        assert abs(angles[-1]) < 0.5 and abs(angles[0]) < 0.5, joint
    assert s.lift_off_s is None


def test_stoop_hands_are_at_rest_where_they_take_the_load(stoop):
    from engine.predictive.body import body_parameter_values, sagittal_body
    from engine.predictive.problems import STOOP_LOAD_PER_HAND_KG, hand_velocity

    s = stoop("healthy")
    bending = s.phases[0]
    velocity = hand_velocity(2.0 * STOOP_LOAD_PER_HAND_KG)(bending.q_rad[:, -1], bending.qd_rad_s[:, -1],
                                                           body_parameter_values(sagittal_body(s.body)))
    assert np.linalg.norm(np.asarray(velocity)) < 1e-6


def test_stoop_hip_contact_force(stoop):
    """A straight-knee stoop to 15 % of body height with 5 kg per hand. Measured (1.75 m, 75 kg):
    peak 5.5 BW over every node (5.0 BW before the join's second node was counted, 5.8 before the
    hamstrings' deep-flexion calibration) at the turn from bending to rising, where the hip moment of both legs is about 300 N m against about 150 N m on the way down
    at the same hip angle. Model studies of lifting report 2.5-6.4 BW (Varady et al. 2015, AnyBody,
    25-50 kg); in vivo data for lifting are sparse (docs/validation.md)."""
    s = stoop("healthy")
    peak_bw = s.summary()["peak_hip_contact_force_bw"]
    assert 2.5 < peak_bw < 7.0
    f = s.hip_force_on_head_femur_N
    k = int(np.argmax(np.linalg.norm(f, axis=1)))
    assert f[k, 1] < -0.7 * np.linalg.norm(f[k])
    assert abs(s.time_s[k] - s.phases[0].time_s[-1]) < 0.3  # at the pick-up
    # above what instrumented hips measure (docs/validation.md): flagged, with its source
    check = s.summary()["hip_load_check"]
    assert check["above_measured"] is True and "Bergmann" in check["source"]


def test_stoop_keeps_the_hamstrings_within_a_straight_leg_raise(stoop):
    """No hamstring is longer than at 80 deg hip flexion with the knee straight (``HAMSTRING_LIMIT_DEG``);
    with lumbar fusion that range is what ends the straight-knee stoop: the stoop without it flexed
    the hip to 106 deg with the knee at its -5 deg bound (8.1 BW), now the knees bend."""
    from engine.predictive.problems import HAMSTRING_LIMIT_DEG, hamstring_stretch

    stretch = hamstring_stretch()
    limit = np.asarray(stretch(*np.radians(HAMSTRING_LIMIT_DEG))).ravel()
    for name in ("healthy", "lumbar-fusion"):
        s = stoop(name)
        angles = s.joint_angles_deg
        lengths = np.array([np.asarray(stretch(np.radians(h), np.radians(k))).ravel()
                            for h, k in zip(angles["hip"], angles["knee"])])
        assert np.all(lengths <= limit + 1e-6), name
    assert _peak(stoop("lumbar-fusion"), "knee") > 30.0


def test_stoop_with_lumbar_fusion_flexes_the_hip_more(stoop):
    assert _peak(stoop("lumbar-fusion"), "hip") > _peak(stoop("healthy"), "hip") + 5.0


# --- solver plumbing -----------------------------------------------------------------------------------
def test_unconverged_solution_is_sealed():
    s = solve_sit_to_stand(warm_start=False, settings=SolverSettings(max_iterations=3))
    assert not s.converged and s.ipopt_status == "Maximum_Iterations_Exceeded"
    with pytest.raises(UnconvergedSolutionError):
        _ = s.joint_angles_deg
    with pytest.raises(UnconvergedSolutionError):
        s.to_mot("never.mot")
    summary = s.summary()
    assert summary["converged"] is False and "peak_hip_flexion_deg" not in summary
    assert "series" not in s.to_json()
    assert s.unseal().joint_angles_deg["hip"].size > 0


def test_expanded_and_mx_solvers_find_the_same_optimum():
    """``SolverSettings(expand=False)`` (the default, quick to build) and ``expand=True`` (SX, quick
    iterations) are the same NLP: same optimum from the same guess."""
    mx = solve_sit_to_stand(warm_start=False)
    sx = solve_sit_to_stand(warm_start=False, settings=SolverSettings(expand=True))
    assert mx.converged and sx.converged
    assert sx.objective == pytest.approx(mx.objective, rel=1e-6)
    assert sx.joint_angles_deg["hip"] == pytest.approx(mx.joint_angles_deg["hip"], abs=1e-3)


def test_progress_is_reported_and_cancellation_stops_the_solve():
    seen = []
    s = solve_sit_to_stand(warm_start=False, on_progress=lambda i, f, inf: seen.append((i, f, inf)),
                           should_cancel=lambda: len(seen) >= 5)
    assert s.ipopt_status == "Cancelled" and not s.converged
    assert [i for i, _f, _inf in seen] == [0, 1, 2, 3, 4]
    assert all(np.isfinite(f) and inf >= 0 for _i, f, inf in seen)


def test_exports(sts, tmp_path):
    s = sts("healthy")
    mot = tmp_path / "sts.mot"
    s.to_mot(mot)
    lines = mot.read_text().splitlines()
    assert "inDegrees=yes" in lines
    header = lines[lines.index("endheader") + 1].split("\t")
    assert header == ["time", "ankle_angle_r", "knee_angle_r", "hip_flexion_r", "lumbar_extension",
                      "arm_flex_r", "elbow_flex_r"]
    rows = np.array([[float(v) for v in line.split("\t")] for line in lines[lines.index("endheader") + 2:]])
    assert rows.shape == (s.time_s.size, 7)
    assert rows[:, 3] == pytest.approx(s.joint_angles_deg["hip"], abs=1e-5)
    assert rows[:, 4] == pytest.approx(-s.joint_angles_deg["lumbar"], abs=1e-5)
    frames = tmp_path / "sts.csv"
    s.to_frames_csv(frames)
    motion = read_frames_csv(frames)
    direct = s.to_hip_motion()  # every node: the frames and the lift-off's second value after its first
    k = int(np.searchsorted(s.time_s, s.lift_off_s)) + 1
    keep = np.r_[0:k, k + 1:direct.time_s.size]
    assert direct.time_s.size == s.time_s.size + 1 and direct.time_s[k] == direct.time_s[k - 1] == s.lift_off_s
    assert direct.hip_flexion_deg[keep] == pytest.approx(motion.hip_flexion_deg, abs=1e-5)
    assert direct.force_on_head_femur_N[keep] == pytest.approx(motion.force_on_head_femur_N, abs=1e-5)
    assert direct.force_on_head_femur_N[k] == pytest.approx(s.phases[1].hip_force_head_femur_N[:, 0], abs=0)
    assert motion.body_weight_N == pytest.approx(s.body.weight_N)
    assert motion.force_on_head_femur_N == pytest.approx(s.hip_force_on_head_femur_N, abs=1e-5)
    data = s.summary()
    for key in ("converged", "duration_s", "lift_off_s", "solve_time_s", "iterations", "peak_hip_flexion_deg",
                "peak_knee_flexion_deg", "peak_lumbar_flexion_deg", "peak_hip_contact_force_bw"):
        assert key in data


def test_cli_sit_to_stand(tmp_path):
    import json

    from engine.cli import main

    out = tmp_path / "o.json"
    status = main(["predict", "sit-to-stand", "--condition", "healthy", "--chair-height-scale", "0.9",
                   "--height", "1.68", "--mass", "70", "--json", str(out), "--mot", str(tmp_path / "o.mot"),
                   "--frames", str(tmp_path / "o.csv"), "--quiet"])
    data = json.loads(out.read_text())
    assert status == 0 and data["converged"] is True
    assert data["body"] == {"height_m": 1.68, "mass_kg": 70.0, "sex": None}
    assert len(data["series"]["time_s"]) == len(data["series"]["joint_angles_deg"]["hip"])
    assert (tmp_path / "o.mot").exists() and (tmp_path / "o.csv").exists()
