"""Figures of the measured-plate sit-to-stand (OpenCap LabValidation subject 4), printed for
docs/validation.md ("Hip inverse dynamics: real sit-to-stand") and returned to ``bench/bench_inverse.py``.

    PYTHONPATH=. .venv/bin/python tools/inverse/plates_validation.py [--knee]

Per trial (STS1, STSweakLegs1, STSAsym1) and hip: seat-offs found from the data, the peak hip
force of each rise (seat-off to standing, measured plates, seat estimated before seat-off);
against OpenSim 4.6 (``tests/engine/inverse/data/sts_plates/opensim_<trial>.json``, from
``make_opensim_plates_sts_golden.py``): peak error and RMS over the rising frames; our
ground-reaction estimate (no plates) against the plates after seat-off: per-foot vertical force
RMS (%BW), centre of pressure RMS (cm, frames where both put > 10 % BW on that foot) and the hip
force from estimated vs measured reactions (RMS, BW).
"""

from __future__ import annotations

import json
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# Kutzner 2010's standing-up peak (instrumented knees), BW: one source, the knee page's statements
from engine.knee.validation_statements import KUTZNER_STANDING_UP_BW

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT.parent / "shared" / "data" / "opencap-labvalidation-subject4"
MODEL = DATA / "Models" / "optimized_scale_and_markers.osim"
GOLDEN = ROOT / "tests" / "engine" / "inverse" / "data" / "sts_plates"
TRIALS = ("STS1", "STSweakLegs1", "STSAsym1")
#: golden suffix of OpenSim's SO with every muscle's activation bound at 0 instead of the model's 1 %
#: floor (``make_opensim_plates_sts_golden.py --min-activation 0``; docs/validation.md)
WITHOUT_FLOOR = "_min_activation_0"


def feet_setup_xml(trial: str) -> str:
    """The ExternalLoads setup a user writes for these plates: plate 1 → calcn_r, plate 2 → calcn_l."""
    forces = "".join(f"""
      <ExternalForce name="ForcePlate{k}">
        <applied_to_body>{body}</applied_to_body>
        <force_expressed_in_body>ground</force_expressed_in_body>
        <point_expressed_in_body>ground</point_expressed_in_body>
        <force_identifier>ground_force_{k}_v</force_identifier>
        <point_identifier>ground_force_{k}_p</point_identifier>
        <torque_identifier>ground_force_{k}_m</torque_identifier>
      </ExternalForce>""" for k, body in ((1, "calcn_r"), (2, "calcn_l")))
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<OpenSimDocument Version="40000">
  <ExternalLoads name="{trial}_feet">
    <objects>{forces}
    </objects>
    <datafile>{trial}_grf.mot</datafile>
  </ExternalLoads>
</OpenSimDocument>
"""


@dataclass
class TrialRuns:
    trial: str
    measured: dict  # side "right"/"left" -> HipForcesResult with the plates
    estimated: dict  # side -> HipForcesResult with estimated ground and seat reactions


def run_trial(trial: str, sides=("right", "left")) -> TrialRuns:
    from engine.inverse import HipForcesSettings, hip_forces

    with tempfile.TemporaryDirectory() as tmp:
        setup = Path(tmp) / f"{trial}_feet.xml"
        setup.write_text(feet_setup_xml(trial))
        motion = DATA / "IK" / f"{trial}_ik.mot"
        measured = {s: hip_forces(motion, HipForcesSettings(side=s), grf_mot=DATA / "ID" / f"{trial}_grf.mot",
                                  grf_xml=setup, model_osim=MODEL) for s in sides}  # fmt: skip
    estimated = {s: hip_forces(motion, HipForcesSettings(side=s), model_osim=MODEL) for s in sides}
    return TrialRuns(trial, measured, estimated)


def rising(result) -> np.ndarray:
    return result.phase == "rising"


def opensim_comparison(result, golden: dict) -> dict:
    """Our hip force against OpenSim's on the golden's frames: per-rise peak error (%) and RMS (BW)
    over the rising frames; the left hip mirrored into the right-hip frame as ours."""
    side = result.side[0]
    theirs = np.array(golden[f"hip_{side}_on_femur_femur_N"])
    if side == "l":
        theirs[:, 2] *= -1.0
    time = np.array(golden["time_s"])
    failed = np.array(golden["failed_time_s"])
    solved = np.array([failed.size == 0 or np.abs(failed - t).min() > 0.004 for t in time])
    ours = np.stack([np.interp(time, result.time_s, result.hip_force_on_head_femur_N[:, k]) for k in range(3)], 1)
    phase = result.phase[np.clip(np.searchsorted(result.time_s, time - 1e-6), 0, result.n_frames - 1)]
    bw = result.body_weight_N
    mask = (phase == "rising") & solved
    errors, peaks = [], []
    for t_off, _, _ in result.rise_peaks():
        k = int(np.searchsorted(result.time_s, t_off - 1e-9))
        stop = k
        while stop < result.n_frames and result.phase[stop] == "rising":
            stop += 1
        window = mask & (time >= t_off - 1e-6) & (time < result.time_s[min(stop, result.n_frames - 1)])
        if not window.any():
            continue
        a, b = (np.linalg.norm(f[window], axis=1).max() / bw for f in (ours, theirs))
        peaks.append((a, b))
        errors.append(100.0 * (a - b) / b)
    rms = float(np.sqrt(np.mean(np.sum((ours - theirs)[mask] ** 2, axis=1))) / bw)
    cosine = np.sum(ours * theirs, axis=1) / np.linalg.norm(ours, axis=1) / np.linalg.norm(theirs, axis=1)
    angle = float(np.median(np.degrees(np.arccos(np.clip(cosine[mask], -1.0, 1.0)))))
    return {"peaks_ours_theirs_bw": peaks, "peak_error_pct": errors, "rms_bw": rms, "median_angle_deg": angle,
            "frames": int(mask.sum()), "unsolved": int((~solved).sum())}  # fmt: skip


def grf_comparison(measured, estimated, phases=("rising", "standing")) -> dict:
    """Estimated against measured reactions after seat-off: the frames in ``phases`` (found from the
    plates), by default the rise and the standing until the subject leaves the upright height
    (``"sitting"``, the descent onto the chair, is compared separately in the docs)."""
    after = np.isin(measured.phase, phases)
    bw = measured.body_weight_N
    out = {}
    for side in ("r", "l"):
        fm, fe = measured.grf_force_N[side][:, 1], estimated.grf_force_N[side][:, 1]
        out[f"vertical_rms_pctBW_{side}"] = float(100 * np.sqrt(np.mean((fm - fe)[after] ** 2)) / bw)
        both = after & (fm > 0.1 * bw) & (fe > 0.1 * bw)
        d = (measured.grf_cop_m[side] - estimated.grf_cop_m[side])[both][:, [0, 2]]
        out[f"cop_rms_cm_{side}"] = float(100 * np.sqrt(np.mean(np.sum(d**2, axis=1))))
        out[f"cop_bias_cm_{side}"] = (100 * d.mean(axis=0)).round(1).tolist()
    feet = measured.grf_force_N["r"][:, 1] + measured.grf_force_N["l"][:, 1]
    # the sagittal pelvis residual over the feet's force: how far the plates' centre of pressure is
    # from where the motion and the model's inertia put it (the estimate puts it there)
    shift = np.abs(measured.pelvis_residuals["pelvis_tilt"]) / np.maximum(feet, 0.1 * bw)
    out["residual_cop_shift_cm_rising"] = float(100 * np.median(shift[rising(measured)]))
    diff = measured.hip_force_on_head_femur_N - estimated.hip_force_on_head_femur_N
    out["hip_rms_bw"] = float(np.sqrt(np.mean(np.sum(diff[after] ** 2, axis=1))) / bw)
    rise = rising(measured)
    out["hip_rms_bw_rising"] = float(np.sqrt(np.mean(np.sum(diff[rise] ** 2, axis=1))) / bw)
    return out


#: every 5th frame (20 Hz) of the 100 Hz recording for the 12-DoF knee
KNEE_STEP = 5


@dataclass
class KneeRises:
    trial: str
    side: str
    result: object  # engine.knee.recorded.RecordedKneeResult
    time_s: np.ndarray
    knee_flexion_moment_Nm: np.ndarray
    generalised_knee_force_Nm: np.ndarray  # the inverse dynamics' knee_angle generalised force
    rises: list  # (seat-off s, peak BW, time of the peak s, knee flexion at the peak deg)


def knee_rises(trial: str = "STS1", side: str = "right") -> KneeRises:
    """The 12-DoF knee (DM implant, ``dm`` ligaments) on a measured-plate trial
    (``engine.knee.recorded``): per rise, the peak total tibiofemoral force from seat-off to 1 s after."""
    import dataclasses

    from engine.inverse import HipForcesSettings
    from engine.inverse.pipeline import recorded_dynamics
    from engine.knee.recorded import recorded_knee, recorded_leg_motion

    with tempfile.TemporaryDirectory() as tmp:
        setup = Path(tmp) / f"{trial}_feet.xml"
        setup.write_text(feet_setup_xml(trial))
        rec = recorded_dynamics(DATA / "IK" / f"{trial}_ik.mot", HipForcesSettings(side=side),
                                grf_mot=DATA / "ID" / f"{trial}_grf.mot", grf_xml=setup, model_osim=MODEL)
    motion, body = recorded_leg_motion(rec, side[0])
    k = np.arange(0, motion.time_s.size, KNEE_STEP)
    motion = dataclasses.replace(motion, **{f.name: getattr(motion, f.name)[k] for f in dataclasses.fields(motion)
                                            if isinstance(getattr(motion, f.name), np.ndarray)})  # fmt: skip
    result = recorded_knee(motion, body)
    total = result.total_force_bw()
    rises = []
    for t_off in rec.seated.phases.seat_off_s:
        w = np.flatnonzero((motion.time_s >= t_off) & (motion.time_s <= t_off + 1.0))
        j = w[np.nanargmax(total[w])]
        rises.append((t_off, float(total[j]), float(motion.time_s[j]), float(np.degrees(motion.knee_flexion_rad[j]))))
    return KneeRises(trial, side, result, motion.time_s, motion.knee_flexion_moment_Nm,
                     rec.dynamics.generalized_forces[f"knee_angle_{side[0]}"][k], rises)


def knee_figures() -> list[tuple[str, float, str]]:
    """BENCH lines of the knee on STS1: each knee's median and largest rise peak and the median's
    distance to Kutzner 2010's standing-up mean."""
    lines = []
    for side in ("right", "left"):
        knee = knee_rises("STS1", side)
        peaks = [p for _, p, _, _ in knee.rises]
        median = float(np.median(peaks))
        lines += [(f"knee.plates.STS1.{side}.peak_after_seatoff_median_BW", median, "BW"),
                  (f"knee.plates.STS1.{side}.peak_after_seatoff_max_BW", float(np.max(peaks)), "BW"),
                  (f"knee.plates.STS1.{side}.median_vs_kutzner_pct", 100 * (median / KUTZNER_STANDING_UP_BW - 1), "%")]
    return lines


def figures() -> list[tuple[str, float, str]]:
    """BENCH lines: per-trial figures of the right hip and their worst over the trials."""
    lines = []
    worst: dict[str, float] = {}
    for trial in TRIALS:
        runs = run_trial(trial, sides=("right",))
        m, e = runs.measured["right"], runs.estimated["right"]
        peaks = [p for _, p, _ in m.rise_peaks()]
        lines.append((f"hip.plates.{trial}.peak_after_seatoff_median_BW", float(np.median(peaks)), "BW"))
        lines.append((f"hip.plates.{trial}.peak_after_seatoff_max_BW", float(np.max(peaks)), "BW"))
        golden_file = GOLDEN / f"opensim_{trial}.json"
        if golden_file.is_file():
            c = opensim_comparison(m, json.loads(golden_file.read_text()))
            err = float(np.max(np.abs(c["peak_error_pct"])))
            lines.append((f"hip.plates.{trial}.peak_after_seatoff_err_pct", err, "%"))
            lines.append((f"hip.plates.{trial}.rms_vs_opensim_BW", c["rms_bw"], "BW"))
            worst["peak_after_seatoff_err_pct"] = max(worst.get("peak_after_seatoff_err_pct", 0.0), err)
            worst["rms_vs_opensim_BW"] = max(worst.get("rms_vs_opensim_BW", 0.0), c["rms_bw"])
        free_file = GOLDEN / f"opensim_{trial}{WITHOUT_FLOOR}.json"
        if free_file.is_file():  # OpenSim's SO with every activation bound at 0, as ours (eq. 3.15)
            c = opensim_comparison(m, json.loads(free_file.read_text()))
            err = float(np.max(np.abs(c["peak_error_pct"])))
            lines.append((f"hip.plates.{trial}.peak_after_seatoff_err_vs_opensim_without_floor_pct", err, "%"))
            lines.append((f"hip.plates.{trial}.rms_vs_opensim_without_floor_BW", c["rms_bw"], "BW"))
            for key, value in (("peak_after_seatoff_err_vs_opensim_without_floor_pct", err),
                               ("rms_vs_opensim_without_floor_BW", c["rms_bw"])):
                worst[key] = max(worst.get(key, 0.0), value)
        g = grf_comparison(m, e)
        for key, unit in (("vertical_rms_pctBW", "%BW"), ("cop_rms_cm", "cm")):
            value = max(g[f"{key}_r"], g[f"{key}_l"])
            lines.append((f"hip.plates.{trial}.grf_{key}" if key != "cop_rms_cm" else f"hip.plates.{trial}.{key}", value, unit))
            name = f"grf_{key}" if key != "cop_rms_cm" else key
            worst[name] = max(worst.get(name, 0.0), value)
        lines.append((f"hip.plates.{trial}.hip_estimated_vs_measured_rms_BW", g["hip_rms_bw"], "BW"))
        worst["hip_estimated_vs_measured_rms_BW"] = max(worst.get("hip_estimated_vs_measured_rms_BW", 0.0), g["hip_rms_bw"])
    return [(f"hip.plates.{k}", v, u) for k, v, u in
            ((k, v, "%" if k.endswith("pct") else "%BW" if k.endswith("pctBW") else "cm" if k.endswith("cm") else "BW")
             for k, v in worst.items())] + lines + knee_figures()  # fmt: skip


def main() -> None:
    for trial in TRIALS:
        runs = run_trial(trial)
        for side in ("right", "left"):
            m, e = runs.measured[side], runs.estimated[side]
            rises = m.rise_peaks()
            print(f"\n{trial} {side} hip: seat-offs " + ", ".join(f"{t:.2f}" for t, _, _ in rises) + " s")
            for t_off, peak, t_peak in rises:
                k = int(np.searchsorted(m.time_s, t_peak))
                print(f"  rise at {t_off:.2f}: peak {peak:.2f} BW at +{t_peak - t_off:.2f} s, hip flexion "
                      f"{m.hip_flexion_deg[k]:.0f} deg, extension moment {-m.hip_moment_Nm[k, 0] / m.mass_kg:.2f} N·m/kg")  # fmt: skip
            est = e.rise_peaks()
            print("  estimated reactions: seat-offs " + ", ".join(f"{t:.2f}" for t, _, _ in est)
                  + "; peaks " + ", ".join(f"{p:.2f}" for _, p, _ in est) + " BW")  # fmt: skip
            for label, suffix in (("vs OpenSim", ""), ("vs OpenSim without its 1 % activation floor", WITHOUT_FLOOR)):
                golden_file = GOLDEN / f"opensim_{trial}{suffix}.json"
                if not golden_file.is_file():
                    continue
                c = opensim_comparison(m, json.loads(golden_file.read_text()))
                print(f"  {label}: peaks (ours/theirs) " + ", ".join(f"{a:.2f}/{b:.2f}" for a, b in c["peaks_ours_theirs_bw"])
                      + " BW; errors " + ", ".join(f"{x:+.0f}" for x in c["peak_error_pct"])
                      + f" %; RMS {c['rms_bw']:.2f} BW over {c['frames']} rising frames; direction median {c['median_angle_deg']:.1f} deg;"
                      f" {c['unsolved']} frames without OpenSim solution")  # fmt: skip
            g = grf_comparison(m, e)
            d = grf_comparison(m, e, ("sitting",))
            print(f"  estimate vs plates while sitting down: vertical {d['vertical_rms_pctBW_r']:.1f}/{d['vertical_rms_pctBW_l']:.1f} %BW,"
                  f" CoP {d['cop_rms_cm_r']:.1f}/{d['cop_rms_cm_l']:.1f} cm, hip {d['hip_rms_bw']:.2f} BW")  # fmt: skip
            print("  estimate vs plates after seat-off: " + ", ".join(f"{k} {v}" if isinstance(v, list) else f"{k} {v:.2f}" for k, v in g.items()))
            k = [int(np.searchsorted(m.time_s, t)) for _, _, t in rises]
            print("  at the measured peaks: CoP x (m) plates " + ", ".join(f"{m.grf_cop_m[side[0]][j, 0]:.3f}" for j in k)
                  + " estimate " + ", ".join(f"{e.grf_cop_m[side[0]][j, 0]:.3f}" for j in k)
                  + "; hip extension moment (N·m/kg) plates " + ", ".join(f"{-m.hip_moment_Nm[j, 0] / m.mass_kg:.2f}" for j in k)
                  + " estimate " + ", ".join(f"{-e.hip_moment_Nm[j, 0] / e.mass_kg:.2f}" for j in k)
                  + "; estimated hip force there " + ", ".join(f"{e.hip_force_magnitude_bw[j]:.2f}" for j in k) + " BW")  # fmt: skip


def main_knee() -> None:
    for side in ("right", "left"):
        knee = knee_rises("STS1", side)
        r = knee.result
        print(f"\nSTS1 {side} knee (12-DoF, DM implant, dm ligaments, planar load, {KNEE_STEP * 10} ms frames): "
              f"{r.status} after {r.iterations} passes, {int(np.sum(r.frames.converged))}/{r.frames.converged.size} "
              "frames converged")
        for t_off, peak, t_peak, flexion in knee.rises:
            print(f"  rise at {t_off:.2f}: peak {peak:.2f} BW at +{t_peak - t_off:.2f} s, knee flexion {flexion:.0f} deg "
                  f"({100 * (peak / KUTZNER_STANDING_UP_BW - 1):+.0f} % vs Kutzner 2010's {KUTZNER_STANDING_UP_BW} BW)")
        d = knee.knee_flexion_moment_Nm - knee.generalised_knee_force_Nm
        print(f"  planar knee moment vs the inverse dynamics' knee_angle force: RMS {np.sqrt(np.mean(d**2)):.2f} N·m, "
              f"peak extension {-knee.knee_flexion_moment_Nm.min():.1f} N·m "
              f"({-knee.knee_flexion_moment_Nm.min() / r.body.mass_kg:.2f} N·m/kg)")


if __name__ == "__main__":
    main_knee() if sys.argv[1:] == ["--knee"] else main()
