"""The 12-DoF knee: quasi-static equilibrium of femur and patella on a fixed tibia, per frame.

*Predictive Dynamic Simulation of Human Movement Following Hip and Knee Replacement*, PhD thesis,
§5.4.1. The tibia is fixed. The femur moves relative to the tibia with DM.osim's ``knee_r``
coordinates (flex, add, rot, tx, ty, tz: the tibia's offset frame in the femur's), the patella
relative to the femur with ``pf_r``'s six. Knee flexion is prescribed per frame; the 11 other
coordinates are the unknowns. The residual is the femur's force balance (3), its moment balance
about the joint's add and rot axes (2: the flexion moment is carried by the muscles of the
musculoskeletal model that produced the loads) and the patella's force and moment balance (6),
under the frame's ``KneeLoads`` (the femur wrench; each knee muscle's tension along its DM path
line), the ligaments (straight lines between attachments that move with their bodies, eqs. 5.1–5.2)
and the four contacts MFC–MTP, LFC–LTP, P–MTG, P–LTG (eqs. 5.3–5.5 at zero sliding velocity).

Why quasi-static Newton and not forward dynamics (the thesis integrates the 12-DoF model in
time): with k_v = 2e9 N/m³ the contact is so stiff that an explicit or implicit integrator needs
sub-millisecond steps and many of them per frame, while the motions here are slow (a sit-to-stand
in ~2 s), so the knee's own inertia is negligible next to loads of several body weights. Solving
the equilibrium at each frame (as OpenSim JAM's COMAK does for its secondary coordinates) gives
the same secondary kinematics without the transient, takes a handful of Newton steps per frame
warm-started from the previous one, and yields a yes/no convergence verdict per frame.

Method: Levenberg–Marquardt-damped Newton on the scaled residual (forces / body weight, moments /
(body weight × 0.05 m)), with a forward-difference Jacobian evaluated as one vectorised batch of 12
states, and a line search over five step lengths (also one batch). A frame converges when every
scaled residual is below ``tolerance`` (default 1e-3: 0.1 % of body weight). Frames are solved
outward from the least-flexed one, each from a secant prediction of its two solved neighbours
(kept only if it converged within 15° / 10 mm of its neighbour's answer: where the neighbours differ
much, as across seat-off, the prediction can land on a second equilibrium), or failing that from its
neighbour with flexion jumps above ``max_flexion_step_deg`` bridged by intermediate solves. Given a
previous solution (``initial``: a perturbed placement), all frames are solved at once as one batch;
a frame whose answer moved more than 15° or 10 mm from its guess is re-solved by continuation (a
poor guess can reach a spurious equilibrium, e.g. the patella proximal of the trochlea). An
unconverged frame keeps its ``converged=False`` flag and is excluded by ``KneeFrames.usable``.

Simplifications (documented choices): muscle lines are straight from the knee body's path point to
the adjacent path point (DM's wrap surfaces are not used); the rectus femoris origin (pelvis) and
the gastrocnemius insertion (calcaneus) are placed with the hip and ankle at their neutral pose
(they are 0.4 m from the knee, so their direction changes by a few degrees only); no reaction is
applied to the pelvis/calcaneus.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import contact as contact_law
from .ligaments import LigamentSet, ligament_force_N
from .loads import KneeLoads
from .placement import Placement, place_implant, tibial_component_centre_m

TIBIA, FEMUR, PATELLA = 0, 1, 2
BODY_INDEX = {"tibia_r": TIBIA, "femur_r": FEMUR, "patella_r": PATELLA}
#: contact pairs: (name, convex sphere a, sphere b); the force acts on a's body, minus on b's
CONTACT_PAIRS = (("medial", "MFC", "MTP"), ("lateral", "LFC", "LTP"), ("pf_medial", "P", "MTG"), ("pf_lateral", "P", "LTG"))
KNEE_FREE = ("knee_add_r", "knee_rot_r", "knee_tx_r", "knee_ty_r", "knee_tz_r")
PF_FREE = ("pf_flex_r", "pf_rot_r", "pf_tilt_r", "pf_tx_r", "pf_ty_r", "pf_tz_r")
UNKNOWNS = KNEE_FREE + PF_FREE
#: scale of each unknown for the solver (rad or m): one unit ~ a typical change
_UNKNOWN_SCALE = np.array([0.02, 0.02, 1e-3, 1e-3, 1e-3, 0.02, 0.02, 0.02, 1e-3, 1e-3, 1e-3])
_FD_STEP = 1e-4  # in scaled units: 2e-6 rad, 1e-7 m
_MOMENT_LENGTH_M = 0.05
_LINE_SEARCH = np.array([1.0, 0.5, 0.25, 0.1, 0.03])
#: a warm-started frame whose solution moved more than this from its guess (rad or m, per unknown)
#: is re-solved by continuation
_FAR_FROM_GUESS = np.array([0.26, 0.26, 0.01, 0.01, 0.01, 0.26, 0.26, 0.26, 0.01, 0.01, 0.01])
G_M_S2 = 9.80665


# ---------------------------------------------------------------------------------- geometry
def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b over the last axis (np.cross without its axis bookkeeping: this is the hot path)."""
    a, b = np.broadcast_arrays(a, b)
    out = np.empty(a.shape)
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _rotations(axis: np.ndarray, angle_rad: np.ndarray) -> np.ndarray:
    """Rodrigues rotations (B, 3, 3) about one unit axis by angles (B,)."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    s, c = np.sin(angle_rad)[:, None, None], np.cos(angle_rad)[:, None, None]
    return np.eye(3) + s * kx + (1 - c) * (kx @ kx)


@dataclass(frozen=True)
class _Joint:
    """A CustomJoint's transform, vectorised: child body pose in parent body for q (B, 6)."""

    coordinates: tuple[str, ...]
    rot_axes: tuple  # (coordinate index, axis (3,), slope, intercept) × 3
    trans_axes: tuple
    parent_R: np.ndarray
    parent_p: np.ndarray
    child_R: np.ndarray
    child_p: np.ndarray

    @classmethod
    def from_dm(cls, joint) -> _Joint:
        index = {name: i for i, name in enumerate(joint.coordinates)}

        def axes(items):
            return tuple((index[a.coordinate], np.asarray(a.axis, float), float(a.slope), float(a.intercept)) for a in items)

        return cls(
            tuple(joint.coordinates),
            axes(joint.rotations),
            axes(joint.translations),
            joint.parent.rotation,
            np.asarray(joint.parent.translation_m, float),
            joint.child.rotation,
            np.asarray(joint.child.translation_m, float),
        )

    def pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
        """(R (B,3,3), p (B,3)) of the child body in the parent body, and the joint's rotation axes
        in the parent body frame (B,3) × 3 (for the angular velocity of each rotation coordinate)."""
        b = q.shape[0]
        rotation = np.broadcast_to(np.eye(3), (b, 3, 3))
        axes_parent = []
        for i, axis, slope, intercept in self.rot_axes:
            axes_parent.append(slope * (self.parent_R @ (rotation @ axis).T).T)
            rotation = rotation @ _rotations(axis, slope * q[:, i] + intercept)
        p_joint = np.zeros((b, 3))
        for i, axis, slope, intercept in self.trans_axes:
            p_joint = p_joint + (slope * q[:, i] + intercept)[:, None] * axis
        r_body = self.parent_R @ rotation @ self.child_R.T
        p_body = self.parent_p + p_joint @ self.parent_R.T - np.einsum("bij,j->bi", r_body, self.child_p)
        return r_body, p_body, axes_parent


@dataclass(frozen=True)
class _MuscleLine:
    """A knee muscle's line of action: it pulls ``body_a`` at ``point_a`` towards ``point_b``
    (fixed in ``body_b``) and, when ``reaction_on_b``, body_b at point_b towards point_a."""

    name: str
    body_a: int
    point_a_m: np.ndarray
    body_b: int
    point_b_m: np.ndarray
    reaction_on_b: bool


@dataclass(frozen=True)
class KneeModel:
    """Everything body-fixed the 12-DoF solve needs (SI, DM body frames), for one placement."""

    knee_joint: _Joint
    pf_joint: _Joint
    flex_index: int
    knee_free_index: np.ndarray
    sphere_body: dict[str, int]
    sphere_centre_m: dict[str, np.ndarray]
    sphere_radius_m: dict[str, float]
    sphere_concave: dict[str, bool]
    ligaments: LigamentSet
    lig_origin_body: np.ndarray
    lig_insertion_body: np.ndarray
    tibiofemoral: np.ndarray  # (L,) bool: one end on the tibia, the other on the femur
    muscles: dict[str, _MuscleLine]
    femur_knee_origin_m: np.ndarray  # knee_r's femur-side origin, femur_r
    hip_centre_femur_m: np.ndarray
    tibial_knee_centre_m: np.ndarray  # knee_r's tibia-side origin, tibia_r
    ankle_centre_tibia_m: np.ndarray
    tibial_component_centre_m: np.ndarray
    initial_knee_q: np.ndarray  # DM default coordinates (6,)
    initial_pf_q: np.ndarray

    @classmethod
    def build(cls, dm, implant, ligaments: LigamentSet, placement: Placement | None = None) -> KneeModel:
        placed = place_implant(implant, placement or Placement())
        knee = _Joint.from_dm(dm.knee_r)
        pf = _Joint.from_dm(dm.pf_r)
        flex_index = dm.knee_r.coordinates.index("knee_flex_r")
        free = np.array([dm.knee_r.coordinates.index(c) for c in KNEE_FREE])
        if tuple(dm.pf_r.coordinates) != PF_FREE:
            raise ValueError(f"pf_r coordinates {dm.pf_r.coordinates} differ from {PF_FREE}")
        spheres = placed.spheres
        # neutral hip/ankle/subtalar: each child offset frame sits on its parent offset frame
        hip_parent = np.asarray(dm.joints["hip_r"].parent.translation_m, float)
        hip_child = np.asarray(dm.joints["hip_r"].child.translation_m, float)
        ankle_parent = np.asarray(dm.joints["ankle_r"].parent.translation_m, float)
        subtalar_parent = np.asarray(dm.joints["subtalar_r"].parent.translation_m, float)
        for name in ("hip_r", "ankle_r", "subtalar_r"):
            joint = dm.joints[name]
            if np.any(joint.parent.orientation_rad) or np.any(joint.child.orientation_rad) or (
                name != "hip_r" and np.any(joint.child.translation_m)
            ):
                raise ValueError(f"{name}: rotated or offset child frames are not supported")
        muscles = {}
        for name, muscle in dm.muscles.items():
            points = muscle.points
            knee_bodies = [p.body in ("patella_r",) for p in points]
            if any(knee_bodies):  # quadriceps: the line from the patella to the adjacent point
                first = knee_bodies.index(True)
                a, b = points[first], points[first - 1]
                if b.body == "femur_r":
                    point_b, reaction = b.location_m, True
                elif b.body == "pelvis":  # neutral hip: the pelvis offset of hip_r sits on the femur origin
                    point_b, reaction = hip_child + (b.location_m - hip_parent), False
                else:
                    raise ValueError(f"{name}: unsupported origin body {b.body}")
                muscles[name] = _MuscleLine(name, PATELLA, a.location_m, FEMUR, point_b, reaction)
            else:  # gastrocnemii: the last femur point towards the calcaneus (neutral ankle)
                femur_points = [i for i, p in enumerate(points) if p.body == "femur_r"]
                a, b = points[femur_points[-1]], points[femur_points[-1] + 1]
                if b.body != "calcn_r":
                    raise ValueError(f"{name}: unsupported insertion body {b.body}")
                point_b = ankle_parent + subtalar_parent + b.location_m
                muscles[name] = _MuscleLine(name, FEMUR, a.location_m, TIBIA, point_b, False)
        origin_body = np.array([BODY_INDEX[b] for b in ligaments.origin_body])
        insertion_body = np.array([BODY_INDEX[b] for b in ligaments.insertion_body])
        bodies = np.sort(np.stack([origin_body, insertion_body]), axis=0)
        tibiofemoral = (bodies[0] == TIBIA) & (bodies[1] == FEMUR)
        return cls(
            knee_joint=knee,
            pf_joint=pf,
            flex_index=flex_index,
            knee_free_index=free,
            sphere_body={n: BODY_INDEX[s.body] for n, s in spheres.items()},
            sphere_centre_m={n: np.asarray(s.centre_m, float) for n, s in spheres.items()},
            sphere_radius_m={n: float(s.radius_m) for n, s in spheres.items()},
            sphere_concave={n: bool(s.concave) for n, s in spheres.items()},
            ligaments=ligaments,
            lig_origin_body=origin_body,
            lig_insertion_body=insertion_body,
            tibiofemoral=tibiofemoral,
            muscles=muscles,
            femur_knee_origin_m=np.asarray(dm.knee_r.parent.translation_m, float),
            hip_centre_femur_m=hip_child,
            tibial_knee_centre_m=np.asarray(dm.knee_r.child.translation_m, float),
            ankle_centre_tibia_m=ankle_parent,
            tibial_component_centre_m=tibial_component_centre_m(placed),
            initial_knee_q=np.asarray(dm.knee_r.default_values, float),
            initial_pf_q=np.asarray(dm.pf_r.default_values, float),
        )

    @property
    def flexion_axis_femur(self) -> np.ndarray:
        """(3,) the knee's flexion axis in femur_r (knee_r's first rotation, so fixed in the femur;
        +flexion turns the tibia about it)."""
        first = self.knee_joint.rot_axes[0]
        if first[0] != self.flex_index:
            raise ValueError("knee_r's first rotation is not its flexion")
        _, axis, slope, _ = first
        return slope * (self.knee_joint.parent_R @ axis)

    # ------------------------------------------------------------------------------ kinematics
    def poses(self, flexion_rad, x: np.ndarray):
        """Body poses in the tibia frame for unknowns x (B, 11): R (3, B, 3, 3), p (3, B, 3), and the
        femur's add/rot/flexion axes in the tibia frame (B, 3) × 3."""
        b = x.shape[0]
        q_knee = np.empty((b, 6))
        q_knee[:, self.flex_index] = flexion_rad
        q_knee[:, self.knee_free_index] = x[:, :5]
        r_ft, p_ft, axes_f = self.knee_joint.pose(q_knee)  # tibia in femur
        r_tf = np.swapaxes(r_ft, 1, 2)
        p_tf = -np.einsum("bij,bj->bi", r_tf, p_ft)
        r_fp, p_fp, _ = self.pf_joint.pose(x[:, 5:])
        r_tp = r_tf @ r_fp
        p_tp = np.einsum("bij,bj->bi", r_tf, p_fp) + p_tf
        rot = np.stack([np.broadcast_to(np.eye(3), (b, 3, 3)), r_tf, r_tp])
        pos = np.stack([np.zeros((b, 3)), p_tf, p_tp])
        names = self.knee_joint.coordinates
        axis = {names[i]: axes_f[k] for k, (i, *_rest) in enumerate(self.knee_joint.rot_axes)}
        add_axis = np.einsum("bij,bj->bi", r_tf, axis["knee_add_r"])
        rot_axis = np.einsum("bij,bj->bi", r_tf, axis["knee_rot_r"])
        flex_axis = np.einsum("bij,bj->bi", r_tf, axis["knee_flex_r"])
        return rot, pos, (add_axis, rot_axis, flex_axis)

    @staticmethod
    def _to_tibia(rot, pos, body: int, point_m: np.ndarray) -> np.ndarray:
        return np.einsum("bij,j->bi", rot[body], point_m) + pos[body]

    @staticmethod
    def _to_tibia_many(rot, pos, bodies: np.ndarray, points_m: np.ndarray) -> np.ndarray:
        """Points (L, 3) on bodies (L,) -> (B, L, 3) in the tibia frame."""
        return np.einsum("lbij,lj->bli", rot[bodies], points_m) + np.swapaxes(pos[bodies], 0, 1)

    # ------------------------------------------------------------------------------ forces
    def forces(self, flexion_rad, x: np.ndarray, frame_loads: dict) -> dict:
        """All the forces at states x (B, 11), in the tibia frame, and the residual (B, 11).

        ``flexion_rad`` scalar or (B,); ``frame_loads`` from ``_frame_loads`` (arrays with a leading
        axis of 1 or B)."""
        rot, pos, (add_axis, rot_axis, flex_axis) = self.poses(flexion_rad, x)
        b = x.shape[0]
        force = np.zeros((3, b, 3))
        moment = np.zeros((3, b, 3))  # about each body's reference point (femur: knee origin; patella: origin)
        ref = np.stack([np.zeros((b, 3)), self._to_tibia(rot, pos, FEMUR, self.femur_knee_origin_m), pos[PATELLA]])

        def apply(body: int, f: np.ndarray, at: np.ndarray) -> None:
            if body == TIBIA:
                return
            force[body] += f
            moment[body] += _cross(at - ref[body], f)

        out: dict = {}
        for name, a, bname in CONTACT_PAIRS:
            ca = self._to_tibia(rot, pos, self.sphere_body[a], self.sphere_centre_m[a])
            cb = self._to_tibia(rot, pos, self.sphere_body[bname], self.sphere_centre_m[bname])
            volume, centroid, normal = contact_law.penetration(
                ca, self.sphere_radius_m[a], cb, self.sphere_radius_m[bname], self.sphere_concave[bname]
            )
            f = contact_law.contact_force(np.asarray(volume), np.asarray(normal), np.zeros_like(centroid))
            f = np.asarray(f).reshape(b, 3)
            apply(self.sphere_body[a], f, centroid)
            apply(self.sphere_body[bname], -f, centroid)
            out[f"{name}_force_on_a_N"] = f
            out[f"{name}_centroid_m"] = np.asarray(centroid).reshape(b, 3)

        lig = self.ligaments
        xo = self._to_tibia_many(rot, pos, self.lig_origin_body, np.asarray(lig.origin_m, float))
        xi = self._to_tibia_many(rot, pos, self.lig_insertion_body, np.asarray(lig.insertion_m, float))
        d = xi - xo
        length = np.linalg.norm(d, axis=-1)
        tension = ligament_force_N(length, np.asarray(lig.slack_length_m), np.asarray(lig.stiffness_N))
        f_on_origin = (tension / length)[..., None] * d  # (B, L, 3)
        for body in (FEMUR, PATELLA):
            on_o = self.lig_origin_body == body
            on_i = self.lig_insertion_body == body
            force[body] += f_on_origin[:, on_o].sum(axis=1) - f_on_origin[:, on_i].sum(axis=1)
            moment[body] += _cross(xo[:, on_o] - ref[body][:, None], f_on_origin[:, on_o]).sum(axis=1)
            moment[body] -= _cross(xi[:, on_i] - ref[body][:, None], f_on_origin[:, on_i]).sum(axis=1)
        out.update(ligament_force_N=tension, ligament_origin_m=xo, ligament_insertion_m=xi, ligament_f_on_origin_N=f_on_origin)

        for name, line in self.muscles.items():
            tension_m = frame_loads["muscle_force_N"].get(name)
            if tension_m is None or not np.any(tension_m):
                continue
            tension_m = tension_m[:, None]
            pa = self._to_tibia(rot, pos, line.body_a, line.point_a_m)
            pb = self._to_tibia(rot, pos, line.body_b, line.point_b_m)
            u = pb - pa
            u = u / np.linalg.norm(u, axis=-1, keepdims=True)
            apply(line.body_a, tension_m * u, pa)
            if line.reaction_on_b:
                apply(line.body_b, -tension_m * u, pb)

        r_tf = rot[FEMUR]
        force[FEMUR] += np.einsum("bij,bj->bi", r_tf, np.broadcast_to(frame_loads["femur_force_N"], (b, 3)))
        moment[FEMUR] += np.einsum("bij,bj->bi", r_tf, np.broadcast_to(frame_loads["femur_moment_Nm"], (b, 3)))

        weight = frame_loads["body_weight_N"]
        residual = np.concatenate(
            [
                force[FEMUR] / weight,
                np.einsum("bi,bi->b", moment[FEMUR], add_axis)[:, None] / (weight * _MOMENT_LENGTH_M),
                np.einsum("bi,bi->b", moment[FEMUR], rot_axis)[:, None] / (weight * _MOMENT_LENGTH_M),
                force[PATELLA] / weight,
                moment[PATELLA] / (weight * _MOMENT_LENGTH_M),
            ],
            axis=1,
        )
        # the femur's net moment about the flexion axis is not part of the residual: prescribing the
        # flexion leaves it to the muscles of the model that made the loads (``unbalanced_flexion_moment_Nm``)
        out.update(residual=residual, rot=rot, pos=pos,
                   flexion_moment_Nm=np.einsum("bi,bi->b", moment[FEMUR], flex_axis))
        return out

    def residual(self, flexion_rad, x: np.ndarray, frame_loads: dict) -> np.ndarray:
        return self.forces(flexion_rad, x, frame_loads)["residual"]


# ---------------------------------------------------------------------------------- solver
@dataclass(frozen=True)
class SolverOptions:
    tolerance: float = 1e-3  # scaled residual (force / BW, moment / (BW × 0.05 m))
    max_iterations: int = 60
    max_flexion_step_deg: float = 5.0


def _frame_loads(loads: KneeLoads, k, weight_n: float, blend: float = 1.0, k_from: int | None = None) -> dict:
    """Frame(s) k (int or index array) as a dict of arrays with a leading frame axis; ``blend``
    mixes frame k_from (0) into frame k (1) to bridge a large flexion step."""
    k = np.atleast_1d(k)

    def mix(array):
        if k_from is None or blend == 1.0:
            return array[k]
        return (1 - blend) * array[[k_from]] + blend * array[k]

    forces = mix(loads.muscle_force_N)
    return {
        "muscle_force_N": {name: forces[:, i] for i, name in enumerate(loads.muscle_names)},
        "femur_force_N": mix(loads.femur_force_N),
        "femur_moment_Nm": mix(loads.femur_moment_Nm),
        "body_weight_N": weight_n,
    }


def _repeat(frame_loads: dict, times: int) -> dict:
    """Each frame's loads repeated ``times`` (for a batch of trial states per frame)."""
    return {
        "muscle_force_N": {n: np.repeat(v, times) for n, v in frame_loads["muscle_force_N"].items()},
        "femur_force_N": np.repeat(frame_loads["femur_force_N"], times, axis=0),
        "femur_moment_Nm": np.repeat(frame_loads["femur_moment_Nm"], times, axis=0),
        "body_weight_N": frame_loads["body_weight_N"],
    }


def solve_batch(model: KneeModel, flexion_rad: np.ndarray, frame_loads: dict, x0: np.ndarray, options: SolverOptions):
    """Damped Newton for F independent frames at once from x0 (F, 11).

    Returns (x (F, 11), converged (F,), iterations (F,), max |scaled residual| (F,)). Each frame has
    its own damping; the Jacobians of all frames are one batch of F × 12 states.
    """
    flexion_rad = np.atleast_1d(np.asarray(flexion_rad, float))
    z = np.atleast_2d(np.asarray(x0, float)) / _UNKNOWN_SCALE
    n_frames, n = z.shape
    r = model.residual(flexion_rad, z * _UNKNOWN_SCALE, frame_loads)
    cost = np.einsum("fi,fi->f", r, r)
    lam = np.full(n_frames, 1e-3)
    iterations = np.zeros(n_frames, int)
    active = np.max(np.abs(r), axis=1) >= options.tolerance
    stalled = np.zeros(n_frames, bool)
    eye = np.eye(n)
    n_trials = _LINE_SEARCH.size
    for _ in range(options.max_iterations):
        idx = np.flatnonzero(active & ~stalled)
        if idx.size == 0:
            break
        iterations[idx] += 1
        m = idx.size
        loads_j = _repeat(_take(frame_loads, idx), n)
        states = (z[idx, None, :] + _FD_STEP * eye[None]).reshape(m * n, n)
        r_j = model.residual(np.repeat(flexion_rad[idx], n), states * _UNKNOWN_SCALE, loads_j).reshape(m, n, n)
        jac = np.swapaxes(r_j - r[idx, None, :], 1, 2) / _FD_STEP  # (m, residual, unknown)
        jtj = np.einsum("mki,mkj->mij", jac, jac)
        jtr = np.einsum("mki,mk->mi", jac, r[idx])
        loads_t = _repeat(_take(frame_loads, idx), n_trials)
        pending = np.ones(m, bool)
        for _attempt in range(8):
            sel = np.flatnonzero(pending)
            if sel.size == 0:
                break
            damp = lam[idx[sel], None, None] * (np.einsum("mii->mi", jtj[sel])[:, :, None] * eye + 1e-9 * eye)
            step = -np.linalg.solve(jtj[sel] + damp, jtr[sel][..., None])[..., 0]
            trials = z[idx[sel], None, :] + _LINE_SEARCH[None, :, None] * step[:, None, :]
            loads_s = _take(loads_t, (sel[:, None] * n_trials + np.arange(n_trials)).ravel())
            rs = model.residual(np.repeat(flexion_rad[idx[sel]], n_trials), trials.reshape(-1, n) * _UNKNOWN_SCALE,
                                loads_s).reshape(sel.size, n_trials, n)
            costs = np.einsum("mti,mti->mt", rs, rs)
            best = np.argmin(costs, axis=1)
            better = costs[np.arange(sel.size), best] < cost[idx[sel]]
            for j in np.flatnonzero(better):
                f = idx[sel[j]]
                z[f], r[f], cost[f] = trials[j, best[j]], rs[j, best[j]], costs[j, best[j]]
                lam[f] = max(lam[f] / (3.0 if best[j] == 0 else 1.0), 1e-9)
            worse = idx[sel[~better]]
            lam[worse] *= 10.0
            pending[sel[better]] = False
        stalled[idx[pending]] = True  # no decrease even with heavy damping: stop this frame
        active = np.max(np.abs(r), axis=1) >= options.tolerance
    worst = np.max(np.abs(r), axis=1)
    return z * _UNKNOWN_SCALE, worst < options.tolerance, iterations, worst


def _take(frame_loads: dict, index) -> dict:
    return {
        "muscle_force_N": {k: v[index] for k, v in frame_loads["muscle_force_N"].items()},
        "femur_force_N": frame_loads["femur_force_N"][index],
        "femur_moment_Nm": frame_loads["femur_moment_Nm"][index],
        "body_weight_N": frame_loads["body_weight_N"],
    }


def solve_one(model: KneeModel, flexion_rad: float, frame_loads: dict, x0: np.ndarray, options: SolverOptions):
    """One frame: (x (11,), converged, iterations, max |scaled residual|)."""
    x, ok, iterations, worst = solve_batch(model, np.array([flexion_rad]), frame_loads, np.asarray(x0)[None], options)
    return x[0], bool(ok[0]), int(iterations[0]), float(worst[0])


@dataclass(frozen=True)
class KneeFrames:
    """Per-frame results of the 12-DoF solve (tibia_r frame, SI). Check ``converged`` / ``usable``.

    knee_q (n, 6): knee_r coordinates (flex, add, rot rad; tx, ty, tz m); pf_q (n, 6): pf_r's.
    Contact force vectors are those the femur applies to the tibia (medial: MFC–MTP, lateral:
    LFC–LTP) at their centres of pressure; patellofemoral_force_N is what the patella applies to
    the femur (both facets). ligament_moment_Nm is M_Lig,i of eq. 5.13: the moment of each
    tibiofemoral ligament's pull on the tibia about the AP (x) axis through the tibial component's
    centre (0 for the other ligaments).
    """

    time_s: np.ndarray
    knee_flexion_deg: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    max_residual: np.ndarray
    knee_q: np.ndarray
    pf_q: np.ndarray
    medial_force_N: np.ndarray
    lateral_force_N: np.ndarray
    medial_cop_m: np.ndarray
    lateral_cop_m: np.ndarray
    patellofemoral_force_N: np.ndarray
    ligament_names: tuple[str, ...]
    ligament_force_N: np.ndarray
    ligament_length_m: np.ndarray
    ligament_moment_Nm: np.ndarray
    hip_centre_m: np.ndarray
    femoral_knee_centre_m: np.ndarray
    tibial_knee_centre_m: np.ndarray
    ankle_centre_m: np.ndarray
    unknowns: np.ndarray = field(repr=False)
    #: (n,) net moment on the femur about the flexion axis, N m: what the loads, contacts and
    #: ligaments leave to the muscles (flexion is prescribed, so it is not part of the residual)
    unbalanced_flexion_moment_Nm: np.ndarray | None = None

    @property
    def usable(self) -> np.ndarray:
        return self.converged

    @property
    def all_converged(self) -> bool:
        return bool(np.all(self.converged))

    def secondary(self) -> dict[str, np.ndarray]:
        """Secondary kinematics at the interface: knee_r / pf_r coordinates in deg and mm."""
        out = {}
        for names, q in (
            (("knee_flex_r", "knee_add_r", "knee_rot_r", "knee_tx_r", "knee_ty_r", "knee_tz_r"), self.knee_q),
            (PF_FREE, self.pf_q),
        ):
            for i, name in enumerate(names):
                if name == "knee_flex_r":
                    continue
                base = name[:-2]
                if i < 3:
                    out[f"{base}_deg"] = np.degrees(q[:, i])
                else:
                    out[f"{base}_mm"] = 1e3 * q[:, i]
        return out


def _order(flexion_deg: np.ndarray) -> list[tuple[int, int | None]]:
    """(frame, neighbour it starts from): outward from the least-flexed frame."""
    start = int(np.argmin(np.abs(flexion_deg)))
    order: list[tuple[int, int | None]] = [(start, None)]
    order += [(k, k - 1) for k in range(start + 1, flexion_deg.size)]
    order += [(k, k + 1) for k in range(start - 1, -1, -1)]
    return order


def solve_frames(
    loads: KneeLoads,
    model: KneeModel,
    initial: np.ndarray | None = None,
    options: SolverOptions | None = None,
) -> KneeFrames:
    """Solve every frame of ``loads`` on ``model`` (built for one implant, ligament set, placement).

    ``initial`` (n, 11) warm-starts each frame (e.g. the baseline solution when only the placement
    changed); otherwise frames are continued outward from the least-flexed one, starting from DM's
    default pose.
    """
    options = options or SolverOptions()
    n = loads.n_frames
    weight = loads.body_mass_kg * G_M_S2
    flexion_deg = np.asarray(loads.knee_flexion_deg, float)
    flexion = np.radians(flexion_deg)
    x_all = np.zeros((n, len(UNKNOWNS)))
    ok = np.zeros(n, bool)
    # continuation needs each neighbour solved first (ok[k] False until then)
    iterations = np.zeros(n, int)
    worst = np.full(n, np.inf)
    default = np.concatenate([model.initial_knee_q[model.knee_free_index], model.initial_pf_q])
    if initial is not None:  # all frames at once from the given guess; the rest by continuation
        every = np.arange(n)
        x_all, ok, iterations, worst = solve_batch(model, flexion, _frame_loads(loads, every, weight), initial, options)
        # a guess far from the answer can reach a second, spurious equilibrium (e.g. the patella
        # proximal of the trochlea): frames that moved far from their guess are re-solved by continuation
        moved = np.abs(x_all - np.asarray(initial, float))
        ok &= ~np.any(moved > _FAR_FROM_GUESS, axis=1)
    done = ok.copy()
    for k, neighbour in _order(flexion_deg):
        if ok[k]:
            continue
        done[k] = True
        before = None if neighbour is None else 2 * neighbour - k  # the neighbour's own neighbour
        if before is not None and 0 <= before < n and done[before] and ok[before] and ok[neighbour]:
            # secant predictor along the frames, then a direct solve; bridging below if it fails
            guess = 2 * x_all[neighbour] - x_all[before]
            x, ok_k, it, res = solve_one(model, flexion[k], _frame_loads(loads, k, weight), guess, options)
            # the predictor extrapolates the neighbours' change; where they differ much (seat-off) it
            # can throw the solve onto a second equilibrium far from the neighbour (measured: the patella
            # 20 mm posterior of the groove in seated frames, jw_calibrated), so the answer must stay
            # as near its neighbour as a warm start must stay near its guess
            if ok_k and np.all(np.abs(x - x_all[neighbour]) <= _FAR_FROM_GUESS):
                x_all[k], ok[k], iterations[k], worst[k] = x, True, iterations[k] + it, res
                continue
            iterations[k] += it
        x = default.copy() if neighbour is None else x_all[neighbour].copy()
        from_deg = 0.0 if neighbour is None else flexion_deg[neighbour]
        steps = max(1, int(np.ceil(abs(flexion_deg[k] - from_deg) / options.max_flexion_step_deg)))
        total_iterations = 0
        for s in range(1, steps + 1):
            blend = s / steps
            angle = np.radians(from_deg + blend * (flexion_deg[k] - from_deg))
            frame = _frame_loads(loads, k, weight, blend, neighbour) if s < steps else _frame_loads(loads, k, weight)
            x, ok_k, it, res = solve_one(model, angle, frame, x, options)
            total_iterations += it
        x_all[k], ok[k], iterations[k], worst[k] = x, ok_k, iterations[k] + total_iterations, res
    return _collect(loads, model, flexion, x_all, ok, iterations, worst, weight)


def _collect(loads, model, flexion, x_all, ok, iterations, worst, weight) -> KneeFrames:
    n = x_all.shape[0]
    out = model.forces(flexion, x_all, _frame_loads(loads, np.arange(n), weight))
    rot, pos = out["rot"], out["pos"]
    tibia_is_origin = (model.lig_origin_body == TIBIA)[None, :, None]
    f_origin = out["ligament_f_on_origin_N"]
    at_tibia = np.where(tibia_is_origin, out["ligament_origin_m"], out["ligament_insertion_m"])
    f_tibia = np.where(tibia_is_origin, f_origin, -f_origin)
    m_x = _cross(at_tibia - model.tibial_component_centre_m, f_tibia)[..., 0]
    knee_q = np.empty((n, 6))
    knee_q[:, model.flex_index] = flexion
    knee_q[:, model.knee_free_index] = x_all[:, :5]
    return KneeFrames(
        time_s=np.asarray(loads.time_s),
        knee_flexion_deg=np.asarray(loads.knee_flexion_deg),
        converged=ok,
        iterations=iterations,
        max_residual=worst,
        knee_q=knee_q,
        pf_q=x_all[:, 5:].copy(),
        medial_force_N=-out["medial_force_on_a_N"],
        lateral_force_N=-out["lateral_force_on_a_N"],
        medial_cop_m=out["medial_centroid_m"],
        lateral_cop_m=out["lateral_centroid_m"],
        patellofemoral_force_N=-(out["pf_medial_force_on_a_N"] + out["pf_lateral_force_on_a_N"]),
        ligament_names=tuple(model.ligaments.names),
        ligament_force_N=out["ligament_force_N"],
        ligament_length_m=np.linalg.norm(out["ligament_insertion_m"] - out["ligament_origin_m"], axis=-1),
        ligament_moment_Nm=np.where(model.tibiofemoral, m_x, 0.0),
        hip_centre_m=KneeModel._to_tibia(rot, pos, FEMUR, model.hip_centre_femur_m),
        femoral_knee_centre_m=KneeModel._to_tibia(rot, pos, FEMUR, model.femur_knee_origin_m),
        tibial_knee_centre_m=np.tile(model.tibial_knee_centre_m, (n, 1)),
        ankle_centre_m=np.tile(model.ankle_centre_tibia_m, (n, 1)),
        unknowns=x_all,
        unbalanced_flexion_moment_Nm=out["flexion_moment_Nm"],
    )

