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
) -> CoordinateMotion:
    """Seat-off → standing for ``model`` (gait2392 coordinate names) with its ``feet``."""
    time = np.arange(0.0, rise_s + hold_s, 1.0 / rate_hz)
    blend = 1.0 - minimum_jerk(time / rise_s)  # 1 at seat-off, 0 standing
    thigh = np.deg2rad(SEAT_OFF_THIGH_DEG) * blend
    shank = np.deg2rad(SEAT_OFF_SHANK_DEG) * blend
    tilt = np.deg2rad(SEAT_OFF_PELVIS_TILT_DEG) * blend
    lumbar = np.deg2rad(SEAT_OFF_LUMBAR_DEG) * blend
    coords = {name: np.zeros_like(time) for name in model.coordinates}
    coords["pelvis_tilt"] = tilt
    coords["lumbar_extension"] = lumbar
    for side in ("r", "l"):
        coords[f"hip_flexion_{side}"] = thigh - tilt
        coords[f"knee_angle_{side}"] = shank - thigh
        coords[f"ankle_angle_{side}"] = -shank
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
