"""OFFLINE: the recorded OpenCap sit-to-stand (``../shared/data/opencap-sit-to-stand``) against
OrthoLoad and against the predictive engine, for docs/validation.md.

    .venv/bin/python tools/inverse/sts_validation.py [--json OUT.json]

1. ``hip_forces`` on STS1 with the subject's Lai–Arnold model, estimated ground and seat
   reactions: the peak hip contact force in the second after each detected seat-off, against the
   OrthoLoad standing-up peaks (``../shared/data/orthoload-hip-peaks``).
2. The predicted healthy sit-to-stand for the subject's height (the Lai–Arnold femur length
   scaled to the Rajagopal model's 1.70 m, the pipeline's own length scale) and mass 79.4 kg,
   against each recorded rise, both time-normalised from the start of trunk flexion to standing
   (recorded: the last frame before seat-off with the forward trunk lean rising slower than
   5 °/s, to the pelvis reaching 98 % of its rise; predicted: 0 s to ``duration_s``, the centre
   of mass at 98 % of its rise): RMS difference of hip, knee and ankle flexion, pelvis tilt
   (anterior +) and lumbar flexion, and the peak hip flexion (as the thesis's Fig. 5.7).
3. ``arthroplan hip optimise`` on the recorded rises and on the prediction: the optimum cup.
4. With ``--lai-paths FILE.npz`` (``make_opensim_lai_paths.py``, every frame): the peaks again
   with OpenSim's own wrapped Lai–Arnold paths lumped into the engine's units instead of the
   fitted Rajagopal paths the pipeline falls back to (this offline check replaces the private
   ``pipeline._model_paths``).
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]  # the repository
SHARED = ROOT.parent / "shared" / "data"
STS = SHARED / "opencap-sit-to-stand"
MOTION, MODEL = STS / "STS1.mot", STS / "LaiArnoldModified2017_poly_withArms_weldHand_scaled.osim"
MASS_KG = 79.4
#: recorded → predicted coordinate and sign (OpenSim: pelvis_tilt + = posterior, lumbar_extension + = extension)
JOINTS = {"hip": ("hip_flexion_r", 1.0), "knee": ("knee_angle_r", 1.0), "ankle": ("ankle_angle_r", 1.0),
          "pelvis": ("pelvis_tilt", -1.0), "lumbar": ("lumbar_extension", -1.0)}  # fmt: skip
SAMPLES = 101


def orthoload_standing_up_bw() -> np.ndarray:
    with open(SHARED / "orthoload-hip-peaks" / "orthoload_hip_peaks.csv") as f:
        return np.array([float(r["resultant_pBW"]) / 100 for r in csv.DictReader(f) if r["activity"] == "SU"])


def recorded_peaks(result) -> list[dict]:
    """Per seat-off: the peak hip force (BW) in the following second and when it occurs."""
    out = []
    bw = result.hip_force_magnitude_bw
    for t0 in result.seat_off_s:
        window = (result.time_s >= t0) & (result.time_s < t0 + 1.0)
        i = int(np.flatnonzero(window)[np.argmax(bw[window])])
        out.append({"seat_off_s": t0, "peak_bw": float(bw[i]), "after_s": float(result.time_s[i] - t0)})
    return out


def recorded_rises(motion, seat_off_s: list[float]) -> list[tuple[int, int]]:
    """(start, end) frame of each rise: start of trunk flexion → 98 % of the pelvis rise."""
    t = motion.time_s
    c = {k: np.rad2deg(v) for k, v in motion.coordinates.items()}
    lean = -(c["pelvis_tilt"] + c["lumbar_extension"])  # forward trunk lean in ground, deg
    rate = np.gradient(lean, t)
    ty = motion.coordinates["pelvis_ty"]
    rises = []
    for t0 in seat_off_s:
        k = int(np.searchsorted(t, t0))
        start = k
        while start > 0 and rate[start] >= 5.0 or start == k:
            start -= 1
        after = (t >= t0) & (t < t0 + 1.5)
        seated, standing = ty[k], ty[after].max()
        end = int(np.flatnonzero(after & (ty >= seated + 0.98 * (standing - seated)))[0])
        rises.append((start, end))
    return rises


def _normalised(time_s: np.ndarray, values: np.ndarray, t0: float, t1: float) -> np.ndarray:
    return np.interp(np.linspace(t0, t1, SAMPLES), time_s, values)


def opensim_paths_peaks(npz: Path) -> list[dict]:
    """The peaks with OpenSim's wrapped Lai–Arnold paths (item 4 of the module docstring)."""
    from engine import muscles
    from engine.inverse import HipForcesSettings, hip_forces
    from engine.inverse import pipeline
    from engine.inverse.muscle_paths import lumped_geometry, read_muscle_paths
    from engine.inverse.strengths import model_units

    data = np.load(npz)
    paths = read_muscle_paths(MODEL)
    unit_names = muscles.unit_names(muscles.RECORDED_UNIT_SET)  # the units hip_forces uses
    _, members = model_units({n: p.max_isometric_force_N for n, p in paths.items()}, "r", muscles.RECORDED_UNIT_SET)
    names, coordinates = list(data["muscles"]), list(data["coordinates"])

    def units(chosen, wanted):
        columns = [coordinates.index(c) for c in wanted]
        return lumped_geometry(paths, {u: members[u] for u in chosen}, names, data["length_m"],
                               data["moment_arm_m"][:, :, columns], data["pull_femur"], wanted)  # fmt: skip

    hip = units(unit_names, ("hip_flexion_r", "hip_adduction_r", "hip_rotation_r", "knee_angle_r"))
    leg = units([u for u in members if u not in unit_names], ("knee_angle_r", "ankle_angle_r"))
    original = pipeline._model_paths
    pipeline._model_paths = lambda *args: (hip, leg)
    try:
        result = hip_forces(MOTION, HipForcesSettings(side="right"), model_osim=MODEL)
    finally:
        pipeline._model_paths = original
    return recorded_peaks(result)


def compare_with_prediction(result=None) -> dict:
    """Part 2: the predicted healthy sit-to-stand for the subject's size against each recorded rise
    (``result``: ``hip_forces`` on STS1, for its seat-offs; computed when not given). Returns
    ``height_m``, ``predicted`` (the solution's JSON), ``solution``, ``predicted_peak_hip_flexion_deg``
    and ``rises`` (per rise: ``start_s``, ``end_s``, ``rms_deg`` and ``mean_difference_deg`` per joint,
    ``peak_hip_flexion_deg``). ``engine.predictive.plausibility.MOTION_COMPARISONS`` states these
    figures to the surgeon; ``tests/engine/predictive/test_motion_comparison.py`` checks them."""
    sys.path.insert(0, str(ROOT))
    from engine import muscles
    from engine.inverse import HipForcesSettings, hip_forces
    from engine.inverse.pipeline import RAJAGOPAL_FEMUR_LENGTH_M, femur_length_m, load_model
    from engine.inverse.readers import read_motion
    from engine.predictive.body import PatientBody
    from engine.predictive.problems import solve_sit_to_stand

    if result is None:
        result = hip_forces(MOTION, HipForcesSettings(side="right"), model_osim=MODEL)
    model, _ = load_model(MODEL, None, None)
    height_m = muscles.MODEL_HEIGHT_M * femur_length_m(model, "r") / RAJAGOPAL_FEMUR_LENGTH_M
    solution = solve_sit_to_stand(PatientBody(round(height_m, 2), MASS_KG))
    predicted = json.loads(solution.to_json())
    series = predicted["series"]
    pt = np.array(series["time_s"])
    pa = {k: np.array(v) for k, v in series["joint_angles_deg"].items()}
    pa["pelvis"] = pa["ankle"] - pa["knee"] + pa["hip"]  # pelvis forward lean (model.py)
    pred = {j: _normalised(pt, pa[j], 0.0, predicted["duration_s"]) for j in JOINTS}

    motion = read_motion(MOTION)
    rows = []
    for start, end in recorded_rises(motion, list(result.seat_off_s)):
        t = motion.time_s
        rec = {j: sign * _normalised(t, np.rad2deg(motion.coordinates[name]), t[start], t[end])
               for j, (name, sign) in JOINTS.items()}  # fmt: skip
        rows.append({"start_s": float(t[start]), "end_s": float(t[end]),
                     "rms_deg": {j: float(np.sqrt(np.mean((rec[j] - pred[j]) ** 2))) for j in JOINTS},
                     "mean_difference_deg": {j: float(np.mean(rec[j] - pred[j])) for j in JOINTS},
                     "peak_hip_flexion_deg": float(rec["hip"].max())})  # fmt: skip
    return {"height_m": float(height_m), "predicted": predicted, "solution": solution, "rises": rows,
            "predicted_peak_hip_flexion_deg": float(pred["hip"].max())}


def main() -> int:
    sys.path.insert(0, str(ROOT))
    from engine.inverse import HipForcesSettings, hip_forces

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path)
    parser.add_argument("--lai-paths", type=Path, help="make_opensim_lai_paths.py output (every frame)")
    args = parser.parse_args()

    result = hip_forces(MOTION, HipForcesSettings(side="right"), model_osim=MODEL)
    peaks = recorded_peaks(result)
    orthoload = orthoload_standing_up_bw()
    median = float(np.median(orthoload))
    print(f"OrthoLoad standing up: {orthoload.min():.2f}–{orthoload.max():.2f} BW, median {median:.2f} (n = {len(orthoload)})")
    for p in peaks:
        print(f"seat-off {p['seat_off_s']:.2f} s: peak {p['peak_bw']:.2f} BW at +{p['after_s']:.2f} s"
              f" ({p['peak_bw'] / median:.2f} × median)")  # fmt: skip
    for note in result.notes:
        print("note:", note)
    with_opensim_paths = opensim_paths_peaks(args.lai_paths) if args.lai_paths else []
    for p in with_opensim_paths:
        print(f"with OpenSim's Lai–Arnold paths: seat-off {p['seat_off_s']:.2f} s: peak {p['peak_bw']:.2f} BW")

    compared = compare_with_prediction(result)
    height_m, predicted, rows, solution = (compared["height_m"], compared["predicted"], compared["rises"],
                                           compared["solution"])
    if not predicted["converged"]:
        print("the prediction did not converge")
        return 1
    print(f"predicted for {height_m:.2f} m, {MASS_KG} kg: duration {predicted['duration_s']:.2f} s, "
          f"peak hip flexion {compared['predicted_peak_hip_flexion_deg']:.1f}°, "
          f"peak hip force {predicted['peak_hip_contact_force_bw']:.2f} BW")
    print("rise | start–end s | RMS (mean rec − pred) deg: " + " | ".join(JOINTS) + " | peak hip flexion")
    for k, r in enumerate(rows, 1):
        cells = " | ".join(f"{r['rms_deg'][j]:.1f} ({r['mean_difference_deg'][j]:+.1f})" for j in JOINTS)
        print(f"{k} | {r['start_s']:.2f}–{r['end_s']:.2f} | {cells} | {r['peak_hip_flexion_deg']:.1f}")

    with tempfile.TemporaryDirectory() as tmp:
        recorded_csv, predicted_csv = Path(tmp) / "recorded.csv", Path(tmp) / "predicted.csv"
        recorded_csv.write_text(result.frames_csv_text())
        solution.to_frames_csv(predicted_csv)
        optima = {}
        for name, frames in (("recorded", recorded_csv), ("predicted", predicted_csv)):
            out = subprocess.run([sys.executable, "-m", "engine.cli", "hip", "optimise", "--frames", str(frames),
                                  "--side", "right", "--json"], capture_output=True, text=True, cwd=ROOT, check=True)  # fmt: skip
            best = json.loads(out.stdout)["optima"]
            optima[name] = {k: {f: best[k][f] for f in ("anteversion", "inclination", "aid", "aed")} for k in best}
            print(name, "optima:", optima[name])
    if args.json:
        args.json.write_text(json.dumps({"peaks": peaks, "orthoload_bw": orthoload.tolist(), "rises": rows,
                                         "height_m": height_m, "predicted_duration_s": predicted["duration_s"],
                                         "predicted_peak_hip_flexion_deg": compared["predicted_peak_hip_flexion_deg"],
                                         "optima": optima, "notes": result.notes,
                                         "peaks_with_opensim_lai_paths": with_opensim_paths}, indent=1))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
