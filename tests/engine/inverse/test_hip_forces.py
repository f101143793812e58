"""End to end on the shared OpenSim walk: hip contact force against OpenSim SO + JointReaction,
ground-reaction estimation against the force plates, mirroring, exports.

Measured (right stance 0.633–1.400 s, 47 frames), measured GRFs, the subject's
own gait2392 model supplying inertias, joint centres, muscle strengths (F_max, ``strengths.py``)
and muscle paths (its via points evaluated on the motion, ``muscle_paths.py``), lumped into the
engine's 23 hip units of recorded motions (the thesis's 21 with glmax as its three bundles,
``engine.muscles.RECORDED_UNIT_SET``) + 15 knee/ankle muscles; our cost (thesis eq. 3.13, Σ (f/F)³):
- whole-leg balance (default, hip + knee + ankle, 38 muscles): first peak 2.77 vs OpenSim
  2.75 BW (+1 %); stance peak 3.89 vs 3.48 BW (+11.7 %); RMS 0.33 BW; direction error mean 2.9°,
  max 7.7° (at toe-off, 1.40 s, |F| 0.7 BW). Psoas + iliacus 1066 N at 1.25 s (OpenSim 1141 N).
  With OpenSim's exponent 2: peak 3.31 BW (−5 %), RMS 0.23 BW, mean 2.1°, max 6.4°.
- hip-only balance (thesis eq. 3.14, the 23 hip units): stance peak 2.91 BW (−16 %), RMS 0.40 BW,
  direction mean 5.1°, max 8.1°. Late stance there leans on rectus femoris (370 N at 1.25 s),
  whose knee-extension moment nobody balances.
- the engine's shared geometry instead (``muscle_geometry="fit"``: the polynomial fit of the
  Rajagopal model's wrapped paths, scaled by femur length, what every run without a via-point
  model uses): stance peak 3.52 BW (+1.1 %), RMS 0.35 BW, direction mean 6.8°, max 11.6° at
  toe-off. The toe-off excess is the two models' hip flexor moment arms: at 1.40 s (hip extended
  11°) Rajagopal's psoas has 2.6 cm of flexion moment arm and adductor longus 4.5 cm, gait2392's
  3.8 and 2.8 cm, so the fit puts the flexion moment on adductor longus / rectus femoris /
  piriformis where OpenSim uses psoas and iliacus. With OpenSim's own SO forces in our eq. 3.16 and
  the fit's pull directions the error is mean 4.6°, max 7.1°: the frames and eq. 3.16 are right.
- generic strengths (Rajagopal × mass^(2/3)): with the fitted geometry stance peak 2.87 BW (−17 %),
  RMS 0.45 BW, direction max 14.1° (Rajagopal's gastrocnemii, about twice gait2392's, carry the
  push-off knee-flexion moment alone); with the model's paths 3.04 BW, RMS 0.30 BW, max 10.3°.
(Figures with the lumped glmax of the thesis set, before it was split: first peak 2.87 BW, direction
mean 2.7° (p = 2: 1.8°); hip-only RMS 0.44 BW, mean 5.2°, max 9.0°; OpenSim's forces in eq. 3.16 4.8° /
7.3°; every peak and the rest unchanged.)
- estimated GRFs (40 detected double-support frames, 0.5–2.5 s): vertical GRF r = 0.970, RMS
  0.105 BW; the hip force moves by RMS 0.53 BW (|F| r = 0.95) in double support, 0.38 BW over
  all frames.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from engine.hip.readers import read_frames_csv
from engine.inverse import HipForcesSettings, hip_forces

BW_N = 712.206  # README
STANCE = (0.6333 - 1e-3, 1.4000 + 1e-3)  # README: right stance frames


def _walk_with_plates(gait_dir, **options):
    """The shared walk with its measured GRFs and the subject's model (inertias, strengths)."""
    return hip_forces(
        gait_dir / "subject01_walk1_ik.mot", HipForcesSettings(**options), grf_mot=gait_dir / "subject01_walk1_grf.mot",
        grf_xml=gait_dir / "subject01_walk1_grf.xml", model_osim=gait_dir / "subject01_simbody.osim",
    )  # fmt: skip


@pytest.fixture(scope="module")
def measured(gait_dir):
    return _walk_with_plates(gait_dir)


@pytest.fixture(scope="module")
def measured_fit(gait_dir):
    """The engine's shared (fitted Rajagopal) muscle geometry, the model's strengths."""
    return _walk_with_plates(gait_dir, muscle_geometry="fit")


@pytest.fixture(scope="module")
def measured_hip_only(gait_dir):
    return _walk_with_plates(gait_dir, balance="hip")


@pytest.fixture(scope="module")
def estimated(gait_dir, measured):
    """Estimated GRFs, on the frames of the measured run (the force plates stop at 2.5 s)."""
    from dataclasses import replace

    full = hip_forces(gait_dir / "subject01_walk1_ik.mot", model_osim=gait_dir / "subject01_simbody.osim")
    keep = np.isin(full.time_s, measured.time_s)
    return replace(
        full, time_s=full.time_s[keep], support=full.support[keep],
        hip_force_on_head_femur_N=full.hip_force_on_head_femur_N[keep],
        grf_force_N={s: v[keep] for s, v in full.grf_force_N.items()},
    )  # fmt: skip


@pytest.fixture(scope="module")
def reference(gait_dir):
    ref = np.genfromtxt(gait_dir / "hip_r_contact_opensim.csv", delimiter=",", names=True)
    return ref["time"], np.stack([ref["Fx_femur"], ref["Fy_femur"], ref["Fz_femur"]], 1)


def _on_reference_times(result, time):
    return np.stack(
        [np.interp(time, result.time_s, result.hip_force_on_head_femur_N[:, k]) for k in range(3)], 1
    )


def _stance(time):
    return (time >= STANCE[0]) & (time <= STANCE[1])


def _stance_errors(result, reference) -> tuple[float, np.ndarray]:
    """(RMS vector error in BW, per-frame direction error in degrees) over right stance."""
    time, F_ref = reference
    stance = _stance(time)
    F = _on_reference_times(result, time)[stance]
    rms_bw = np.sqrt(np.mean(np.sum((F - F_ref[stance]) ** 2, axis=1))) / BW_N
    cosine = (
        np.sum(F * F_ref[stance], axis=1) / np.linalg.norm(F, axis=1) / np.linalg.norm(F_ref[stance], axis=1)
    )
    return rms_bw, np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))


def test_first_stance_peak_matches_opensim_within_15_percent(measured, reference):
    time, F_ref = reference
    F = _on_reference_times(measured, time)
    early = _stance(time) & (time <= 1.0)
    ours, theirs = np.linalg.norm(F[early], axis=1).max(), np.linalg.norm(F_ref[early], axis=1).max()
    assert ours == pytest.approx(theirs, rel=0.15)


def test_stance_force_is_compressive_and_close_to_opensim(measured, reference):
    time, _ = reference
    F = _on_reference_times(measured, time)[_stance(time)]
    assert (F[:, 1] < 0).all() and (F[:, 2] > 0).all()  # README: inferior and lateral, every frame
    rms_bw, angle_deg = _stance_errors(measured, reference)
    assert rms_bw < 0.40  # measured 0.33 BW
    assert angle_deg.mean() < 4.0  # measured 2.9°
    assert measured.static_optimisation_converged.all()
    assert measured.balance == "leg"


def test_whole_leg_balance_validates_better_than_hip_only(measured, measured_hip_only, reference):
    """Balancing knee and ankle too (as OpenSim's SO does) reduces both the vector and the
    direction error against OpenSim; the thesis-faithful hip-only mode stays available."""
    rms_leg, angle_leg = _stance_errors(measured, reference)
    rms_hip, angle_hip = _stance_errors(measured_hip_only, reference)
    assert rms_leg < rms_hip - 0.05  # measured 0.33 vs 0.40 BW (fitted paths: 0.35 vs 0.61)
    assert angle_leg.mean() < angle_hip.mean() - 1.5  # measured 2.9° vs 5.1° (fitted paths: 6.8° vs 9.1°)
    assert measured_hip_only.static_optimisation_converged.all()
    assert len(measured_hip_only.muscle_names) == 23 and len(measured.muscle_names) == 38


def test_late_stance_hip_flexion_goes_to_iliopsoas_not_rectus(measured, measured_hip_only):
    """OpenSim's SO at 1.25 s: psoas + iliacus 1141 N, rectus femoris ~0 N (its knee-extension
    moment would oppose the knee flexion moment of push-off). Measured: whole leg 1066 N and 0 N;
    hip-only 611 N and 370 N (rectus is a "free" flexor when the knee is not balanced)."""

    def at(result, name):
        i = np.argmin(np.abs(result.time_s - 1.25))
        return result.muscle_forces_N[i, result.muscle_names.index(name)]

    iliopsoas = at(measured, "psoas") + at(measured, "iliacus")
    assert iliopsoas == pytest.approx(1141.0, rel=0.25)
    assert iliopsoas > 2.0 * at(measured, "recfem")
    assert at(measured_hip_only, "recfem") > 100.0 + at(measured, "recfem")
    assert at(measured_hip_only, "psoas") + at(measured_hip_only, "iliacus") < iliopsoas - 200.0


def test_stance_peak_within_15_percent_of_opensim(measured, measured_fit, reference):
    """Measured 3.89 vs 3.48 BW (+11.7 %) with the model's paths and strengths; 3.52 BW (+1.1 %)
    with the fitted Rajagopal paths."""
    time, F_ref = reference
    stance = _stance(time)
    theirs = np.linalg.norm(F_ref[stance], axis=1).max()
    for result in (measured, measured_fit):
        ours = np.linalg.norm(_on_reference_times(result, time)[stance], axis=1).max()
        assert ours == pytest.approx(theirs, rel=0.15)
        assert result.muscle_strengths == "model"
    assert (measured.muscle_geometry, measured_fit.muscle_geometry) == ("model", "fit")


@pytest.fixture(scope="module")
def measured_fit_generic(gait_dir):
    return _walk_with_plates(gait_dir, muscle_strengths="generic", muscle_geometry="fit")


def test_the_models_strengths_explain_the_late_stance_peak(measured_fit, measured_fit_generic, reference):
    """Same (fitted) geometry, same moments: only F_max differs. With the generic Rajagopal
    strengths the gastrocnemii carry the push-off knee-flexion moment alone and the stance peak is
    2.87 BW (−17 %, psoas + iliacus 740 N at 1.25 s); with the subject model's own (gait2392)
    strengths 3.52 BW and 978 N. The vector error falls too (RMS 0.45 → 0.35 BW)."""
    time, _ = reference
    stance = _stance(time)
    peak = {k: np.linalg.norm(_on_reference_times(r, time)[stance], axis=1).max() / BW_N
            for k, r in (("model", measured_fit), ("generic", measured_fit_generic))}  # fmt: skip
    assert measured_fit_generic.muscle_strengths == "generic"
    assert peak["model"] > peak["generic"] + 0.4
    assert _stance_errors(measured_fit, reference)[0] < _stance_errors(measured_fit_generic, reference)[0] - 0.05


def _with_opensim_muscle_forces(result, gait_dir):
    """Our eq. 3.16 (net intersegmental force and Rajagopal-fit pull directions û_i) with the
    hip-unit forces replaced by OpenSim's own static-optimisation forces (gait2392 bundles summed
    onto the recorded-motion units as in ``strengths.GAIT2392_UNITS``), on the result's frames."""
    from engine import muscles
    from engine.inverse.readers import read_motion, read_storage
    from engine.inverse.strengths import GAIT2392_UNITS

    units = muscles.unit_names(muscles.RECORDED_UNIT_SET)
    so = read_storage(gait_dir / "opensim_raw" / "subject01_walk1_StaticOptimization_force.sto")
    column = {name: so.data[:, j] for j, name in enumerate(so.columns)}
    f_opensim = np.stack(
        [np.interp(result.time_s, column["time"], sum(column[f"{n}_r"] for n in GAIT2392_UNITS[u]))
         for u in units], axis=1,
    )  # fmt: skip
    ik = read_motion(gait_dir / "subject01_walk1_ik.mot")
    # gait2392 knee angles are negative in flexion
    knee_flexion = -np.interp(result.time_s, ik.time_s, ik.coordinates["knee_angle_r"])
    angles = np.deg2rad(
        np.column_stack([result.hip_flexion_deg, result.hip_adduction_deg, result.hip_rotation_deg])
    )
    pull = muscles.force_direction_on_femur(*angles.T, knee_flexion, unit_set=muscles.RECORDED_UNIT_SET)  # (n, m, 3)
    f_ours = result.muscle_forces_N[:, : len(units)]
    swapped = result.hip_force_on_head_femur_N - np.einsum("nk,nkj->nj", f_opensim - f_ours, pull)
    return replace(result, hip_force_on_head_femur_N=swapped)


def test_fitted_paths_toe_off_error_is_their_flexor_moment_arms(measured_fit, reference, gait_dir):
    """Where the fitted (Rajagopal) geometry's direction error comes from. With OpenSim's muscle
    forces in our eq. 3.16 (the fit's pull directions û_i) the error drops from mean 6.8° / max
    11.6° to mean 4.6° / max 7.1° (at 0.87 s; RMS 0.22 vs 0.35 BW), and at toe-off (1.37–1.40 s)
    from 8.9–11.6° to 3.1–4.4°: so frames, joint-centre offsets and the pull directions are not the
    cause there. The cause is recruitment: the fit puts the hip flexion moment on adductor longus,
    rectus femoris and piriformis (1.40 s: 160 / 125 / 86 N) where OpenSim uses psoas and iliacus
    (225 / 187 N vs 107 / 112 N), because Rajagopal's and gait2392's flexor moment arms differ
    (module docstring; ``test_model_paths_...`` below)."""
    _, ours = _stance_errors(measured_fit, reference)
    _, swapped = _stance_errors(_with_opensim_muscle_forces(measured_fit, gait_dir), reference)
    time = reference[0][_stance(reference[0])]
    toe_off = time >= 1.35
    assert swapped.max() < 8.0 and swapped.mean() < ours.mean() - 2.0
    assert swapped[toe_off].max() < 5.0 and ours[toe_off].min() > 8.0


def test_model_paths_give_the_toe_off_flexion_moment_to_iliopsoas(measured, measured_fit):
    """At toe-off (1.40 s, hip extended 11°) the subject's gait2392 paths give psoas and iliacus
    the larger flexion moment arms (3.8 / 3.9 cm vs adductor longus 2.8 cm; the Rajagopal fit 2.6
    / 3.7 vs 4.5 cm), and the static optimisation follows: measured psoas + iliacus 253 N vs
    adductor longus 92 N (fit: 219 vs 160 N; OpenSim 412 vs 55 + 6 N)."""

    def at(result, name):
        i = np.argmin(np.abs(result.time_s - 1.40))
        return result.muscle_forces_N[i, result.muscle_names.index(name)]

    for result, ratio in ((measured, 2.2), (measured_fit, 1.0)):
        assert at(result, "psoas") + at(result, "iliacus") > ratio * at(result, "addlong")
    assert at(measured_fit, "psoas") + at(measured_fit, "iliacus") < 2.0 * at(measured_fit, "addlong")


def test_stance_direction_within_10_degrees_of_opensim(measured, measured_fit, reference):
    """The issue's criterion, with the subject model's own muscle paths: direction error mean
    2.9°, max 7.7° (toe-off). The engine's shared fitted geometry misses it at toe-off (mean 6.8°,
    max 11.6°), which is why a given via-point model's paths are the default."""
    _, angle_deg = _stance_errors(measured, reference)
    assert angle_deg.max() < 10.0
    _, angle_fit = _stance_errors(measured_fit, reference)
    assert angle_fit.mean() > angle_deg.mean() + 2.0


def test_estimated_vertical_grf_tracks_the_force_plates(measured, estimated):
    plates_end = measured.time_s <= 2.5
    in_contact = np.stack([measured.grf_force_N[s][:, 1] > 20.0 for s in "rl"], axis=1)
    agreement = (estimated.support[plates_end] == in_contact[plates_end]).mean()
    assert agreement > 0.9
    double = estimated.support.all(axis=1) & plates_end
    ours = np.concatenate([estimated.grf_force_N[s][double, 1] for s in "rl"])
    plates = np.concatenate([measured.grf_force_N[s][double, 1] for s in "rl"])
    assert np.corrcoef(ours, plates)[0, 1] > 0.95  # thesis cites r = 0.97–0.99
    assert np.sqrt(np.mean((ours - plates) ** 2)) < 0.2 * BW_N


def test_estimated_grf_keeps_the_single_support_hip_force(measured, estimated):
    """In single support the ground reaction comes straight from the dynamics; the hip force
    then differs only through the pelvis residuals of the measured data (OpenSim reports up to
    29 N·m), measured: median |ΔF|/F = 8.0 % over 0.80–1.20 s (hip-only balance 15 %)."""
    single = (measured.time_s >= 0.80) & (measured.time_s <= 1.20)
    assert not estimated.support[single, 1].any()
    a = np.linalg.norm(estimated.hip_force_on_head_femur_N[single], axis=1)
    b = np.linalg.norm(measured.hip_force_on_head_femur_N[single], axis=1)
    assert np.median(np.abs(a - b) / b) < 0.2


def test_left_hip_is_mirrored_into_the_right_frame(gait_dir):
    left = _walk_with_plates(gait_dir, side="left")
    stance = (left.time_s > 1.30) & (left.time_s < 1.80)  # left single support
    assert (left.hip_force_on_head_femur_N[stance, 2] > 0).all()  # lateral after mirroring
    assert (left.hip_force_on_head_femur_N[stance, 1] < 0).all()
    assert left.hip_force_magnitude_bw[stance].max() > 2.0


def test_frames_csv_feeds_the_cup_optimiser(measured, tmp_path):
    path = tmp_path / "frames.csv"
    path.write_text(measured.frames_csv_text())
    motion = read_frames_csv(path)
    assert motion.n_frames == measured.n_frames
    np.testing.assert_allclose(motion.force_on_head_femur_N, measured.hip_force_on_head_femur_N, atol=1e-3)
    np.testing.assert_allclose(motion.hip_flexion_deg, measured.hip_flexion_deg, atol=1e-4)
    assert motion.body_weight_N == pytest.approx(measured.body_weight_N, rel=1e-6)


def test_exports_are_complete(measured, tmp_path):
    import json

    from engine.inverse.osim import read_osim
    from engine.inverse.readers import read_storage

    data = json.loads(measured.to_json())
    assert len(data["hip_force_on_head_femur_N"]) == measured.n_frames
    assert data["grf_source"] == "measured"
    (tmp_path / "out.mot").write_text(measured.mot_text())
    st = read_storage(tmp_path / "out.mot")
    np.testing.assert_allclose(
        st.data[:, st.columns.index("knee_angle_r_moment")],
        measured.joint_torques["knee_angle_r"],
        rtol=1e-6,
        atol=1e-6,
    )
    (tmp_path / "model.osim").write_text(measured.osim_text())
    assert read_osim(tmp_path / "model.osim").mass_kg == pytest.approx(measured.mass_kg)


def test_progress_is_reported_in_order(gait_dir):
    seen = []
    hip_forces(gait_dir / "subject01_walk1_ik.mot", model_osim=gait_dir / "subject01_simbody.osim",
               on_progress=lambda fraction, message: seen.append(fraction))  # fmt: skip
    assert seen[0] == 0.0 and seen[-1] == 1.0 and seen == sorted(seen)


def test_unknown_balance_is_refused(gait_dir):
    with pytest.raises(ValueError, match="balance must be one of"):
        HipForcesSettings(balance="knee")
