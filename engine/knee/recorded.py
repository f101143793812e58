"""The 12-DoF knee on a recorded motion with measured ground reactions (the first knee check on a
measured motion with measured plates).

*Predictive Dynamic Simulation of Human Movement Following Hip and Knee Replacement*, PhD thesis,
§5.4.3 (Fig. 5.5). What differs from ``cosimulation.co_simulate`` is only where the leg's loads come
from: instead of a predicted sit-to-stand's planar chain, the whole-body Newton–Euler inverse
dynamics of a recording (``engine.inverse.pipeline.recorded_dynamics``: the subject's own OpenSim
model, the measured plates, the seat's estimated reaction before seat-off) gives the load the thigh
applies to the shank+foot at the knee. It is reduced to the sagittal plane of the ``motion_loads``
knee (x anterior along the pelvis's heading, y up, z = x × y to the subject's right; moment about z,
counter-clockwise seen from the right), so the knee's loads are the planar ones (``stance=None``: no
frontal-plane moment). The knee's six muscles share the flexion moment by static optimisation
(``motion_loads.knee_loads_from_motion``), and the loop's steps 2–6 run on them
(``cosimulation.iterate_knee``). SI inside; angles in the returned motion in rad.

Lean angles are those of the joint centres in the sagittal plane: the thigh's is the knee→hip line's
forward lean from the vertical, the shank's (the planar ankle angle) the ankle→knee line's.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from engine.predictive import PatientBody

from .cosimulation import (
    MAX_ITERATIONS,
    TOLERANCE_DEG,
    TOLERANCE_MM,
    CoSimulationIteration,
)
from .dm_model import DMKnee, load_dm_model
from .equilibrium import KneeFrames, KneeModel, solve_frames
from .implant import Implant, default_implant
from .ligaments import LigamentSet, load_ligaments
from .motion_loads import MotionKneeLoads, PlanarLegMotion, knee_loads_from_motion
from .sek import SEKJoint

#: the generic Rajagopal subject's height and femur length: a recorded model's height is taken as
#: this height × its femur length / this femur length (the scaling ``engine.inverse`` applies to the
#: fitted muscle geometry), for the knee muscles' moment arms
RAJAGOPAL_HEIGHT_M = 1.70


def _lean_rad(upper_m: np.ndarray, lower_m: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """Forward lean from the vertical of the line lower → upper (n,), rad, in the sagittal plane."""
    v = upper_m - lower_m
    return np.arctan2(np.einsum("ni,ni->n", v, forward), v[:, 1])


def recorded_leg_motion(rec, side: str = "r") -> tuple[PlanarLegMotion, PatientBody]:
    """The planar right (``side="r"``) or left leg of a ``RecordedDynamics`` and the subject's body
    (mass of the model; height from its femur length, ``RAJAGOPAL_HEIGHT_M``). Both legs flex and
    extend about the same world axis (z, to the subject's right), so the planar load of either reads
    as the right knee's the 12-DoF model has (the frontal plane, where a left leg would be mirrored,
    is not used)."""
    from engine.inverse.pipeline import RAJAGOPAL_FEMUR_LENGTH_M, femur_length_m, knee_flexion_sign

    model, dyn = rec.model, rec.dynamics
    kin = dyn.kinematics
    femur, tibia = model.body(f"femur_{side}"), model.body(f"tibia_{side}")
    hip_joint, knee_joint = model.joint_of_child(femur).name, model.joint_of_child(tibia).name
    ankle_joint = next(j.name for j in model.joints if j.parent == tibia)
    pelvis_x = kin.bodies[model.body("pelvis")].R_ground_body[:, :, 0]
    forward = pelvis_x - pelvis_x[:, 1:2] * np.array([0.0, 1.0, 0.0])
    forward /= np.linalg.norm(forward, axis=1, keepdims=True)
    right = np.cross(forward, np.array([0.0, 1.0, 0.0]))
    hip_m, knee_m, ankle_m = (kin.joints[j].point_m for j in (hip_joint, knee_joint, ankle_joint))
    thigh = _lean_rad(hip_m, knee_m, forward)
    shank = _lean_rad(knee_m, ankle_m, forward)
    force = dyn.joint_force_on_child_N[knee_joint]  # the thigh on the shank+foot, ground
    moment = dyn.joint_moment_on_child_Nm[knee_joint]  # about the knee centre, ground
    knee_flexion = knee_flexion_sign(model, side) * rec.q[f"knee_angle_{side}"]
    body = PatientBody(height_m=RAJAGOPAL_HEIGHT_M * femur_length_m(model, side) / RAJAGOPAL_FEMUR_LENGTH_M,
                       mass_kg=model.mass_kg)
    motion = PlanarLegMotion(
        time_s=np.asarray(rec.time_s, float), knee_flexion_rad=np.asarray(knee_flexion, float),
        hip_flexion_rad=np.asarray(rec.q[f"hip_flexion_{side}"], float), ankle_dorsiflexion_rad=shank,
        thigh_angle_rad=thigh,
        knee_force_on_shank_N=np.column_stack([np.einsum("ni,ni->n", force, forward), force[:, 1]]),
        knee_moment_on_shank_Nm=np.einsum("ni,ni->n", moment, right), body=body)
    return motion, body


@dataclass(frozen=True)
class RecordedKneeResult:
    """The loop on a recorded motion: status (as ``CoSimulationResult``), its passes, the last pass's
    loads and 12-DoF frames, the SEK joint, the body."""

    status: str
    iterations: int
    history: tuple[CoSimulationIteration, ...]
    motion_loads: MotionKneeLoads | None
    frames: KneeFrames | None
    sek: SEKJoint
    body: PatientBody

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    def total_force_bw(self) -> np.ndarray:
        """(n,) |medial + lateral tibiofemoral contact force| of the last pass, body weights (NaN where
        a frame did not converge)."""
        f = self.frames
        total = np.linalg.norm(f.medial_force_N + f.lateral_force_N, axis=1) / self.body.weight_N
        return np.where(np.asarray(f.converged, bool), total, np.nan)


def recorded_knee(motion: PlanarLegMotion, body: PatientBody, *, implant: Implant | None = None,
                  ligaments: LigamentSet | str = "dm", dm: DMKnee | None = None,
                  tolerance_mm: float = TOLERANCE_MM, tolerance_deg: float = TOLERANCE_DEG,
                  max_iterations: int = MAX_ITERATIONS,
                  should_cancel: Callable[[], bool] = lambda: False) -> RecordedKneeResult:
    """Fig. 5.5's loop (steps 2–6) on a recorded leg (``recorded_leg_motion``): the six knee muscles by
    static optimisation at full strength (no age factor: the subject's own motion), the planar load."""
    from .cosimulation import iterate_knee

    dm = load_dm_model() if dm is None else dm
    implant = default_implant() if implant is None else implant
    ligament_set = load_ligaments(ligaments, dm=dm) if isinstance(ligaments, str) else ligaments
    model = KneeModel.build(dm, implant, ligament_set, None)

    def solve_knee(loads, m, initial):
        return solve_frames(loads, m, initial)

    psi = SEKJoint.passive(model, body.mass_kg, solve_knee)

    def loads_for(psi: SEKJoint, scale, moment=None) -> MotionKneeLoads:
        return knee_loads_from_motion(motion, sek=psi, dm=dm, stance=None, tension_scale=scale,
                                      balance_moment_Nm=moment,
                                      source="recorded motion, measured ground reactions")

    status, iterations, history, motion_loads, frames, psi = iterate_knee(
        model, psi, loads_for, body, solve_knee, tolerance_mm=tolerance_mm, tolerance_deg=tolerance_deg,
        max_iterations=max_iterations, should_cancel=should_cancel)
    return RecordedKneeResult(status, iterations, tuple(history), motion_loads, frames, psi, body)
