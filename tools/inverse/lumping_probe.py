"""OFFLINE (needs ``opensim==4.6``, installed by ``make bench``): why the right hip of the
measured-plate sit-to-stand (OpenCap LabValidation subject 4, STS1, rise 1) misses the OpenSim goal
while the left meets it — docs/validation.md "Against OpenSim 4.6".

    PYTHONPATH=. .venv/bin/python tools/inverse/lumping_probe.py [--trial STS1] [--t0 0.88 --t1 1.12] [--units thesis]

Static optimisation (Σ a³, eq. 3.13, no physiology) on OpenSim's moment arms (wrapped paths,
``computeMomentArm``) and OpenSim's InverseDynamicsTool moments (plates on calcn_r/calcn_l, 6 Hz) of
hip (3), knee and ankle, once per model muscle (OpenSim's 40 per leg) and once with the muscles lumped
into the engine's units (``strengths.model_units`` of the unit set ``--units``: by default the
recorded-motion set, glmax as its three bundles; ``thesis`` for the 21 units with one glmax; one
activation per unit, F_max summed, moment arms F_max-weighted) — the only difference being the lumping. Prints the hip-crossing muscle force
of both and the units that move most, and the per-muscle solution again with every activation
≥ ``--min-activation`` (default 0.01, the model's Millard ``minimum_activation``, which OpenSim's SO
takes as each muscle's lower bound). Before it, the two inputs it shares with ``hip_forces``
are checked: our net joint moments against OpenSim's (RMS over the window, N·m) and the engine's
fitted moment arms (``engine.muscles.moment_arms_m``, scaled by femur length) against OpenSim's,
F_max-weighted over the hip units (N·m per unit activation), at the window's second frame.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
import opensim as osim
from scipy.optimize import minimize

sys.path.insert(0, str(Path(__file__).resolve().parent))
from plates_validation import DATA, MODEL, feet_setup_xml  # noqa: E402

from engine import muscles  # noqa: E402
from engine.inverse.strengths import model_units  # noqa: E402

COORDINATES = ("hip_flexion", "hip_adduction", "hip_rotation", "knee_angle", "ankle_angle")


def opensim_id(trial: str, t0: float, t1: float, work: Path, keep: list) -> tuple[np.ndarray, osim.TimeSeriesTable]:
    """OpenSim's net joint moments (muscles excluded) on the plates, 6 Hz."""
    xml = work / "feet.xml"
    xml.write_text(feet_setup_xml(trial).replace(f"<datafile>{trial}_grf.mot",
                                                 f"<datafile>{DATA}/ID/{trial}_grf.mot"))
    model = osim.Model(str(MODEL))
    model.initSystem()
    tool = osim.InverseDynamicsTool()
    tool.setModel(model)
    tool.setCoordinatesFileName(str(DATA / "IK" / f"{trial}_ik.mot"))
    tool.setLowpassCutoffFrequency(6.0)
    tool.setExternalLoadsFileName(str(xml))
    tool.setStartTime(t0 - 0.1)
    tool.setEndTime(t1 + 0.1)
    tool.setResultsDir(str(work))
    tool.setOutputGenForceFileName("id.sto")
    excluded = osim.ArrayStr()
    excluded.append("Muscles")
    tool.setExcludedForces(excluded)
    keep.extend([model, tool])
    tool.run()
    table = osim.TimeSeriesTable(str(work / "id.sto"))
    return np.array(table.getIndependentColumn()), table


def static_optimisation(arms_m: np.ndarray, max_force_N: np.ndarray, moment_Nm: np.ndarray,
                        min_activation: float = 0.0) -> np.ndarray:
    """min Σ a³ s.t. Σ F_max a r = M, a_min ≤ a ≤ 1 (eq. 3.13 with a_min = 0): muscle forces, N."""
    n = len(max_force_N)
    weighted = arms_m * max_force_N[:, None]
    constraint = {"type": "eq", "fun": lambda a: weighted.T @ a - moment_Nm, "jac": lambda a: weighted.T}
    res = minimize(lambda a: np.sum(a**3), np.full(n, 0.1), jac=lambda a: 3 * a**2, bounds=[(min_activation, 1)] * n,
                   constraints=[constraint], method="SLSQP", options={"maxiter": 500, "ftol": 1e-10})
    if not res.success:
        raise RuntimeError(f"static optimisation failed: {res.message}")
    return max_force_N * res.x


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trial", default="STS1")
    parser.add_argument("--t0", type=float, default=0.88)
    parser.add_argument("--t1", type=float, default=1.12)
    parser.add_argument("--units", choices=tuple(muscles.UNIT_SET_SUFFIXES), default=muscles.RECORDED_UNIT_SET)
    parser.add_argument("--min-activation", type=float, default=0.01,
                        help="also solve per model muscle with this activation floor (the model's Millard "
                             "minimum_activation, which OpenSim's SO takes as the lower bound)")
    args = parser.parse_args()
    keep: list = []
    with tempfile.TemporaryDirectory() as tmp:
        id_times, id_table = opensim_id(args.trial, args.t0, args.t1, Path(tmp), keep)
    model = osim.Model(str(MODEL))
    state = model.initSystem()
    ik = osim.TimeSeriesTable(str(DATA / "IK" / f"{args.trial}_ik.mot"))  # radians and metres
    ik_times, labels = np.array(ik.getIndependentColumn()), list(ik.getColumnLabels())
    forces, coordinate_set = model.getForceSet(), model.getCoordinateSet()
    model_muscles = {forces.get(i).getName(): osim.Muscle.safeDownCast(forces.get(i)) for i in range(forces.getSize())
                     if osim.Muscle.safeDownCast(forces.get(i)) is not None}  # fmt: skip
    max_force = {n: m.getMaxIsometricForce() for n, m in model_muscles.items()}

    def pose(t: float) -> None:
        row = ik.getRowAtIndex(int(np.argmin(abs(ik_times - t))))
        for j, label in enumerate(labels):
            if coordinate_set.contains(label):
                coordinate_set.get(label).setValue(state, row[j], False)
        model.assemble(state)
        model.realizePosition(state)

    hip_units = set(muscles.unit_names(args.units))
    _check_inputs(args, id_times, id_table, pose, model_muscles, max_force, state, coordinate_set)
    for side in ("r", "l"):
        names = [n for n in model_muscles if n.endswith("_" + side)]
        row_of = {n: i for i, n in enumerate(names)}
        coordinates = [f"{c}_{side}" for c in COORDINATES]
        _, members = model_units(max_force, side, args.units)
        units = list(members)
        print(f"== {side} hip: hip-crossing muscle force, N (per model muscle / lumped into the engine's units)")
        for t in np.arange(args.t0, args.t1 + 1e-9, 0.03):
            pose(t)
            arms = np.array([[model_muscles[n].computeMomentArm(state, coordinate_set.get(c)) for c in coordinates]
                             for n in names])  # fmt: skip
            f_max = np.array([max_force[n] for n in names])
            moment = np.array([np.interp(t, id_times, id_table.getDependentColumn(c + "_moment").to_numpy())
                               for c in coordinates])  # fmt: skip
            per_muscle = static_optimisation(arms, f_max, moment)
            floored = static_optimisation(arms, f_max, moment, args.min_activation)
            unit_f_max = np.array([sum(max_force[n] for n in members[u]) for u in units])
            unit_arms = np.array([sum(max_force[n] * arms[row_of[n]] for n in members[u]) for u in units])
            lumped = static_optimisation(unit_arms / unit_f_max[:, None], unit_f_max, moment)
            crossing = np.abs(arms[:, :3]).max(axis=1) > 1e-3
            a = per_muscle[crossing].sum()
            b = sum(f for u, f in zip(units, lumped) if u in hip_units)
            moved = sorted(((abs(f - sum(per_muscle[row_of[n]] for n in members[u])), u) for u, f in zip(units, lumped)),
                           reverse=True)[:3]  # fmt: skip
            print(f"  t={t:.2f} s  moments {np.round(moment, 1)} N·m  {a:6.0f} / {b:6.0f}  ×{b / a:.3f}  "
                  f"most moved: {', '.join(u for _, u in moved)}; per muscle with activation ≥ "
                  f"{args.min_activation:g}: {floored[crossing].sum():6.0f}")


def _check_inputs(args, id_times, id_table, pose, model_muscles, max_force, state, coordinate_set) -> None:
    """Our inverse dynamics and fitted moment arms against OpenSim's (see the module docstring)."""
    from plates_validation import run_trial

    from engine.inverse.osim import read_osim
    from engine.inverse.pipeline import RAJAGOPAL_FEMUR_LENGTH_M, femur_length_m

    ours = run_trial(args.trial).measured
    window = (id_times >= args.t0) & (id_times <= args.t1)
    ours_model = read_osim(MODEL)
    for side, result in ours.items():
        s = side[0]
        rms = {c: float(np.sqrt(np.mean((np.interp(id_times, result.time_s, result.joint_torques[f"{c}_{s}"])
                                         - id_table.getDependentColumn(f"{c}_{s}_moment").to_numpy())[window] ** 2)))
               for c in COORDINATES}  # fmt: skip
        print(f"{side} net joint moments, ours − OpenSim ID, RMS N·m: " + ", ".join(f"{c} {v:.2f}" for c, v in rms.items()))
        t = args.t0 + 0.03
        pose(t)
        _, members = model_units(max_force, s, args.units)
        names = muscles.unit_names(args.units)
        coordinates = [f"{c}_{s}" for c in COORDINATES[:3]]
        k = int(np.argmin(abs(np.asarray(result.time_s) - t)))
        angles = np.deg2rad([result.hip_flexion_deg[k], result.hip_adduction_deg[k], result.hip_rotation_deg[k],
                             np.rad2deg(coordinate_set.get(f"knee_angle_{s}").getValue(state))])
        fitted = muscles.moment_arms_m(*[np.array([a]) for a in angles], unit_set=args.units,
                                       length_scale=femur_length_m(ours_model, s) / RAJAGOPAL_FEMUR_LENGTH_M)[0]
        theirs = sum(max_force[n] * np.array([model_muscles[n].computeMomentArm(state, coordinate_set.get(c))
                                              for c in coordinates])
                     for u in names for n in members[u])  # fmt: skip
        mine = sum(sum(max_force[n] for n in members[u]) * fitted[i, :3] for i, u in enumerate(names))
        print(f"{side} F_max-weighted hip moment arms at {t:.2f} s (flexion, adduction, rotation), N·m per unit "
              f"activation: fitted {np.round(mine, 0)}, OpenSim {np.round(theirs, 0)}")


if __name__ == "__main__":
    main()
