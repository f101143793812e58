"""OFFLINE (needs ``opensim==4.6``, installed by ``make bench``): OpenSim's own static optimisation
and joint reaction on the measured-plate sit-to-stand trials of OpenCap LabValidation subject 4.

    .venv/bin/python tools/inverse/make_opensim_plates_sts_golden.py [--trials STS1 ...] [--min-activation 0]

Same model (``Models/optimized_scale_and_markers.osim``, Rajagopal with its 80 wrapped muscles),
same motion (``IK/<trial>_ik.mot``, 6 Hz) and the same loads as ``hip_forces`` with measured
plates: plate 1 on ``calcn_r``, plate 2 on ``calcn_l`` (the shipped XML puts all on ``talus_r``),
and, before each seat-off found from the data, the engine's seat reaction on the femurs
(``engine/inverse/seat.py``) — written as one ExternalLoads ``.mot`` + ``.xml`` in a temporary
folder. StaticOptimization: exponent 3 (our eq. 3.13), no muscle physiology, the model's lumbar and
arm actuators with unbounded controls, pelvis residual actuators (optimal force 1000) and reserve
actuators of optimal force 1 N·m on every leg coordinate (a 10 N·m reserve costs as much as ten
muscles at full activation); then JointReaction of hip_r and hip_l on the femur, femur frame.

Each rise only (0.2 s before seat-off to 0.1 s after standing, every 2nd frame: OpenSim's SO
with wrapped paths is slow). Writes ``tests/engine/inverse/data/sts_plates/opensim_<trial>.json``
(forces rounded to 0.1 N) with the times OpenSim's optimiser found no solution and the largest
reserve per leg coordinate. Every muscle's activation is bounded below by the model's Millard
``minimum_activation`` (0.01), which OpenSim's SO takes as the lower bound; ``--min-activation 0``
bounds it at 0 instead (the problem of eq. 3.15, as ours) and writes
``opensim_<trial>_min_activation_0.json`` (docs/validation.md, "The RMS gap is OpenSim's 1 %
activation floor"); ~40–60 s a rise on the loaded machine.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
from pathlib import Path

import numpy as np
import opensim as osim
from make_opensim_real_sts_golden import _loads_files  # tools/inverse/, beside this script
from opensim_analyze import analyze_tool
from plates_validation import feet_setup_xml

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT.parent / "shared" / "data" / "opencap-labvalidation-subject4"
MODEL = DATA / "Models" / "optimized_scale_and_markers.osim"
OUT = ROOT / "tests" / "engine" / "inverse" / "data" / "sts_plates"
CUTOFF_HZ = 6.0
PELVIS = ("pelvis_tilt", "pelvis_list", "pelvis_rotation", "pelvis_tx", "pelvis_ty", "pelvis_tz")
PRE_S, POST_S = 0.2, 0.1  # each rise: from 0.2 s before seat-off to 0.1 s after standing
STEP = 2  # every 2nd frame (50 Hz): OpenSim's wrapped-path SO takes ~5 s a frame on the loaded machine
#: lower bound of every muscle's activation in the SO; None: the model's own (its Millard muscles'
#: minimum_activation, 0.01, which OpenSim's SO takes as the lower bound); ``--min-activation 0``
#: writes ``opensim_<trial>_min_activation_0.json`` (docs/validation.md: the floor's co-contraction)
MIN_ACTIVATION: float | None = None
LEG = ("hip_flexion", "hip_adduction", "hip_rotation", "knee_angle", "ankle_angle", "subtalar_angle", "mtp_angle")


def feet_setup(trial: str, folder: Path) -> Path:
    """The ExternalLoads setup a user writes for these plates (``plates_validation.feet_setup_xml``)."""
    path = folder / f"{trial}_feet.xml"
    path.write_text(feet_setup_xml(trial))
    return path


def _model() -> osim.Model:
    model = osim.Model(str(MODEL))
    forces = model.getForceSet()
    if MIN_ACTIVATION is not None:
        for i in range(forces.getSize()):
            muscle = osim.Millard2012EquilibriumMuscle.safeDownCast(forces.get(i))
            if muscle is not None:
                muscle.set_minimum_activation(MIN_ACTIVATION)
                muscle.setMinControl(MIN_ACTIVATION)
    for i in range(forces.getSize()):
        actuator = osim.CoordinateActuator.safeDownCast(forces.get(i))
        if actuator is not None:  # lumbar and arms: nothing else moves them
            actuator.setMinControl(-np.inf)
            actuator.setMaxControl(np.inf)
    names = [(c, 1000.0) for c in PELVIS] + [(f"{c}_{s}", 1.0) for s in "rl" for c in LEG]
    for c, optimal in names:
        actuator = osim.CoordinateActuator(c)
        actuator.setName(f"reserve_{c}")
        actuator.setOptimalForce(optimal)
        actuator.setMinControl(-np.inf)
        actuator.setMaxControl(np.inf)
        model.addForce(actuator)
    return model


def _window(run: str, motion_file: Path, xml: Path, t0: float, t1: float, work: Path, keep: list):
    """StaticOptimization + JointReaction over [t0, t1] on every STEP-th frame: (time, hip_r, hip_l
    on the femur in the femur frame, failed times, largest |reserve| per leg coordinate)."""
    log = work / "opensim.log"
    before = len(log.read_text()) if log.exists() else 0
    so = osim.StaticOptimization()
    so.setName("StaticOptimization")
    so.setStartTime(t0)
    so.setEndTime(t1)
    so.setStepInterval(STEP)
    so.setActivationExponent(3.0)
    so.setUseMusclePhysiology(False)
    so.setConvergenceCriterion(1e-4)
    so.setMaxIterations(200)
    if not analyze_tool(_model(), MODEL, so, run, motion_file, xml, t0, t1, work, CUTOFF_HZ, keep).run():
        raise RuntimeError("StaticOptimization failed")
    failed = [float(t.rstrip(".")) for t in re.findall(r"could not find a solution at time = ([0-9.]+)",
                                                         log.read_text()[before:])]  # fmt: skip
    forces_file = work / f"{run}_StaticOptimization_force.sto"
    forces = osim.TimeSeriesTable(str(forces_file))
    labels = list(forces.getColumnLabels())
    reserves = {c: float(np.abs(forces.getDependentColumn(f"reserve_{c}").to_numpy()).max())
                for c in (f"{c}_{s}" for s in "rl" for c in LEG) if f"reserve_{c}" in labels}  # fmt: skip
    jr = osim.JointReaction()
    jr.setName("JointReaction")
    jr.setStartTime(t0)
    jr.setEndTime(t1)
    jr.setStepInterval(STEP)
    jr.setForcesFileName(str(forces_file))
    for setter, values_ in ((jr.setJointNames, ("hip_r", "hip_l")), (jr.setOnBody, ("child",)),
                            (jr.setInFrame, ("child",))):  # fmt: skip
        array = osim.ArrayStr()
        for v in values_:
            array.append(v)
        setter(array)
    if not analyze_tool(_model(), MODEL, jr, f"{run}_JR", motion_file, xml, t0, t1, work, CUTOFF_HZ, keep).run():
        raise RuntimeError("JointReaction failed")
    table = osim.TimeSeriesTable(str(work / f"{run}_JR_JointReaction_ReactionLoads.sto"))

    def column(side: str) -> np.ndarray:
        return np.column_stack([table.getDependentColumn(f"hip_{side}_on_femur_{side}_in_femur_{side}_f{a}").to_numpy()
                                for a in "xyz"])  # fmt: skip

    return np.array(table.getIndependentColumn()), column("r"), column("l"), failed, reserves


def prepare(trial: str, work: Path) -> tuple[Path, Path, list[tuple[float, float]], object]:
    """The IK file, the ExternalLoads XML of the plates and the engine's seat reaction (in ``work``),
    each rise's window (0.2 s before seat-off to 0.1 s after standing) and the engine's model."""
    sys.path.insert(0, str(ROOT))
    from engine.inverse.dynamics import ExternalWrench
    from engine.inverse.filtering import smooth_and_differentiate
    from engine.inverse.pipeline import _measured_loads, load_model, map_motion
    from engine.inverse.readers import read_external_loads, read_motion
    from engine.inverse.seat import seat_reaction

    motion_file = DATA / "IK" / f"{trial}_ik.mot"
    setup = feet_setup(trial, work)
    model, _ = load_model(MODEL, None, None)
    motion = read_motion(motion_file)
    values, _ = map_motion(motion, model, "r")
    smooth = smooth_and_differentiate(motion.time_s, values, CUTOFF_HZ)
    q, qd, qdd = ({c: getattr(smooth, k)[:, i] for i, c in enumerate(model.coordinates)}
                  for k in ("value", "rate", "acceleration"))  # fmt: skip
    time_s = motion.time_s
    plates = _measured_loads(read_external_loads(DATA / "ID" / f"{trial}_grf.mot", setup), time_s)
    seat = seat_reaction(model, q, qd, qdd, time_s, plates)
    loads = plates + seat.loads
    # the same loads as the engine applies, sampled on the motion's frames
    xml = _loads_files(time_s, [ExternalWrench(w.body, w.force_ground_N, w.point_ground_m, w.torque_ground_Nm)
                                for w in loads], work)  # fmt: skip
    windows = [(max(float(time_s[0]), t_off - PRE_S), min(float(time_s[-1]), t_up + POST_S))
               for t_off, t_up in zip(seat.phases.seat_off_s, seat.phases.standing_s)]  # fmt: skip
    return motion_file, xml, windows, model, seat


def run(trial: str) -> Path:
    work = Path(tempfile.mkdtemp(prefix=f"opensim_plates_{trial}_"))
    osim.Logger.removeFileSink()
    osim.Logger.addFileSink(str(work / "opensim.log"))
    motion_file, xml, windows, model, seat = prepare(trial, work)
    keep: list = []
    time, right, left, failed, reserves = [], [], [], [], {}
    for k, (t0, t1) in enumerate(windows):
        t, r, l_, f, res = _window(f"{trial}_{k}", motion_file, xml, t0, t1, work, keep)
        time.append(t), right.append(r), left.append(l_), failed.extend(f)
        for c, v in res.items():
            reserves[c] = max(reserves.get(c, 0.0), v)
    time, right, left = np.concatenate(time), np.concatenate(right), np.concatenate(left)
    suffix = "" if MIN_ACTIVATION is None else f"_min_activation_{MIN_ACTIVATION:g}"
    out = OUT / f"opensim_{trial}{suffix}.json"
    OUT.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({
        "opensim": osim.GetVersionAndDate(), "model": MODEL.name, "trial": trial, "mass_kg": float(model.mass_kg),
        "exponent": 3.0, "muscle_physiology": False, "min_activation": MIN_ACTIVATION, "seat_off_s": seat.phases.seat_off_s,
        "windows_s": windows, "step_frames": STEP, "frames_without_solution": len(failed), "failed_time_s": failed, "max_reserve_Nm": reserves,
        "time_s": time.round(4).tolist(),
        "hip_r_on_femur_femur_N": right.round(1).tolist(),
        "hip_l_on_femur_femur_N": left.round(1).tolist(),
    }, separators=(",", ":")))  # fmt: skip
    bw = np.linalg.norm(right, axis=1) / (model.mass_kg * 9.81)
    for t_off in seat.phases.seat_off_s:
        window = (time >= t_off) & (time < t_off + 0.6)
        if window.any():
            print(f"{trial} seat-off {t_off:.2f} s: OpenSim right-hip peak {bw[window].max():.2f} BW")
    print(f"{trial}: {len(failed)} frames without an SO solution; max reserves {reserves}; wrote {out}; log {work}")
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--trials", nargs="+", default=["STS1", "STSweakLegs1", "STSAsym1"])
    parser.add_argument("--min-activation", type=float, default=None,
                        help="every muscle's activation lower bound (default: the model's own, 0.01)")
    args = parser.parse_args()
    global MIN_ACTIVATION
    MIN_ACTIVATION = args.min_activation
    for trial in args.trials:
        run(trial)


if __name__ == "__main__":
    main()
