"""From a motion file to per-frame hip contact forces: the ``hip_forces`` entry point.

Steps (thesis ch. 3): model (scaled §3.3.1 model or an OpenSim ``.osim``) → motion reader →
zero-lag filter and smooth derivatives → ground reactions (measured ``.mot`` + ``.xml``, or
estimated, §3.3.2) → inverse dynamics (eq. 3.1) → static optimisation (eqs. 3.13–3.15) →
hip contact force on the femoral head in the femur frame (eq. 3.16, docs/conventions.md).

Static optimisation, ``balance``: by default ("leg") the cubic cost of eq. 3.13 is minimised
subject to the hip (3), knee and ankle moments of the analysed leg, with the hip units plus the
15 knee/ankle muscles of the same Rajagopal model, as OpenSim's SO balances every coordinate;
"hip" is the thesis-faithful hip-only problem of eq. 3.14, in which rectus femoris can carry the
hip flexion moment without paying for its knee-extension moment. Only the hip units enter
eq. 3.16: the knee/ankle muscles are internal to the leg's free body. (Against OpenSim:
docs/validation.md, "Hip inverse dynamics: design figures".)

Hip units: ``engine.muscles.RECORDED_UNIT_SET``, the thesis's 21 units with the gluteus maximus as
its three bundles (23 units; the predictive problems keep the thesis's 21, ``engine.muscles``
docstring): one lumped glmax pulls its abducting bundle with the extending ones, which misplaced
the right hip's extension on the measured-plate sit-to-stand (docs/validation.md, "Against
OpenSim 4.6").

Muscle geometry, ``muscle_geometry``: the engine's one shared source is the polynomial fit of
the Rajagopal model's wrapped paths (``engine.muscles``, lengths and moment arms scaled by
femur length), the same geometry as the predictive simulations; every run on the scaled §3.3.1
model uses it. When an ``.osim`` is given whose muscles cover the hip units and the 15
knee/ankle muscles with plain via-point paths (gait2392 and the subjects scaled from it),
"model" (default) evaluates those paths on the motion instead (``muscle_paths.py``), just as that
model's inertias and joint centres are used; a wrapped model (Rajagopal) keeps the fit, with a note.

Muscle strengths, ``muscle_strengths``: F_max is by default ("model") taken from the given
``.osim``'s own muscles when they cover the engine's units (``strengths.py``: Rajagopal or
gait2392 names), exactly as that model's inertias are; otherwise (no model file, a model without
muscles, or "generic") Rajagopal's F_max × (mass/75.337 kg)^(2/3).

Cost (``normaliser``, ``exponent``): thesis eq. 3.13, Σ (f/F_max)³, is the default. OpenSim's
Σ a² with a = f / (F_max·f_l·f_v·cos α) is available ("active", 2): rigid-tendon fibre lengths
are unreliable for the long-tendon units (``_active_capacity_N``).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .dynamics import ExternalWrench, InverseDynamicsResult, Kinematics, forward_kinematics, inverse_dynamics
from .filtering import smooth_and_differentiate
from .grf import EstimatedGrf, estimate_grf
from .model import Model
from .muscle_paths import MusclePath, PathGeometry, path_geometry, read_muscle_paths
from .osim import read_osim
from .readers import CoordinateMotion, MotionMappingError, read_external_loads, read_motion
from .result import HipForcesResult
from .scaled import FootGeometry, osim_foot_geometry, scaled_model
from .seat import SeatReaction, misplaced_loads, seat_reaction
from .settings import HipForcesSettings
from .static_optimisation import (
    StaticOptimisationResult,
    hip_contact_force_on_head,
    solve_static_optimisation,
)
from .strengths import ModelStrengths, model_strengths, model_units

ProgressCallback = Callable[[float, str], None]

#: femur length (hip centre to knee centre) of the Rajagopal model the muscle fit comes from
RAJAGOPAL_FEMUR_LENGTH_M = 0.4096
#: coordinates whose absence is an error; any other model coordinate missing defaults to 0
CORE_COORDINATES = (
    "pelvis_tilt", "pelvis_list", "pelvis_rotation", "pelvis_tx", "pelvis_ty", "pelvis_tz",
    "hip_flexion_{s}", "hip_adduction_{s}", "hip_rotation_{s}", "knee_angle_{s}",
)  # fmt: skip


def load_model(
    model_osim: str | Path | ET.Element | None, height_m: float | None, mass_kg: float | None
) -> tuple[Model, dict[str, FootGeometry]]:
    """The OpenSim model (a file or its parsed root) if given, else the §3.3.1 model scaled to
    height and mass."""
    if model_osim is not None:
        model = read_osim(model_osim)
        return model, osim_foot_geometry(model)
    if height_m is None or mass_kg is None:
        raise ValueError("give either an OpenSim model or the patient's height and mass")
    return scaled_model(height_m, mass_kg)


def knee_flexion_sign(model: Model, side: str) -> float:
    """+1 if the model's knee angle is positive in flexion (Rajagopal), −1 if negative (gait2392)."""
    coordinate = model.coordinates.get(f"knee_angle_{side}")
    return 1.0 if coordinate is not None and coordinate.range[1] > 1.0 else -1.0


def femur_length_m(model: Model, side: str) -> float:
    """Hip-to-knee-centre distance at zero knee angle, for scaling the muscle geometry."""
    knee = next(j for j in model.joints if j.parent == model.body(f"femur_{side}"))
    offset = np.asarray(knee.parent_offset_m, float).copy()
    for ax in knee.axes:
        if ax.kind == "translation":
            offset += ax.function.evaluate(np.zeros(1))[0][0] * np.asarray(ax.axis)
    return float(np.linalg.norm(offset))


def map_motion(motion: CoordinateMotion, model: Model, side: str) -> tuple[np.ndarray, list[str]]:
    """(n, n_coordinates) array in the model's coordinate order; notes on defaults."""
    other = "l" if side == "r" else "r"
    required = [c.format(s=side) for c in CORE_COORDINATES] + [
        c.format(s=other) for c in CORE_COORDINATES[6:]
    ]
    required = [c for c in required if c in model.coordinates]
    motion.require(required)
    notes = []
    columns = []
    motion_knee_positive = _knee_positive_in_flexion(motion)
    dependent = {c.dependent for c in model.couplers}  # set from their independent coordinate
    for name, coordinate in model.coordinates.items():
        if name in dependent:
            columns.append(np.zeros(motion.n_frames))
        elif name in motion.coordinates:
            value = motion.coordinates[name]
            if name.startswith("knee_angle") and motion_knee_positive != (
                knee_flexion_sign(model, name[-1]) > 0
            ):
                value = -value
            columns.append(value)
        else:
            columns.append(np.full(motion.n_frames, coordinate.default_value))
            notes.append(name)
    out = [f"coordinates absent from the motion, held at their default: {', '.join(notes)}"] if notes else []
    values = np.stack(columns, axis=1)
    gaps = [name for name, ok in zip(model.coordinates, np.isfinite(values).all(axis=0)) if not ok]
    if gaps:
        raise MotionMappingError(
            f"{motion.source or 'motion'}: non-finite values in coordinates: " + ", ".join(gaps)
        )
    return values, out


def _knee_positive_in_flexion(motion: CoordinateMotion) -> bool:
    """Rajagopal files flex the knee positively, gait2392 files negatively."""
    if any(name.endswith("_beta") for name in motion.coordinates):  # only Rajagopal has knee_angle_*_beta
        return True
    knees = [motion.coordinates[k] for k in ("knee_angle_r", "knee_angle_l") if k in motion.coordinates]
    if not knees:
        return False
    return float(np.median(np.concatenate(knees))) > 0.0


def _measured_loads(measured, time_s: np.ndarray) -> list[ExternalWrench]:
    loads = []
    for load in measured:
        force, point, torque = load.at(time_s)
        loads.append(ExternalWrench(load.body, force, point, torque))
    return loads


@dataclass(frozen=True)
class RecordedDynamics:
    """A recorded motion's inverse dynamics, before any muscle is solved for: the model, the
    filtered coordinates (rad or m, their rates), the external loads (measured plates with the
    seat's estimated reaction, or the estimate from the kinematics) and the Newton–Euler result
    (``dynamics.inverse_dynamics``: generalised forces and each joint's wrench on its child, ground
    frame). ``notes`` are the run's so far."""

    model: Model
    osim_root: ET.Element | None
    names: list[str]
    q: dict[str, np.ndarray]
    qd: dict[str, np.ndarray]
    qdd: dict[str, np.ndarray]
    time_s: np.ndarray
    loads: list[ExternalWrench]
    grf_source: str
    estimated: EstimatedGrf | None
    seated: SeatReaction | None
    dynamics: InverseDynamicsResult
    notes: list[str]


def recorded_dynamics(
    motion_path: str | Path,
    settings: HipForcesSettings = HipForcesSettings(),
    progress: Callable[[float, str], None] = lambda fraction, message: None,
    **recording,
) -> RecordedDynamics:
    """The first half of ``hip_forces``: model, motion, filter, ground (and seat) reactions and the
    inverse dynamics of the whole body, for any joint's loads. ``recording``: ``hip_forces``'s keyword
    arguments ``grf_mot``, ``grf_xml``, ``height_m``, ``mass_kg``, ``model_osim``, ``support``,
    ``seat`` (same meaning)."""
    unknown = set(recording) - {"grf_mot", "grf_xml", "height_m", "mass_kg", "model_osim", "support", "seat"}
    if unknown:
        raise TypeError(f"recorded_dynamics() got unexpected arguments {sorted(unknown)}")
    grf_mot, grf_xml, model_osim = (recording.get(k) for k in ("grf_mot", "grf_xml", "model_osim"))
    height_m, mass_kg, support, seat = (recording.get(k) for k in ("height_m", "mass_kg", "support", "seat"))
    s = settings.side_code
    cutoff_hz = settings.cutoff_hz
    if (grf_mot is None) != (grf_xml is None):
        raise ValueError("measured ground reactions need both the .mot data and the .xml setup")
    progress(0.0, "loading model")
    osim_root = None if model_osim is None else ET.parse(model_osim).getroot()  # parsed once per run
    model, feet = load_model(osim_root, height_m, mass_kg)
    progress(0.1, "reading motion")
    motion = read_motion(motion_path, thigh_length_m=femur_length_m(model, s))
    values, notes = map_motion(motion, model, s)
    notes = motion.notes + notes
    names = list(model.coordinates)
    progress(0.2, "filtering")
    smooth = smooth_and_differentiate(motion.time_s, values, cutoff_hz)
    q = {c: smooth.value[:, i] for i, c in enumerate(names)}
    qd = {c: smooth.rate[:, i] for i, c in enumerate(names)}
    qdd = {c: smooth.acceleration[:, i] for i, c in enumerate(names)}
    progress(0.3, "ground reactions")
    estimated: EstimatedGrf | None = None
    seated: SeatReaction | None = None
    time_s = motion.time_s
    if grf_mot is not None:
        measured = read_external_loads(grf_mot, grf_xml)
        covered = (time_s >= max(m.time_s[0] for m in measured) - 1e-9) & (
            time_s <= min(m.time_s[-1] for m in measured) + 1e-9
        )
        if not covered.any():
            raise ValueError(f"{grf_mot}: ground reactions do not overlap the motion's time range")
        if not covered.all():
            # filtered over the whole trial (no edge effects), reported where forces were measured
            notes.append(f"{int((~covered).sum())} frames outside the measured GRF time range dropped")
            time_s = time_s[covered]
            q, qd, qdd = ({c: v[covered] for c, v in d.items()} for d in (q, qd, qdd))
        loads = _measured_loads(measured, time_s)
        grf_source = "measured"
        if settings.seat_from_plates:
            seated = seat_reaction(model, q, qd, qdd, time_s, loads, grf=settings.grf)
            loads = loads + seated.loads
            notes += seated.notes
        notes += misplaced_loads(model, forward_kinematics(model, q, qd, qdd), loads[: len(measured)])
    else:
        estimated = estimate_grf(model, feet, q, qd, qdd, time_s, settings.grf, support, seat)
        loads = estimated.loads
        grf_source = "estimated"
        notes += estimated.notes
    progress(0.5, "inverse dynamics")
    dyn = inverse_dynamics(model, q, qd, qdd, loads)
    return RecordedDynamics(model, osim_root, names, q, qd, qdd, time_s, loads, grf_source, estimated, seated,
                            dyn, notes)


def hip_forces(
    motion_path: str | Path,
    settings: HipForcesSettings = HipForcesSettings(),
    *,
    grf_mot: str | Path | None = None,
    grf_xml: str | Path | None = None,
    height_m: float | None = None,
    mass_kg: float | None = None,
    model_osim: str | Path | None = None,
    on_progress: ProgressCallback | None = None,
    support: np.ndarray | None = None,
    seat: np.ndarray | None = None,
) -> HipForcesResult:
    """Per-frame hip angles and hip contact force (on the head, femur frame) of one hip.

    ``settings``: what is computed (side, filter, balance, strengths, paths, cost, GRF estimate;
    ``settings.py``). ``model_osim``: an OpenSim model whose inertial parameters and joint
    centres are used as they are (``height_m``/``mass_kg`` are then ignored); otherwise the
    §3.3.1 model is scaled to ``height_m`` and ``mass_kg``. ``grf_mot`` + ``grf_xml``: measured
    external loads (OpenSim), the result then covers only the frames inside their time range;
    without them the ground (and seat) reactions are estimated from the kinematics. With measured
    loads and a seated phase in the data (``settings.seat_from_plates``), seat-off and the phases
    come from the data and the seat's reaction is estimated before seat-off (``seat.py``).
    ``support`` / ``seat``: optional (n, 2) contact flags (right, left) of the feet / thighs
    overriding the detection. A left hip is mirrored into the right-hip frame (Z negated) as
    docs/conventions.md states.
    """
    s = settings.side_code
    balance, exponent = settings.balance, settings.exponent
    muscle_strengths, muscle_geometry, normaliser = (
        settings.muscle_strengths, settings.muscle_geometry, settings.normaliser
    )
    cutoff_hz = settings.cutoff_hz

    def progress(fraction: float, message: str) -> None:
        if on_progress is not None:
            on_progress(fraction, message)

    rec = recorded_dynamics(motion_path, settings, progress, grf_mot=grf_mot, grf_xml=grf_xml, height_m=height_m,
                            mass_kg=mass_kg, model_osim=model_osim, support=support, seat=seat)
    model, osim_root, names, notes = rec.model, rec.osim_root, rec.names, rec.notes
    q, qd, qdd, time_s, loads, dyn = rec.q, rec.qd, rec.qdd, rec.time_s, rec.loads, rec.dynamics
    estimated, seated, grf_source = rec.estimated, rec.seated, rec.grf_source
    progress(0.7, "static optimisation")
    model_muscles = read_muscle_paths(osim_root) if osim_root is not None else {}
    strengths = None
    if model_osim is not None and muscle_strengths == "model":
        from engine.muscles import RECORDED_UNIT_SET

        strengths = model_strengths({n: m.max_isometric_force_N for n, m in model_muscles.items()}, s,
                                    RECORDED_UNIT_SET)
        if strengths is None:
            notes.append("the model's muscles do not cover the engine's units: generic strengths used")
        else:
            notes.append(f"muscle strengths from the model ({strengths.family} muscle names)")
    paths = None
    if model_osim is not None and muscle_geometry == "model":
        paths = _model_paths(model, model_muscles, s, q, notes, dyn.kinematics)
    hip = _hip_contact(
        model, s, q, qd, dyn, notes, balance, _SoSettings(strengths, normaliser, exponent, paths)
    )
    progress(0.9, "collecting results")
    root = model.joints[0]
    feet_loads = loads if seated is None else loads[: len(loads) - len(seated.loads)]  # the plates only
    grf_force, grf_cop = _grf_by_side(model, feet_loads, estimated, len(time_s))
    result = HipForcesResult(
        time_s=time_s,
        side="right" if s == "r" else "left",
        hip_flexion_deg=np.rad2deg(hip.angles_rad[:, 0]),
        hip_adduction_deg=np.rad2deg(hip.angles_rad[:, 1]),
        hip_rotation_deg=np.rad2deg(hip.angles_rad[:, 2]),
        hip_force_on_head_femur_N=hip.force_on_head_femur_N,
        hip_moment_Nm=hip.moment_Nm,
        reserve_torques_Nm=hip.solution.reserve_torques_Nm[:, :3],
        muscle_names=hip.muscle_names,
        muscle_forces_N=hip.solution.muscle_forces_N,
        static_optimisation_converged=hip.solution.converged,
        grf_source=grf_source,
        grf_force_N=grf_force,
        grf_cop_m=grf_cop,
        support=None if estimated is None else estimated.support,
        joint_torques={c: dyn.generalized_forces[c] for c in names if c in dyn.generalized_forces},
        pelvis_residuals={c: dyn.generalized_forces[c] for c in root.coordinates},
        coordinate_is_rotational={c: model.coordinates[c].rotational for c in names},
        mass_kg=model.mass_kg,
        body_weight_N=model.mass_kg * float(np.linalg.norm(model.gravity_m_s2)),
        model=model,
        cutoff_hz=cutoff_hz,
        source=str(motion_path),
        notes=notes,
        balance=balance,
        muscle_strengths="generic" if strengths is None else "model",
        muscle_geometry="fit" if paths is None else "model",
        seat=_seat_flags(estimated, seated),
        seat_off_s=tuple(estimated.seat_off_s) if estimated is not None
        else () if seated is None else tuple(seated.phases.seat_off_s),
        phase=None if seated is None or not seated.phases.seat_off_s else seated.phases.phase,
        seat_force_N=None if seated is None else seated.force_N,
    )
    progress(1.0, "done")
    return result


def _seat_flags(estimated: EstimatedGrf | None, seated: SeatReaction | None) -> np.ndarray | None:
    """(n, 2) thighs on the seat: estimated, or (measured plates) both while the data say seated."""
    if estimated is not None:
        return estimated.seat
    if seated is None:
        return None
    return np.repeat(seated.phases.seated[:, None], 2, axis=1)


@dataclass(frozen=True)
class _SoSettings:
    strengths: ModelStrengths | None  # None: generic Rajagopal strengths × mass^(2/3)
    normaliser: str
    exponent: float
    paths: tuple[PathGeometry, PathGeometry] | None = None  # (hip units, 15 leg muscles); None: the fit


def _model_paths(
    model: Model,
    paths: dict[str, MusclePath],
    s: str,
    q: dict,
    notes: list[str],
    kinematics: Kinematics | None = None,
) -> tuple[PathGeometry, PathGeometry] | None:
    """The model's own muscle paths for the engine's units on side ``s`` (on the body poses of the
    inverse dynamics, ``kinematics``, if given), or None (noted) when the model's muscles do not cover them
    or need wrapping: the fitted Rajagopal geometry is used then."""
    from engine import muscles

    try:
        found = model_units({n: p.max_isometric_force_N for n, p in paths.items()}, s, muscles.RECORDED_UNIT_SET)
        if found is None:
            if paths:
                notes.append(
                    "the model's muscles do not cover the engine's units: fitted Rajagopal muscle paths used"
                )
            return None
        family, members = found
        hip = {u: members[u] for u in muscles.unit_names(muscles.RECORDED_UNIT_SET)}
        leg = {u: m for u, m in members.items() if u not in hip}
        hip_coordinates = (f"hip_flexion_{s}", f"hip_adduction_{s}", f"hip_rotation_{s}", f"knee_angle_{s}")
        bodies = {"pelvis": model.body("pelvis"), "femur": model.body(f"femur_{s}"), "kinematics": kinematics}
        hip_geometry = path_geometry(model, paths, hip, q, hip_coordinates, **bodies)
        leg_geometry = path_geometry(model, paths, leg, q, (f"knee_angle_{s}", f"ankle_angle_{s}"), **bodies)
    except (KeyError, ValueError) as exc:
        notes.append(
            f"the model's muscle paths cannot be evaluated here ({exc}): fitted Rajagopal paths used"
        )
        return None
    notes.append(f"muscle paths from the model ({family}, via points evaluated on the motion)")
    return hip_geometry, leg_geometry


@dataclass(frozen=True)
class _HipContact:
    angles_rad: np.ndarray  # (n, 3) flexion, adduction, internal rotation
    moment_Nm: np.ndarray  # (n, 3) about the same axes
    muscle_names: tuple[str, ...]
    solution: StaticOptimisationResult
    force_on_head_femur_N: np.ndarray  # (n, 3), right-hip frame


def _hip_contact(
    model: Model, s: str, q: dict, qd: dict, dyn, notes: list[str], balance: str, settings: _SoSettings
) -> _HipContact:
    """Eqs. 3.13–3.16 for hip ``s`` with the engine's hip units (``RECORDED_UNIT_SET``; the fitted Rajagopal
    geometry scaled by femur length, or the model's own paths in ``settings.paths``; F_max by
    mass^(2/3) or the model's own), plus, for ``balance="leg"``,
    the knee and ankle moments with the 15 knee/ankle muscles; notes what had to be clamped or
    reserved."""
    from engine import muscles  # loads the fitted muscle tables only when needed

    angles = np.stack([q[f"hip_flexion_{s}"], q[f"hip_adduction_{s}"], q[f"hip_rotation_{s}"]], axis=1)
    knee_sign = knee_flexion_sign(model, s)
    geometry_angles = np.column_stack([angles, knee_sign * q[f"knee_angle_{s}"]])
    length_scale = femur_length_m(model, s) / RAJAGOPAL_FEMUR_LENGTH_M
    unit_set = muscles.RECORDED_UNIT_SET
    units = muscles.scaled_muscles(muscles.MODEL_HEIGHT_M * length_scale, model.mass_kg, unit_set)
    if settings.strengths is not None:
        units = tuple(
            replace(u, max_isometric_force_N=float(f)) for u, f in zip(units, settings.strengths.hip_N)
        )
    if settings.paths is None:
        fitted = np.deg2rad(np.asarray(muscles.FITTED_RANGE_DEG))
        clipped = np.clip(geometry_angles, fitted[:, 0], fitted[:, 1])
        outside = np.any(np.abs(clipped - geometry_angles) > np.deg2rad(1.0), axis=1)  # ignore filter ripple
        if outside.any():
            notes.append(
                f"{int(outside.sum())} frames outside the muscle-geometry fit range {muscles.FITTED_RANGE_DEG} deg: clamped"
            )
        hip_units_arms = muscles.moment_arms_m(*clipped.T, length_scale=length_scale, unit_set=unit_set)  # (n, m, 4)
        directions = muscles.force_direction_on_femur(*clipped.T, unit_set=unit_set)
    else:
        hip_paths = settings.paths[0]
        # the model's own fibre and tendon lengths belong to its paths
        units = tuple(
            replace(u, optimal_fiber_length_m=float(lo), tendon_slack_length_m=float(lt),
                    pennation_at_optimal_rad=float(a))
            for u, lo, lt, a in zip(units, hip_paths.optimal_fiber_length_m, hip_paths.tendon_slack_length_m,
                                    hip_paths.pennation_at_optimal_rad)
        )  # fmt: skip
        hip_units_arms = hip_paths.moment_arm_m * np.array([1.0, 1.0, 1.0, knee_sign])  # knee column: flexion
        directions = hip_paths.direction_femur.copy()
        if s == "l":
            directions[..., 2] *= -1.0  # mirror into the right-hip frame, as the net force below
    hip_moment = np.stack(
        [dyn.generalized_forces[f"hip_{k}_{s}"] for k in ("flexion", "adduction", "rotation")], 1
    )
    n = len(geometry_angles)
    max_force = np.broadcast_to(np.array([u.max_isometric_force_N for u in units]), (n, len(units)))
    if settings.normaliser == "active":
        rates = np.stack([qd[f"hip_flexion_{s}"], qd[f"hip_adduction_{s}"], qd[f"hip_rotation_{s}"],
                          knee_sign * qd[f"knee_angle_{s}"]], axis=1)  # fmt: skip
        lengths = (
            muscles.mtu_length_m(*clipped.T, length_scale=length_scale, unit_set=unit_set)
            if settings.paths is None
            else settings.paths[0].length_m
        )  # (n, m) m
        max_force = _active_capacity_N(units, lengths, rates, hip_units_arms)
    if balance == "hip":
        arms, moment = hip_units_arms[:, :, :3], hip_moment
    else:
        leg_paths = None if settings.paths is None else settings.paths[1]
        arms, moment, leg_force = _leg_problem(
            model, s, q, dyn, hip_units_arms, knee_sign, length_scale, leg_paths
        )
        if settings.strengths is not None:
            leg_force = settings.strengths.leg_N
        max_force = np.concatenate([max_force, np.broadcast_to(leg_force, (n, len(leg_force)))], axis=1)
    solution = solve_static_optimisation(arms, max_force, moment, exponent=settings.exponent)
    femur = model.body(f"femur_{s}")
    R = dyn.kinematics.bodies[femur].R_ground_body
    net_femur = np.einsum("nji,nj->ni", R, dyn.joint_force_on_child_N[model.joint_of_child(femur).name])
    if s == "l":
        net_femur[:, 2] *= -1.0  # mirror into the right-hip frame
    if not solution.converged.all():
        notes.append(f"static optimisation did not converge on {int((~solution.converged).sum())} frames")
    if (~solution.balanced).any():
        joints = "hip" if balance == "hip" else "hip/knee/ankle"
        notes.append(
            f"muscles could not balance the {joints} moments on {int((~solution.balanced).sum())} frames: reserves used"
        )
    # only the hip units cross the hip: the knee/ankle muscles are internal to the leg (eq. 3.16)
    hip_forces_N = solution.muscle_forces_N[:, : len(units)]
    force = hip_contact_force_on_head(net_femur, hip_forces_N, directions)
    names = tuple(u.name for u in units)
    if balance == "leg":
        from engine.muscles import leg

        names += tuple(m.name for m in leg.leg_muscles())
    return _HipContact(angles, hip_moment, names, solution, force)


def _active_capacity_N(
    units, lengths_m: np.ndarray, rates_rad_s: np.ndarray, arms_m: np.ndarray
) -> np.ndarray:
    """(n, m) active strength of the m hip units at activation 1: F_max·f_l(l~)·f_v(v~)·cos α (N).

    What OpenSim's static optimisation divides by with use_muscle_physiology
    (``Muscle::calcInextensibleTendonActiveFiberForce(s, 1)``): rigid tendon of slack length,
    fibre state from the musculotendon length and lengthening speed (``muscles.mtu``, De Groote
    2016 curves, thesis eqs. 4.2–4.3); musculotendon lengths (n, m) m, rates (n, 4) rad/s about
    [hip flexion, adduction, internal rotation, knee flexion], arms (n, m, 4) m. Floored at 0.1 % of
    F_max so a muscle far off its plateau stays expensive but finite.

    Not the default: (1) with a rigid tendon the fibre length of the long-tendon units is off by
    tendon strain × l_ts / l_opt: the De Groote tendon stretches 3.3 % at half F_max, i.e. 0.19 l_opt
    for rectus femoris (l_ts/l_opt = 5.9; tfl 4.7, piriformis 4.4, semimembranosus 3.9, biceps long
    head 3.4), where f_l is steep;
    (2) the 15 knee/ankle muscles have moment-arm tables but no lengths, so they keep F_max and
    would compete with de-rated hip units on unequal terms. The F_max-normalised cost of eq. 3.13
    stays the default; it also matches OpenSim's peak and vector error better (module docstring).
    """
    from engine.muscles import hill, mtu

    length = lengths_m
    velocity = -np.einsum("nmj,nj->nm", arms_m, rates_rad_s)  # lengthening, m/s
    params = mtu.ParameterArrays.of(units)
    state = mtu.rigid_tendon_fiber_state(length, velocity, params)
    capacity = (hill.active_force_length(state.normalized_length)
                * hill.force_velocity(state.normalized_velocity) * state.cos_pennation)  # fmt: skip
    return params.max_isometric_force_N * np.maximum(capacity, 1e-3)


def _leg_problem(
    model: Model,
    s: str,
    q: dict,
    dyn,
    hip_units_arms: np.ndarray,
    knee_sign: float,
    length_scale: float,
    leg_paths: PathGeometry | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Moment arms (n, 36, 5), moments (n, 5) about [hip flexion, adduction, internal rotation,
    knee flexion, ankle dorsiflexion] and F_max (15,) of the knee/ankle muscles, for the
    whole-leg static optimisation (the hip units do not cross the ankle). ``leg_paths``: the
    model's own paths of the 15 muscles (moment arms about knee angle and ankle angle) instead of
    the fitted Rajagopal tables."""
    from engine.muscles import leg

    knee_flexion = knee_sign * q[f"knee_angle_{s}"]
    ankle = q.get(f"ankle_angle_{s}", np.zeros_like(knee_flexion))
    if leg_paths is None:
        leg_arms = leg.leg_moment_arms_m(knee_flexion, ankle, length_scale=length_scale)  # (n, 15, 2)
    else:
        leg_arms = leg_paths.moment_arm_m * np.array([knee_sign, 1.0])
    n, m_hip = hip_units_arms.shape[:2]
    arms = np.zeros((n, m_hip + leg_arms.shape[1], 5))
    arms[:, :m_hip, :4] = hip_units_arms
    arms[:, m_hip:, 3:] = leg_arms
    zero = np.zeros(n)
    moment = np.column_stack(
        [
            dyn.generalized_forces[f"hip_flexion_{s}"],
            dyn.generalized_forces[f"hip_adduction_{s}"],
            dyn.generalized_forces[f"hip_rotation_{s}"],
            knee_sign * dyn.generalized_forces.get(f"knee_angle_{s}", zero),
            dyn.generalized_forces.get(f"ankle_angle_{s}", zero),
        ]
    )
    leg_force = np.array([m.max_isometric_force_N for m in leg.leg_muscles(model.mass_kg)])
    return arms, moment, leg_force


def _grf_by_side(model: Model, loads: list[ExternalWrench], estimated: EstimatedGrf | None, n: int):
    """Ground reaction force (N) and point (m) per side, ground frame."""
    if estimated is not None:
        return estimated.force_N, estimated.cop_m
    force, point = (
        {"r": np.zeros((n, 3)), "l": np.zeros((n, 3))},
        {"r": np.zeros((n, 3)), "l": np.zeros((n, 3))},
    )
    for load in loads:
        for side in ("r", "l"):
            if model.body(f"calcn_{side}") == load.body or load.body.endswith(f"_{side}"):
                force[side] = force[side] + load.force_ground_N
                point[side] = load.point_ground_m
    return force, point


__all__ = ["MotionMappingError", "hip_forces", "load_model"]
