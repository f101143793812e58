"""Synthetic motions for the scaled §3.3.1 model: a sit-to-stand from seat-off to standing.

The motion is symmetric and sagittal. Segment angles from the vertical (positive = rotated
forwards about +Z) move from a seat-off posture (thigh 80° forward, feet tucked back with the
shank 30° behind the knee, trunk leaning 50° forwards: pelvis tilt −20° anterior plus 30°
lumbar flexion; hip flexion 100°, knee flexion 110°, ankle dorsiflexion 30°) to upright standing
along a minimum-jerk profile, then the subject stands still. The pelvis translation keeps
both ankle centres fixed on the floor, so the feet never slide: the motion is a consistent
closed-chain movement for testing ground-reaction estimation and hip forces. At seat-off the
whole-body centre of mass lies ~2 cm in front of the ankles (inside the feet), so the motion can
start from rest.

Balance (``keep_com_over_feet=True``, default): a person rising from a chair keeps the whole-
body centre of mass over the feet. With every joint on the same minimum-jerk profile it is not:
the trunk straightens while the hips are still low, the centre of mass swings from 2.0 cm in
front of the ankles to 2.6 cm behind them and back, and stopping that swing needs a centre of
pressure up to 7 cm behind the heel (physically impossible; the double-support QP then fails
on 32 of 170 frames). So the trunk lean (pelvis tilt and lumbar flexion, in their
seat-off ratio) is instead solved frame by frame so that the centre of mass moves along the
minimum-jerk path from its seat-off to its standing position over the foot; thigh and shank
keep their profiles. This is a quasi-static balance condition: the centre of pressure then
differs from the centre-of-mass projection only by the (small) dynamic terms.
"""

from __future__ import annotations

import numpy as np

from .dynamics import forward_kinematics
from .model import Model
from .readers import CoordinateMotion
from .scaled import FootGeometry

SEAT_OFF_THIGH_DEG = 80.0
SEAT_OFF_SHANK_DEG = -30.0
SEAT_OFF_PELVIS_TILT_DEG = -20.0
SEAT_OFF_LUMBAR_DEG = -30.0


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def sit_to_stand(
    model: Model,
    feet: dict[str, FootGeometry],
    *,
    rise_s: float = 1.2,
    hold_s: float = 0.5,
    rate_hz: float = 100.0,
    floor_y_m: float = 0.0,
    keep_com_over_feet: bool = True,
) -> CoordinateMotion:
    """Seat-off → standing for ``model`` (gait2392 coordinate names) with its ``feet``."""
    time = np.arange(0.0, rise_s + hold_s, 1.0 / rate_hz)
    blend = 1.0 - minimum_jerk(time / rise_s)  # 1 at seat-off, 0 standing
    coords = _posture(model, blend, blend)
    if keep_com_over_feet:
        com = lambda lean: _com_ahead_of_ankle_m(model, _posture(model, blend, lean))
        ends = com(np.array([1.0] + [0.0] * (len(time) - 1)))
        target = ends[-1] + (ends[0] - ends[-1]) * blend
        coords = _posture(model, blend, _solve_lean(com, target))
    zeros = {name: np.zeros_like(time) for name in model.coordinates}
    kin = forward_kinematics(model, coords, zeros, zeros)
    ankle = kin.joints[model.joint_of_child(model.body("calcn_r")).name].point_m
    foot = feet["r"]
    state = kin.bodies[foot.body]
    lowest = np.minimum(
        state.point_m(np.asarray(foot.heel_m))[:, 1], state.point_m(np.asarray(foot.toe_m))[:, 1]
    )
    target = ankle[-1] - np.array([0.0, lowest[-1] - floor_y_m, 0.0])
    offset = target - ankle  # pelvis translation that pins the ankle
    coords["pelvis_tx"], coords["pelvis_ty"], coords["pelvis_tz"] = (
        offset[:, 0],
        offset[:, 1],
        0.0 * offset[:, 2],
    )
    return CoordinateMotion(time, coords, source="synthetic sit-to-stand")


def _posture(model: Model, blend: np.ndarray, lean: np.ndarray) -> dict[str, np.ndarray]:
    """Coordinates (rad) with the legs at ``blend`` and the trunk at ``lean`` of their seat-off
    angles (1 = seat-off, 0 = upright); pelvis translations zero."""
    thigh = np.deg2rad(SEAT_OFF_THIGH_DEG) * blend
    shank = np.deg2rad(SEAT_OFF_SHANK_DEG) * blend
    tilt = np.deg2rad(SEAT_OFF_PELVIS_TILT_DEG) * lean
    coords = {name: np.zeros_like(blend) for name in model.coordinates}
    coords["pelvis_tilt"] = tilt
    coords["lumbar_extension"] = np.deg2rad(SEAT_OFF_LUMBAR_DEG) * lean
    for side in ("r", "l"):
        coords[f"hip_flexion_{side}"] = thigh - tilt
        coords[f"knee_angle_{side}"] = shank - thigh
        coords[f"ankle_angle_{side}"] = -shank
    return coords


def _com_ahead_of_ankle_m(model: Model, coords: dict[str, np.ndarray]) -> np.ndarray:
    """Horizontal (ground X) distance of the whole-body centre of mass in front of the right ankle."""
    zeros = {name: np.zeros_like(v) for name, v in coords.items()}
    kin = forward_kinematics(model, coords, zeros, zeros)
    weighted = sum(
        body.mass_kg * kin.bodies[name].point_m(np.asarray(body.com_in_body_m))[:, 0]
        for name, body in model.bodies.items()
    )
    ankle = kin.joints[model.joint_of_child(model.body("calcn_r")).name].point_m[:, 0]
    return weighted / model.mass_kg - ankle


def _solve_lean(com, target_m: np.ndarray, iterations: int = 40) -> np.ndarray:
    """Per-frame trunk lean (fraction of the seat-off lean) whose centre of mass meets
    ``target_m``: bisection, valid because leaning forward moves the centre of mass forward."""
    low, high = np.full_like(target_m, -0.5), np.full_like(target_m, 2.0)
    for _ in range(iterations):
        mid = 0.5 * (low + high)
        ahead = com(mid) > target_m
        high, low = np.where(ahead, mid, high), np.where(ahead, low, mid)
    return 0.5 * (low + high)
