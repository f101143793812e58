"""Synthetic sit-to-stand (seat-off → standing) through the whole pipeline, estimated GRFs.

Measured for a 1.72 m, 91.3 kg patient (the OrthoLoad cohort means of thesis §3.3.4), rise
1.2 s, centre of mass kept over the feet, default sagittal motion, the recorded-motion hip units
(glmax as its three bundles, ``engine.muscles.RECORDED_UNIT_SET``): whole-leg balance 2.42 BW at
seat-off, peak 2.94 BW at 0.28 s, 0.30 BW standing (hip-only balance 2.13 / 2.86 BW; 2.0 s rise:
peak 2.58 BW). With the thesis set's one lumped glmax these were 3.42 / 3.94 BW (hip-only 3.23 /
3.85, 2.0 s rise 3.53): the lumped unit had to pull glmax1, an abductor, with the extending
bundles, and that abduction was cancelled by co-contraction (below). Figures further down that
were not re-measured with the bundles are marked "lumped". Before the balance condition (every
joint on one minimum-jerk profile) the centre of pressure had to lie behind the heel on 32 of 170
frames and the peak was 4.5 BW (lumped). OrthoLoad reports roughly 1.5–2.5 BW (Bergmann et al.
2001: ~1.9 BW mean peak standing up): the sagittal seat-off value is at the top of that range
and the peak above it (lumped: both above); the OrthoLoad check is now on a recorded rise
(``test_real_sit_to_stand.py``). The seat-off frame is a static
posture (hip flexion 100°, knee 110°, ankle dorsiflexion 30°, trunk 50° forward), so its force
does not depend on the rise speed: the hip extensors' moment arms there are 2.8–5.2 cm in
OpenSim's own Rajagopal model (checked: our fit agrees to < 0.1 cm; gait2392 gives 0.1–5.2 cm).

Decomposition of the sagittal seat-off force (generic Rajagopal strengths, no model file):
- joint moments are literature-like and purely sagittal: hip extension 0.57 N·m/kg (peak 0.88 at
  0.41 s), knee extension 0.89 N·m/kg (peak 1.08 at 0.17 s); hip adduction and rotation moments
  < 0.001 N·m on every frame (symmetric motion, no spurious off-axis moments from the GRF QP);
  reserves < 0.01 N·m. Literature: 0.5–1 N·m/kg hip extension; Yoshioka et al. 2007 find peak
  hip + knee ≈ 1.5 N·m/kg for their minimum-moment patterns (ours 1.96).
- along the force: glmax2 0.71 BW, glmax3 0.56, glmax1 0.06, biceps femoris long head 0.56,
  rectus femoris 0.24, adductor magnus (prox + mid) 0.18; the leg's net intersegmental force
  0.1 BW (at 100° the femur is horizontal, so body weight hardly projects on the femoral axis).
  Lumped: gluteus maximus 1.33, biceps femoris long head 0.92, rectus femoris 0.62, adductor
  magnus 0.40.
- balancing the hip flexion moment alone (adduction and rotation moments left free) would need
  muscles worth 1.79 BW; the whole-leg muscles give 2.32 BW, so 0.53 BW is co-contraction that
  cancels the extensors' off-axis moment arms at 100° flexion with adduction and rotation held at
  0 (hamstrings and adductor magnus adduct, +1.2 to +5.0 cm; rectus femoris abducts, −1.8 cm).
  Lumped: 1.81 and 3.33 BW, i.e. 1.5 BW of co-contraction, most of it against the lumped gluteus
  maximus's abduction (−1.9 cm), which the bundles avoid by leaving glmax1 nearly silent.

Muscle-side checks at seat-off: the bound f ≤ F_max is not active (largest activation 0.49;
lumped 0.56, biceps femoris long head). Passive fibre forces are not modelled (eq. 3.13
has none); with rigid-tendon passive force-length (``muscles.mtu``, De Groote 2016) the
stretched extensors would carry 1.2 BW passively and the hip-only seat-off force would rise
from 3.23 to 5.5 BW (lumped) (piriformis excluded: its l_ts/l_opt = 4.4 makes the rigid-tendon fibre
length meaningless, 0.5 F_max passive), so passive forces do not explain the excess. The
gluteus maximus fit (largest fit error, muscles/README.md) agrees with the held-out OpenSim
samples near seat-off (flexion > 85°, knee 90–125°) within 1.1 mm on every abducted sample with
≤ 5° internal rotation; its errors up to 9 mm are at adduction with ≥ 20° rotation.

Sensitivity of the seat-off force (lumped; with the bundles (0°, 0°) 2.42 and (10°, 5°) 1.92 BW;
whole-leg balance, BW; measured with
``sit_to_stand(hip_abduction_deg=, hip_external_rotation_deg=)``, feet kept planted: the two
angles set where the feet stand, reported as ankle-centre separation / toe-out of each foot):

  hip flexion 100°, knee 110°; rows abduction, columns external rotation (−: internal)
  abd | ext. rot −10    −5     0     5    10    15
     0°          4.38  3.64  3.42  3.21  2.96  2.62
     5°          4.41  3.30  2.95  2.62  2.17  2.03
    10°          3.87  2.57  2.38  2.23  2.10  1.93
    15°          2.56  2.46  2.35  2.18  2.09  2.00
    20°          2.34  2.31  2.27  2.21  2.14  2.04
  feet: (0°, 0°) 0.16 m / 0°; (10°, 0°) 0.24 m / 9.9°; (10°, 5°) 0.18 m / 10.7°; (10°, 10°)
  0.11 m / 11.6°; (0°, 10°) 0.02 m / 1.8°; (10°, −10°) 0.38 m / 8.1°; (15°, −5°) 0.35 m / 13.9°
  (hinge knee without tibial rotation: wide feet with little toe-out need internal rotation).
  Peak over the rise: 3.94 BW (0°, 0°), 2.96 BW at 0.38 s (10°, 5°) and (10°, 10°), 3.14 (20°, 15°).

  hip flexion at seat-off (lumped), changed by the pelvis-tilt / lumbar split (trunk kept 50° forward;
  hip extension moment 0.46 / 0.50 / 0.53 / 0.57 / 0.60 N·m/kg):
  flexion            85°   90°   95°  100°  105°
  abd 0°,  rot 0°   2.59  2.63  2.87  3.42  4.20
  abd 10°, ext 5°   1.72  1.61  1.88  2.23  2.67
  abd 10°, ext 10°  1.37  1.53  1.74  2.10  2.51
  by the thigh angle instead (chair height; tilt −20°): flexion 90° / 95° / 100° / 105° gives
  2.79 / 3.04 / 3.42 / 3.98 BW (sagittal).

Not the Rajagopal geometry: the same synthetic rise built for the shared gait2392 subject
(72.6 kg) and run with that model's own via-point muscle paths (``muscle_geometry="model"``)
gives 3.43 BW at seat-off (its strengths with the fitted paths: 2.95 BW), 2.95 BW with the hips
abducted 10° and externally rotated 5° (lumped: 3.62, 3.51, 2.73 BW). Nor this implementation:
OpenSim 4.6's own static optimisation and joint reaction of the same rise and ground reactions
(all 92 muscles, our cubic cost, ``tools/inverse/make_opensim_sts_golden.py``) give 3.43 BW at
seat-off (2.92 BW with exponent 2; 2.86 / 2.55 BW abducted), ours 3.43 / 2.80 / 2.95 / 2.44
(within 4 %; lumped 3.62 / 2.93 / 2.73 / 2.44); with muscle physiology OpenSim's model is too weak for
0–0.44 s of the rise (no SO solution) and reports 4.7 BW.

So the seat-off force is driven by hip flexion and the out-of-plane hip posture (knees apart,
hips externally rotated → less co-contraction against the extensors' off-axis moment arms; with
the bundles the posture moves it by 0.5 BW, with the lumped glmax by 1.2 BW); none of these angles is known for the OrthoLoad subjects, and the default motion
stays sagittal rather than being set to a value chosen for the target.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from engine import muscles
from engine.inverse import HipForcesSettings, hip_forces
from engine.inverse.readers import coordinates_mot_text
from engine.inverse.scaled import scaled_model
from engine.inverse.synthetic import _com_ahead_of_ankle_m, sit_to_stand

HEIGHT_M, MASS_KG = 1.72, 91.3


def _run(tmp_path, rise_s: float, **posture):
    model, feet = scaled_model(HEIGHT_M, MASS_KG)
    path = tmp_path / f"sts_{rise_s}_{len(posture)}.mot"
    path.write_text(coordinates_mot_text(sit_to_stand(model, feet, rise_s=rise_s, **posture)))
    return hip_forces(path, height_m=HEIGHT_M, mass_kg=MASS_KG)


@pytest.fixture(scope="module")
def sts(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("sts"), 1.2)


#: seat-off hip abduction / external rotation of the non-sagittal checks (not the default: no
#: published seat-off values to set it by; see the sensitivity table)
ABDUCTED = {"hip_abduction_deg": 10.0, "hip_external_rotation_deg": 5.0}


@pytest.fixture(scope="module")
def sts_abducted(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("sts_abd"), 1.2, **ABDUCTED)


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


def test_seat_off_force_is_the_extension_moment_plus_some_off_axis_co_contraction(sts):
    """At seat-off the sagittal hip extension moment alone costs ~1.8 BW; cancelling the
    extensors' ab/adduction and rotation moment arms at 100° flexion adds ~0.5 BW (module
    docstring). Measured: flexion-only muscles 1.79 BW along the force, the whole-leg solution's
    hip units 2.32 BW. With the thesis set's lumped glmax: 1.81 and 3.33 BW (1.5 BW of
    co-contraction, most of it against the lumped unit's abduction)."""
    from engine.inverse.static_optimisation import solve_static_optimisation

    knee = np.deg2rad(110.0)
    angles = np.deg2rad([sts.hip_flexion_deg[0], sts.hip_adduction_deg[0], sts.hip_rotation_deg[0]])
    assert sts.hip_moment_Nm[0, 0] / MASS_KG == pytest.approx(-0.57, abs=0.03)
    np.testing.assert_allclose(sts.hip_moment_Nm[0, 1:], 0.0, atol=0.5)  # purely sagittal
    units = muscles.RECORDED_UNIT_SET  # the units hip_forces uses
    arms = muscles.moment_arms_m(*angles, knee, length_scale=HEIGHT_M / muscles.MODEL_HEIGHT_M, unit_set=units)
    strength = np.array([u.max_isometric_force_N for u in muscles.scaled_muscles(HEIGHT_M, MASS_KG, units)])
    flexion_only = solve_static_optimisation(arms[None, :, :1], strength, sts.hip_moment_Nm[:1, :1])
    pull = muscles.force_direction_on_femur(*angles, knee, unit_set=units)  # (23, 3)
    axis = sts.hip_force_on_head_femur_N[0] / np.linalg.norm(sts.hip_force_on_head_femur_N[0])
    weight = sts.body_weight_N
    sagittal_bw = -(flexion_only.muscle_forces_N[0] @ pull) @ axis / weight
    full_bw = -(sts.muscle_forces_N[0, : len(strength)] @ pull) @ axis / weight
    assert sagittal_bw < 2.0  # measured 1.79 BW
    assert 0.3 < full_bw - sagittal_bw < 0.8  # measured 2.32 − 1.79 = 0.53 BW (lumped glmax: 1.52)


def test_abducted_rise_keeps_the_feet_planted_and_level():
    """With abducted, externally rotated hips at seat-off the feet stay where they were put:
    ankle centres fixed (lateral from the leg solve, fore-aft and vertical from the pelvis
    translation), constant toe-out, soles level; standing ends with the knees straight and the
    hips externally rotated by the toe-out (measured 10.7°)."""
    from engine.inverse.dynamics import forward_kinematics

    model, feet = scaled_model(HEIGHT_M, MASS_KG)
    motion = sit_to_stand(model, feet, **ABDUCTED)
    c = motion.coordinates
    assert np.rad2deg(c["hip_adduction_r"][0]) == pytest.approx(-10.0)
    assert np.rad2deg(c["hip_rotation_l"][0]) == pytest.approx(-5.0)
    zeros = {name: np.zeros_like(v) for name, v in c.items()}
    kin = forward_kinematics(model, c, zeros, zeros)
    for side in ("r", "l"):
        body = model.body(f"calcn_{side}")
        R = kin.bodies[body].R_ground_body
        ankle = kin.joints[model.joint_of_child(body).name].point_m
        assert np.ptp(ankle, axis=0).max() < 1e-6
        assert np.abs(R[:, [0, 2], 1]).max() < 1e-8  # sole level
        toe_out = np.rad2deg(np.arctan2(abs(R[:, 2, 0]), R[:, 0, 0]))
        assert np.ptp(toe_out) < 1e-4 and toe_out[0] == pytest.approx(10.7, abs=0.1)
        assert np.rad2deg(c[f"hip_rotation_{side}"][-1]) == pytest.approx(-toe_out[0], abs=0.2)
        assert abs(c[f"knee_angle_{side}"][-1]) < 1e-9
    assert 2 * abs(ankle[0, 2]) == pytest.approx(0.176, abs=0.003)  # ankle centres apart, m


def test_abducted_externally_rotated_hips_lower_the_seat_off_force(sts, sts_abducted):
    """Knees apart, hips externally rotated (10°, 5°) at the same 100° flexion: the sagittal hip
    moment is the same (0.57 N·m/kg) but less co-contraction is needed against the extensors'
    off-axis moment arms: measured 1.92 BW at seat-off vs 2.42 BW sagittal (peak 2.64 BW at
    0.38 s vs 2.94 BW); the GRF QP converges on every frame. With the thesis set's lumped glmax
    the drop was twice as large (2.23 vs 3.42, peaks 2.96 vs 3.94 BW): most of the co-contraction
    the posture relieved was against the lumped unit's abduction."""
    assert not any("did not converge" in note for note in sts_abducted.notes)
    assert sts_abducted.hip_moment_Nm[0, 0] == pytest.approx(sts.hip_moment_Nm[0, 0], rel=0.01)
    assert sts_abducted.hip_force_magnitude_bw[0] < sts.hip_force_magnitude_bw[0] - 0.4
    assert sts_abducted.hip_force_magnitude_bw.max() < sts.hip_force_magnitude_bw.max() - 0.2


def test_seat_off_excess_is_not_the_rajagopal_geometry(tmp_path, gait_dir):
    """The gait2392 subject's own muscle paths give a sagittal seat-off force above 3 BW too
    (measured 3.43 BW, as OpenSim's own SO on the same rise; fitted paths 2.95 BW) and a drop with
    abducted, rotated hips (2.95 BW). Lumped glmax: 3.62, 3.51 and 2.73 BW."""
    from engine.inverse.pipeline import load_model

    osim = gait_dir / "subject01_simbody.osim"
    model, feet = load_model(osim, None, None)
    seat_off = {}
    for name, posture in (("sagittal", {}), ("abducted", ABDUCTED)):
        path = tmp_path / f"{name}.mot"
        path.write_text(coordinates_mot_text(sit_to_stand(model, feet, **posture)))
        result = hip_forces(path, model_osim=osim)
        assert result.muscle_geometry == "model"
        seat_off[name] = result.hip_force_magnitude_bw[0]
    assert seat_off["sagittal"] > 3.0
    assert seat_off["abducted"] < seat_off["sagittal"] - 0.4  # measured 0.48 BW (lumped: 0.89)


OPENSIM_STS = Path(__file__).parent / "data" / "sts_gait2392"


@pytest.mark.parametrize("posture", ["sagittal", "abducted"])
@pytest.mark.parametrize("exponent", [3.0, 2.0])
def test_opensim_static_optimisation_agrees_on_the_synthetic_rise(gait_dir, posture, exponent):
    """OpenSim 4.6's own StaticOptimization + JointReaction (all 92 gait2392 muscles, no muscle
    physiology, activation exponent 3 = our eq. 3.13, or 2) on the same synthetic rise and the
    same (our estimated) ground reactions (``tools/inverse/make_opensim_sts_golden.py``) against ours with
    the model's paths lumped into the 23 + 15 units. Measured, seat-off ours / OpenSim:
    sagittal p = 3 3.43 / 3.43 BW, p = 2 2.80 / 2.92; abducted 2.95 / 2.86, 2.44 / 2.55; peaks
    within 3 %, RMS 0.20–0.23 BW, direction mean 1.7–3.0° over the rise (with the lumped glmax:
    3.62 / 3.43, 2.93, 2.73, 2.44; peaks within 7 %, RMS 0.22–0.25 BW). So OpenSim's own static
    optimisation also puts the sagittal rise above the OrthoLoad range: the excess is the motion
    (hips held at 0° adduction and rotation) and the method, not this implementation."""
    import json

    golden = json.loads((OPENSIM_STS / "opensim_sts.json").read_text())
    reference = golden["runs"][f"{posture}_p{exponent:g}"]
    weight = golden["mass_kg"] * 9.81
    time = np.array(reference["time_s"])
    theirs = np.array(reference["hip_force_on_femur_femur_N"])
    result = hip_forces(
        OPENSIM_STS / f"{posture}_ik.mot", HipForcesSettings(exponent=exponent), grf_mot=OPENSIM_STS / f"{posture}_grf.mot",
        grf_xml=OPENSIM_STS / f"{posture}_grf.xml", model_osim=gait_dir / "subject01_simbody.osim",
    )  # fmt: skip
    assert result.muscle_geometry == "model" and reference["frames_without_solution"] == 0
    ours = np.stack(
        [np.interp(time, result.time_s, result.hip_force_on_head_femur_N[:, k]) for k in range(3)], 1
    )
    magnitude_ours, magnitude_theirs = (np.linalg.norm(f, axis=1) / weight for f in (ours, theirs))
    assert magnitude_ours[0] == pytest.approx(magnitude_theirs[0], rel=0.1)
    assert magnitude_ours.max() == pytest.approx(magnitude_theirs.max(), rel=0.1)
    assert np.sqrt(np.mean(np.sum((ours - theirs) ** 2, axis=1))) / weight < 0.35
    if posture == "sagittal" and exponent == 3.0:
        assert magnitude_theirs[0] > 3.0  # OpenSim: 3.43 BW at seat-off
