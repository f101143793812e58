"""Benchmark: hip inverse dynamics, a 1,000-frame motion from file to hip contact forces.

``hip.forces.1000frames`` (s): the gait2392 walk of the shared data resampled to 1,000 frames
(0.5–2.5 s, 500 Hz), written as an IK ``.mot`` and run through ``hip_forces`` (read, filter,
inverse dynamics, static optimisation, contact force) with measured GRFs; ``..._estimated_grf``
also estimates the ground reactions (double-support QP); both with the default whole-leg static
optimisation (hip + knee + ankle, 36 muscles), ``..._hip_only`` with the thesis's hip-only one
(eq. 3.14, 21 units); all with the model's own muscle paths (via points evaluated on the 1,000
frames), ``..._fit_paths`` with the engine's fitted Rajagopal paths. Median of 5 runs after a warm-up.
``hip.sts.real_*``: the recorded OpenCap sit-to-stand (peak hip force after each seat-off, BW; one run, s).
``hip.plates.*``: the measured-plate sit-to-stand (``_plates``).
Run on one core: set OMP/OPENBLAS/MKL_NUM_THREADS=1 before numpy is imported (done here when
this module is imported first). Validation figures follow as extra lines.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "opensim-gait2392-walk"
BW_N = 712.206  # README of the shared data


def _thousand_frame_motion(folder: Path) -> Path:
    from engine.inverse.readers import CoordinateMotion, coordinates_mot_text, read_opensim_motion

    walk = read_opensim_motion(SHARED / "subject01_walk1_ik.mot")
    time_s = np.linspace(0.5, 2.5, 1000)
    coords = {c: np.interp(time_s, walk.time_s, v) for c, v in walk.coordinates.items()}
    path = folder / "walk_1000.mot"
    path.write_text(coordinates_mot_text(CoordinateMotion(time_s, coords)))
    return path


def _median_time(run, repeats: int = 5) -> float:
    run()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _validation(balance: str = "leg", geometry: str = "model") -> list[tuple[str, float, str]]:
    """Issue-5 validation figures; names carry ``_hip_only`` for the eq. 3.14 balance and
    ``_fit_paths`` for the engine's fitted Rajagopal muscle paths instead of the model's own."""
    from engine.inverse import HipForcesSettings, hip_forces
    from engine.inverse.readers import read_storage

    suffix = ("" if balance == "leg" else "_hip_only") + ("" if geometry == "model" else "_fit_paths")
    settings = HipForcesSettings(balance=balance, muscle_geometry=geometry)
    kw = {"model_osim": SHARED / "subject01_simbody.osim"}
    measured = hip_forces(SHARED / "subject01_walk1_ik.mot", settings, grf_mot=SHARED / "subject01_walk1_grf.mot",
                          grf_xml=SHARED / "subject01_walk1_grf.xml", **kw)  # fmt: skip
    estimated = hip_forces(SHARED / "subject01_walk1_ik.mot", settings, **kw)
    out = []
    ref = read_storage(SHARED / "inverse_dynamics_opensim.sto")
    for coord in ("hip_flexion_r", "knee_angle_r"):
        ours = np.interp(ref.data[:, 0], measured.time_s, measured.joint_torques[coord])
        theirs = ref.data[:, ref.columns.index(f"{coord}_moment")]
        out.append(
            (f"hip.id.{coord}_rms", float(np.sqrt(np.mean((ours - theirs) ** 2)) / measured.mass_kg), "Nm/kg")
        )
    jr = np.genfromtxt(SHARED / "hip_r_contact_opensim.csv", delimiter=",", names=True)
    stance = (jr["time"] >= 0.6323) & (jr["time"] <= 1.401)
    F_ref = np.stack([jr["Fx_femur"], jr["Fy_femur"], jr["Fz_femur"]], 1)[stance]
    F = np.stack(
        [np.interp(jr["time"], measured.time_s, measured.hip_force_on_head_femur_N[:, k]) for k in range(3)],
        1,
    )[stance]
    peak_error = np.linalg.norm(F, axis=1).max() / np.linalg.norm(F_ref, axis=1).max() - 1.0
    cosine = np.sum(F * F_ref, 1) / np.linalg.norm(F, axis=1) / np.linalg.norm(F_ref, axis=1)
    angle = np.degrees(np.arccos(np.clip(cosine, -1, 1)))
    out += [
        ("hip.jr.stance_peak_error", 100.0 * float(peak_error), "%"),
        ("hip.jr.stance_rms", float(np.sqrt(np.mean(np.sum((F - F_ref) ** 2, 1))) / BW_N), "BW"),
        ("hip.jr.stance_angle_mean", float(angle.mean()), "deg"),
        ("hip.jr.stance_angle_max", float(angle.max()), "deg"),
    ]
    keep = np.isin(estimated.time_s, measured.time_s)  # measured run: where the plates have data
    double = estimated.support[keep].all(axis=1)
    a = np.concatenate([estimated.grf_force_N[s][keep][double, 1] for s in "rl"])
    b = np.concatenate([measured.grf_force_N[s][double, 1] for s in "rl"])
    out.append(("hip.grf.double_support_vertical_r", float(np.corrcoef(a, b)[0, 1]), "-"))
    dF = estimated.hip_force_on_head_femur_N[keep][double] - measured.hip_force_on_head_femur_N[double]
    out.append(
        ("hip.grf.double_support_hip_force_rms", float(np.sqrt(np.mean(np.sum(dF**2, 1))) / BW_N), "BW")
    )
    if balance != "leg" or geometry != "model":  # inverse dynamics and GRF figures do not depend on these
        out = [
            (name, value, unit)
            for name, value, unit in out
            if name.startswith(("hip.jr", "hip.grf.double_support_hip"))
        ]
    return [(name + suffix, value, unit) for name, value, unit in out]


STS = SHARED.parent / "opencap-sit-to-stand"


def _real_sit_to_stand() -> list[tuple[str, float, str]]:
    """The recorded OpenCap rises (estimated ground and seat reactions): the peak hip force in the
    second after each seat-off (BW; OrthoLoad standing up 1.72–3.90, median 1.86) and the run time."""
    import time

    from engine.inverse import hip_forces

    if not STS.is_dir():
        return []
    start = time.perf_counter()
    result = hip_forces(STS / "STS1.mot", model_osim=STS / "LaiArnoldModified2017_poly_withArms_weldHand_scaled.osim")
    seconds = time.perf_counter() - start
    bw = result.hip_force_magnitude_bw
    peaks = [float(bw[(result.time_s >= t) & (result.time_s < t + 1.0)].max()) for t in result.seat_off_s]
    return [(f"hip.sts.real_peak_after_seat_off_{k}", v, "BW") for k, v in enumerate(peaks, 1)] + [
        ("hip.sts.real_1336frames", seconds, "s")
    ]


def _plates() -> list[tuple[str, float, str]]:
    """The measured-plate sit-to-stand of OpenCap LabValidation subject 4:
    ``tools/inverse/plates_validation.py``'s figures (peak after seat-off and RMS against OpenSim 4.6's
    golden and against its run without the 1 % activation floor, our ground-reaction estimate against
    the plates), worst over the trials first."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "tools" / "inverse" / "plates_validation.py"
    spec = importlib.util.spec_from_file_location("plates_validation", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    if not module.DATA.is_dir():
        return []
    return module.figures()


def run() -> list[tuple[str, float, str]]:
    from engine.inverse import HipForcesSettings, hip_forces

    if not SHARED.is_dir():
        print(f"bench_inverse: shared data not found at {SHARED}; skipped")
        return []
    with tempfile.TemporaryDirectory() as tmp:
        motion = _thousand_frame_motion(Path(tmp))
        kw = {"model_osim": SHARED / "subject01_simbody.osim"}
        measured = _median_time(lambda: hip_forces(motion, grf_mot=SHARED / "subject01_walk1_grf.mot",
                                                   grf_xml=SHARED / "subject01_walk1_grf.xml", **kw))  # fmt: skip
        estimated = _median_time(lambda: hip_forces(motion, **kw))
        hip_only = _median_time(lambda: hip_forces(motion, grf_mot=SHARED / "subject01_walk1_grf.mot",
                                                   grf_xml=SHARED / "subject01_walk1_grf.xml", **kw, settings=HipForcesSettings(balance="hip")))  # fmt: skip
        fitted = _median_time(lambda: hip_forces(motion, grf_mot=SHARED / "subject01_walk1_grf.mot",
                                                 grf_xml=SHARED / "subject01_walk1_grf.xml", **kw, settings=HipForcesSettings(muscle_geometry="fit")))  # fmt: skip
    figures = [
        ("hip.forces.1000frames", measured, "s"),
        ("hip.forces.1000frames_estimated_grf", estimated, "s"),
        ("hip.forces.1000frames_hip_only", hip_only, "s"),
        ("hip.forces.1000frames_fit_paths", fitted, "s"),
    ]
    figures += _validation() + _validation("hip") + _validation(geometry="fit") + _real_sit_to_stand() + _plates()
    print(f"{'figure':45s} {'value':>10s} unit")
    for name, value, unit in figures:
        print(f"{name:45s} {value:10.4f} {unit}")
    return figures


if __name__ == "__main__":
    for name, value, unit in run():
        print(f"BENCH {name} {value:.6g} {unit}")
