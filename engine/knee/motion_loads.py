"""Knee loads from a sit-to-stand: the six knee muscles' tensions and the distal-femur reaction.

What the musculoskeletal model hands to the 12-DoF knee in the co-simulation of *Predictive
Dynamic Simulation of Human Movement Following Hip and Knee Replacement*, PhD thesis (§5.4.3,
Fig. 5.5), from a predicted (``predictive.Solution``) or recorded planar motion of the right leg:

1. Inverse dynamics of the shank+foot (one leg; the planar model lumps both): the force and the
   moment the thigh applies to the shank+foot at the knee, from the ground reaction, gravity and
   the shank's inertia (the foot is at rest on the ground). Its flexion component is the net knee
   moment of the motion. Its frontal part (the knee adduction moment, absent from a planar
   motion) is ``frontal``'s estimate for a stated stance (``stance=None``: the planar load).
2. The six knee muscles of §5.3 (rectus femoris, the three vasti, the two gastrocnemii) share that
   moment by per-frame static optimisation (``inverse.static_optimisation``, thesis eq. 3.13,
   sum of cubed activations, activations <= 1, reserve torques flag what the muscles cannot
   carry). Strengths and knee moment arms are the Rajagopal (2016) data already in the engine
   (``muscles``: rectus femoris as a hip unit, vasti and gastrocnemii in ``muscles.leg``), scaled
   to the patient, and the strength by 0.85 per decade after 50 (§5.3, ``strength_for_age``).
   Why static optimisation and not the predictive problem actuated by these muscles: the
   predictive knee is an MTG pair plus the biarticular hip units, and its tests and guess library
   are built on that; re-actuating it is a new problem to tune and validate, while the
   per-frame SO reproduces the net knee moment of the prediction exactly (a checked property)
   and reuses machinery already checked against OpenSim.
3. The reaction at the femur's distal cross-section (``KneeLoads.femur_force_N/_moment_Nm``,
   femur_r frame, moment about the femur-side origin of ``knee_r``): the thigh's load on the
   shank+foot minus the rectus femoris's pull on the patella. The vasti (femur -> patella) and
   gastrocnemii (femur -> calcaneus) begin and end inside the femur/patella/tibia/foot system, so
   their forces are internal to it; the rectus femoris comes from the pelvis, so its pull is
   external. Hence reaction + rectus pull = the load the tibia side must carry = the
   shank+foot's inverse dynamics (``transmitted_load``; tested per frame).

Frames: the planar world (x anterior, y up, z = x * y, lateral for the right leg) and DM's
femur_r (x anterior, y superior, z lateral). The planar knee is the femur-side ``knee_r`` origin,
and the planar thigh axis is the line from it to the hip centre (the femur_r origin), which
fixes the femur frame in the world up to the leg's frontal turn (``frontal.frontal_leg``). The patella's pose comes from the SEK joint (``sek``), so the
rectus femoris's line, and with it the reaction, follow the current Psi_P/F; its pelvis origin is
placed as the 12-DoF model places it (``rectus_pull``).
Not modelled: frontal and transverse accelerations (a symmetric rise); the hamstrings' share of
the knee moment (the six muscles carry it all).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from engine.inverse.static_optimisation import StaticOptimisationResult, solve_static_optimisation
from engine.muscles import MODEL_HEIGHT_M, knee_moment_arms_m, scaled_muscles
from engine.muscles.leg import leg_moment_arms_m, leg_muscles
from engine.predictive.body import PatientBody, sagittal_body
from engine.predictive.conditions import strength_for_age

from .dm_model import DMKnee, load_dm_model
from .frontal import FrontalLeg, Stance, frontal_leg, ground_force_3d, shank_foot_load
from .loads import KNEE_MUSCLES, KneeLoads
from .sek import SEKJoint

#: the Rajagopal unit (hip unit or ``muscles.leg`` name) of each DM knee muscle
#: the frontal-plane load's default stance (``frontal.Stance``: DM's hip-centre width, feet under the hips)
DEFAULT_STANCE = Stance()
RAJAGOPAL_NAMES = {"recfem_r": "recfem", "vasmed_r": "vasmed", "vasint_r": "vasint", "vaslat_r": "vaslat",
                   "gasmed_r": "gasmed", "gaslat_r": "gaslat"}


@dataclass(frozen=True)
class PlanarLegMotion:
    """A planar right-leg motion with its shank+foot inverse dynamics, one leg, SI units.

    Angles (n,) rad, flexion positive (ankle: dorsiflexion); ``thigh_angle_rad`` the thigh's
    forward lean from the vertical (clockwise seen from the right). ``knee_force_on_shank_N`` (n, 2)
    and ``knee_moment_on_shank_Nm`` (n,) (z, counter-clockwise seen from the right) are what the
    thigh applies to the shank+foot at the knee, world frame. ``ground_force_N`` (n, 2) is ONE
    foot's, at (``cop_x_m``, 0); ``com_m`` (n, 2) the whole-body centre of mass when known (the
    frontal load, ``frontal``, needs it).
    """

    time_s: np.ndarray
    knee_flexion_rad: np.ndarray
    hip_flexion_rad: np.ndarray
    ankle_dorsiflexion_rad: np.ndarray
    thigh_angle_rad: np.ndarray
    knee_force_on_shank_N: np.ndarray
    knee_moment_on_shank_Nm: np.ndarray
    body: PatientBody
    ankle_rad_s: np.ndarray | None = None
    ankle_rad_s2: np.ndarray | None = None
    ground_force_N: np.ndarray | None = None
    cop_x_m: np.ndarray | None = None
    com_m: np.ndarray | None = None

    @property
    def knee_flexion_moment_Nm(self) -> np.ndarray:
        """Net knee moment in the flexion sense (what the muscles must produce), N m, one leg."""
        # flexing the knee turns the thigh counter-clockwise relative to the shank, so the
        # flexion torque is the counter-clockwise moment on the thigh = minus that on the shank
        return -self.knee_moment_on_shank_Nm


def leg_motion_from_solution(solution) -> PlanarLegMotion:
    """Shank+foot inverse dynamics of a converged ``predictive.Solution`` (one leg).

    Newton-Euler on the shank (COM acceleration from q, q', q'') and the resting foot, with the
    ground force at its centre of pressure (both from the solution); halved for one leg.
    """
    sbody = sagittal_body(solution.body)
    angles = solution.joint_angles_deg  # raises for an unconverged solution
    speeds = solution.joint_velocities_deg_s
    phases = solution.phases
    qdd = np.concatenate([phases[0].qdd_rad_s2] + [p.qdd_rad_s2[:, 1:] for p in phases[1:]], axis=1)
    ankle = np.radians(angles["ankle"])
    knee = np.radians(angles["knee"])
    hip = np.radians(angles["hip"])
    ankle_d = np.radians(speeds["ankle"])
    ankle_dd = qdd[0]
    ground = solution.foot_force_N  # (n, 2), both feet
    cop_x = solution.centre_of_pressure_m
    return planar_inverse_dynamics(solution.time_s, ankle, ankle_d, ankle_dd, knee, hip, ground, cop_x,
                                   solution.body, sbody, com_m=solution.centre_of_mass_m)


def planar_inverse_dynamics(time_s, ankle_rad, ankle_rad_s, ankle_rad_s2, knee_rad, hip_rad, ground_force_N,
                            cop_x_m, body: PatientBody, sbody=None, com_m=None) -> PlanarLegMotion:
    """Shank+foot inverse dynamics from the ankle motion and the ground force on BOTH feet.

    ``ground_force_N`` (n, 2) world, acting at (``cop_x_m``, 0) (anterior of the ankle, on the
    floor); the foot rests on the floor with the ankle at the origin's vertical. The chain's shank
    and foot masses are both legs' (``predictive.body``), halved here with the ground force.
    ``com_m`` (n, 2): the whole-body centre of mass (anterior, up), kept for the frontal load.
    """
    sbody = sagittal_body(body) if sbody is None else sbody
    a = np.asarray(ankle_rad, float)
    ground = np.asarray(ground_force_N, float) / 2.0
    cop_x = np.asarray(cop_x_m, float) * np.ones_like(a)
    cop = np.column_stack([cop_x, np.zeros_like(a), np.zeros_like(a)])
    force, moment, _ = shank_foot_load(a, ankle_rad_s, ankle_rad_s2, np.column_stack([ground, np.zeros_like(a)]),
                                       cop, sbody)
    knee = np.asarray(knee_rad, float)
    return PlanarLegMotion(np.asarray(time_s, float), knee, np.asarray(hip_rad, float), a, a - knee,
                           force[:, :2], moment[:, 2], body, np.asarray(ankle_rad_s, float),
                           np.asarray(ankle_rad_s2, float), ground, cop_x,
                           None if com_m is None else np.asarray(com_m, float))


# --- the six muscles -------------------------------------------------------------------------------
def knee_muscle_strengths_N(body: PatientBody, age_years: float | None = None) -> np.ndarray:
    """Maximal isometric forces (6,) N of ``KNEE_MUSCLES``: Rajagopal, F x (mass/model)^(2/3),
    x 0.85 per decade after 50 (thesis §5.3) when ``age_years`` is given."""
    hip_units = {m.name: m.max_isometric_force_N for m in scaled_muscles(body.height_m, body.mass_kg)}
    leg = {m.name: m.max_isometric_force_N for m in leg_muscles(body.mass_kg)}
    both = {**leg, **hip_units}
    scale = 1.0 if age_years is None else strength_for_age(age_years)
    return scale * np.array([both[RAJAGOPAL_NAMES[name]] for name in KNEE_MUSCLES])


def knee_muscle_moment_arms_m(knee_flexion_rad, hip_flexion_rad, ankle_dorsiflexion_rad,
                              height_m: float) -> np.ndarray:
    """Knee flexion moment arms (n, 6) m of ``KNEE_MUSCLES`` (Rajagopal; hip adduction and rotation 0)."""
    scale = height_m / MODEL_HEIGHT_M
    knee = np.atleast_1d(np.asarray(knee_flexion_rad, float))
    hip = np.broadcast_to(np.asarray(hip_flexion_rad, float), knee.shape)
    hip_names = [m.name for m in scaled_muscles(height_m)]
    hip_arms = knee_moment_arms_m(hip, 0.0, 0.0, knee, length_scale=scale)  # (n, 21)
    leg_arms = leg_moment_arms_m(knee, np.broadcast_to(ankle_dorsiflexion_rad, knee.shape), length_scale=scale)
    leg_names = [m.name for m in leg_muscles()]
    columns = []
    for name in KNEE_MUSCLES:
        unit = RAJAGOPAL_NAMES[name]
        columns.append(hip_arms[:, hip_names.index(unit)] if unit in hip_names
                       else leg_arms[:, leg_names.index(unit), 0])
    return np.stack(columns, axis=1)


# --- geometry of the rectus femoris's external pull -------------------------------------------------
@dataclass(frozen=True)
class _RectusGeometry:
    patella_point_m: np.ndarray  # where the path leaves the patella (patella_r frame)
    pelvis_point_m: np.ndarray  # its origin, relative to the hip centre (pelvis frame axes)
    knee_origin_in_femur_m: np.ndarray  # femur-side knee_r origin (femur_r)


def _rectus_geometry(dm: DMKnee) -> _RectusGeometry:
    points = dm.muscles["recfem_r"].points
    pelvis = next(p for p in points if p.body == "pelvis")
    patella = next(p for p in points if p.body == "patella_r")
    hip_centre_in_pelvis = dm.joints["hip_r"].parent.translation_m  # the femur_r origin
    return _RectusGeometry(patella.location_m, pelvis.location_m - hip_centre_in_pelvis,
                           dm.knee_r.parent.translation_m)


def _rot_z(angle_rad: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    r = np.zeros(np.shape(angle_rad) + (3, 3))
    r[..., 0, 0], r[..., 0, 1], r[..., 1, 0], r[..., 1, 1], r[..., 2, 2] = c, -s, s, c, 1.0
    return r


def femur_in_world(thigh_angle_rad, dm: DMKnee) -> np.ndarray:
    """Rotation (n, 3, 3) femur_r -> world: the knee->hip line along the planar thigh axis."""
    knee_origin = dm.knee_r.parent.translation_m
    lean_in_femur = np.arctan2(-knee_origin[0], -knee_origin[1])  # knee->hip line's lean in femur_r
    return _rot_z(-np.asarray(thigh_angle_rad, float) + lean_in_femur)


def rectus_pull(knee_flexion_rad, sek: SEKJoint, dm: DMKnee, hip_flexion_rad=None) -> tuple[np.ndarray, np.ndarray]:
    """Per frame, the unit pull (n, 3) of the rectus femoris on the patella and the point (n, 3) it acts
    at, both in femur_r (m): from its patella point (pose by Psi_P/F) towards its pelvis origin.

    The origin is placed with the hip at its neutral pose unless ``hip_flexion_rad`` is given (the
    pelvis turned by it about the femur's z): the 12-DoF model (``equilibrium``) applies the rectus
    along the neutral-hip line, and the reaction must be computed with the line that is applied,
    or the loads would not balance (the origin is 0.4 m away; at 90 deg hip flexion the two lines
    differ by about 10 deg)."""
    geo = _rectus_geometry(dm)
    knee = np.atleast_1d(np.asarray(knee_flexion_rad, float))
    rotation, position = sek.patella_in_femur(np.degrees(knee), dm)
    point = position + np.einsum("nij,j->ni", rotation, geo.patella_point_m)
    if hip_flexion_rad is None:
        origin = np.broadcast_to(geo.pelvis_point_m, point.shape)
    else:  # pelvis -> femur: Rz(-hip)
        hip = np.broadcast_to(np.asarray(hip_flexion_rad, float), knee.shape)
        origin = np.einsum("nij,j->ni", _rot_z(-hip), geo.pelvis_point_m)
    line = origin - point
    return line / np.linalg.norm(line, axis=1, keepdims=True), point


# --- the loads ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MotionKneeLoads:
    """``loads`` for the 12-DoF knee plus how they were found.

    ``static_optimisation``: the SO result (reserves, convergence per frame);
    ``knee_flexion_moment_Nm`` (n,) the net moment the muscles balance; ``shank_force_femur_N`` and
    ``shank_moment_femur_Nm`` (n, 3): the thigh's load on the shank+foot in femur_r about the knee
    origin (the inverse dynamics that ``loads`` must reproduce); ``strength_scale`` the age factor;
    ``motion`` the planar motion they came from; ``world_from_femur`` (n, 3, 3) the femur's
    orientation used; ``frontal`` the leg's frontal geometry (None for a planar load);
    ``tension_scale`` (n,) the factor applied to the SO tensions; ``balance_moment_Nm`` (n,) the moment
    added to the knee moment the SO shares (the flexion balance of frames with little knee moment,
    ``cosimulation``); ``strengths_N`` (6,) the muscles'.
    """

    loads: KneeLoads
    static_optimisation: StaticOptimisationResult
    knee_flexion_moment_Nm: np.ndarray
    shank_force_femur_N: np.ndarray
    shank_moment_femur_Nm: np.ndarray
    strength_scale: float
    motion: PlanarLegMotion
    world_from_femur: np.ndarray | None = None
    frontal: FrontalLeg | None = None
    tension_scale: np.ndarray | None = None
    strengths_N: np.ndarray | None = None
    balance_moment_Nm: np.ndarray | None = None

    @property
    def within_strength(self) -> np.ndarray:
        """(n,) frames whose (scaled) tensions stay at or below each muscle's strength."""
        if self.strengths_N is None:
            return np.ones(self.loads.n_frames, bool)
        return np.all(self.loads.muscle_force_N <= self.strengths_N * (1.0 + 1e-6), axis=1)

    @property
    def knee_adduction_moment_Nm(self) -> np.ndarray:
        """(n,) external knee adduction moment, N m, one leg: the thigh's moment on the shank+foot
        about the world's anterior axis, reversed (positive when the ground force passes medial of the
        right knee)."""
        return -np.einsum("nij,nj->ni", self.world_from_femur, self.shank_moment_femur_Nm)[:, 0]

    @property
    def balanced(self) -> np.ndarray:
        """(n,) frames whose knee moment the six muscles carry without reserves."""
        return self.static_optimisation.balanced & self.static_optimisation.converged


def shank_load_world(motion: PlanarLegMotion, sek: SEKJoint, dm: DMKnee, stance: Stance | None):
    """What the thigh applies to the shank+foot, world frame: (world_from_femur (n, 3, 3), force (n, 3),
    moment about the knee (n, 3), the ``FrontalLeg`` or None). ``stance`` None: the planar load
    (no frontal component, femur_r's z = the world's); otherwise ``frontal``'s 3D estimate."""
    planar = femur_in_world(motion.thigh_angle_rad, dm)
    n = motion.time_s.size
    if stance is None:
        moment = np.zeros((n, 3))
        moment[:, 2] = motion.knee_moment_on_shank_Nm  # z is shared by world and femur_r
        return planar, np.column_stack([motion.knee_force_on_shank_N, np.zeros(n)]), moment, None
    if motion.com_m is None or motion.ground_force_N is None or motion.ankle_rad_s is None:
        raise ValueError("the frontal knee load needs the motion's ground force, centre of pressure and centre of "
                         "mass (planar_inverse_dynamics(..., com_m=...)); pass stance=None for the planar load")
    leg = frontal_leg(np.degrees(motion.knee_flexion_rad), planar, sek, dm, stance)
    cop = np.column_stack([motion.cop_x_m, np.zeros(n), leg.ankle_lateral_m])
    ground = ground_force_3d(motion.ground_force_N, leg.ankle_lateral_m, motion.com_m[:, 1])
    force, moment, _ = shank_foot_load(motion.ankle_dorsiflexion_rad, motion.ankle_rad_s, motion.ankle_rad_s2,
                                       ground, cop, sagittal_body(motion.body), knee_lateral_m=leg.knee_lateral_m,
                                       ankle_lateral_m=leg.ankle_lateral_m)
    return leg.world_from_femur, force, moment, leg


def knee_loads_from_motion(motion: PlanarLegMotion, *, age_years: float | None = None,
                           sek: SEKJoint | None = None, dm: DMKnee | None = None,
                           source: str = "planar motion", stance: Stance | None = DEFAULT_STANCE,
                           tension_scale=None, balance_moment_Nm=None) -> MotionKneeLoads:
    """The six muscles' tensions and the distal-femur reaction for each frame of ``motion``; with the
    frontal-plane load of ``stance`` (``frontal``; None: planar, no adduction moment).
    ``tension_scale`` (n,): each frame's static-optimisation tensions times this; ``balance_moment_Nm``
    (n,): a knee moment (N m, the SO's sign) added to the one the SO shares. Both are the
    co-simulation's flexion balance in the 12-DoF knee's own geometry (``cosimulation``); None = 1 / 0."""
    dm = load_dm_model() if dm is None else dm
    sek = SEKJoint.default(dm) if sek is None else sek
    body = motion.body
    arms = knee_muscle_moment_arms_m(motion.knee_flexion_rad, motion.hip_flexion_rad,
                                     motion.ankle_dorsiflexion_rad, body.height_m)
    strengths = knee_muscle_strengths_N(body, age_years)
    moment = motion.knee_flexion_moment_Nm
    extra = np.zeros(motion.time_s.size) if balance_moment_Nm is None else np.asarray(balance_moment_Nm, float)
    so = solve_static_optimisation(arms[:, :, None], strengths, (moment + extra)[:, None])
    scale = np.ones(motion.time_s.size) if tension_scale is None else np.asarray(tension_scale, float)
    tensions = np.maximum(so.muscle_forces_N, 0.0) * scale[:, None]

    world_from_femur, force_world, moment_world, leg = shank_load_world(motion, sek, dm, stance)
    force_femur = np.einsum("nji,nj->ni", world_from_femur, force_world)
    moment_femur = np.einsum("nji,nj->ni", world_from_femur, moment_world)
    pull, point = rectus_pull(motion.knee_flexion_rad, sek, dm)
    rectus = tensions[:, KNEE_MUSCLES.index("recfem_r")][:, None] * pull
    lever = point - _rectus_geometry(dm).knee_origin_in_femur_m
    reaction_force = force_femur - rectus
    reaction_moment = moment_femur - np.cross(lever, rectus)
    loads = KneeLoads(
        time_s=motion.time_s,
        knee_flexion_deg=np.degrees(motion.knee_flexion_rad),
        muscle_names=KNEE_MUSCLES,
        muscle_force_N=tensions,
        femur_force_N=reaction_force,
        femur_moment_Nm=reaction_moment,
        body_mass_kg=body.mass_kg,
        source=f"{source}; static optimisation of the six knee muscles (Rajagopal strengths"
               f" x {strength_for_age(age_years) if age_years is not None else 1.0:.3f})",
    )
    return MotionKneeLoads(loads, so, moment, force_femur, moment_femur,
                           strength_for_age(age_years) if age_years is not None else 1.0, motion,
                           world_from_femur, leg, scale, strengths, extra)


def knee_loads_from_solution(solution, *, age_years: float | None = None, sek: SEKJoint | None = None,
                             dm: DMKnee | None = None, stance: Stance | None = DEFAULT_STANCE,
                             tension_scale=None, balance_moment_Nm=None) -> MotionKneeLoads:
    """``knee_loads_from_motion`` of a converged predicted sit-to-stand (raises if it did not converge)."""
    motion = leg_motion_from_solution(solution)
    out = knee_loads_from_motion(motion, age_years=age_years, sek=sek, dm=dm, stance=stance,
                                 tension_scale=tension_scale, balance_moment_Nm=balance_moment_Nm,
                                 source=f"predicted {solution.activity} ({solution.condition.name})")
    window = movement_window_s(solution, out.loads.time_s)
    return replace(out, loads=replace(out.loads, movement_window_s=window))


def movement_window_s(solution, time_s) -> tuple[float, float] | None:
    """The movement within a predicted motion's frames, s: from seat-off (``lift_off_s``; the first
    frame without one) to ``movement_end_s`` (the hip's end of the movement: joint speeds below
    the negligible speed for good, the quiet standing after it left out). None if that leaves
    fewer than two frames."""
    t = np.asarray(time_s, float)
    lift_off = getattr(solution, "lift_off_s", None)
    start = float(t[0]) if lift_off is None else float(lift_off)
    end = float(solution.movement_end_s)
    inside = (t >= start - 1e-9) & (t <= end + 1e-9)
    if inside.sum() < 2:
        return None
    return float(t[inside][0]), float(t[inside][-1])


def transmitted_load(loads: KneeLoads, sek: SEKJoint, dm: DMKnee) -> tuple[np.ndarray, np.ndarray]:
    """What the handed-over loads deliver to the shank+foot (femur_r, about the knee origin): the
    reaction plus the rectus femoris's pull (the other five muscles are internal to the knee)."""
    knee = np.radians(loads.knee_flexion_deg)
    pull, point = rectus_pull(knee, sek, dm)
    rectus = loads.muscle("recfem_r")[:, None] * pull
    lever = point - _rectus_geometry(dm).knee_origin_in_femur_m
    return loads.femur_force_N + rectus, loads.femur_moment_Nm + np.cross(lever, rectus)
