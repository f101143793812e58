"""What holds the femur on the tibia: the 12-DoF knee's femur+patella load broken down by source.

*Predictive Dynamic Simulation of Human Movement Following Hip and Knee Replacement*, PhD thesis,
§5.4.1: the femur and the patella are in equilibrium (eqs. 5.1–5.5) under the contacts, the
ligaments, the muscles and the distal-femur reaction. Taken together, femur+patella is held by what
the tibia and the rest of the body apply to it; the forces between femur and patella (the
patellofemoral contacts, the vasti, the patellofemoral ligaments) are internal and cancel. So, per
frame, in the tibia frame (x anterior, y superior, z lateral):

- ``contact_medial`` / ``contact_lateral``: the tibial insert on the femoral condyles;
- ``ligament:<group>``: each DM strand group (``PCLal``, ``PT``, ...) or Table 5.1 bundle that joins
  the tibia to the femur or the patella (the patellar tendon among them);
- ``muscle:<name>``: the rectus femoris (pelvis -> patella) and the gastrocnemii (femur -> calcaneus);
- ``reaction``: the distal-femur reaction of ``KneeLoads`` (the thigh's load minus the rectus's
  pull: ``reaction`` + ``muscle:recfem_r`` is the thigh's load on the shank).

Each has its force (3,) N and its moment about the knee's flexion axis through ``knee_r``'s femur
origin, N m (the axis and point of ``KneeFrames.unbalanced_flexion_moment_Nm``). The forces sum to
the equilibrium residual (~0) and the moments to the unbalanced flexion moment.
"""

from __future__ import annotations

import numpy as np

from .equilibrium import FEMUR, TIBIA, KneeFrames, KneeModel, _cross, _frame_loads
from .loads import KneeLoads


def strand_group(name: str) -> str:
    """A DM strand's group (``PCLal3`` -> ``PCLal``, ``ITB_r`` -> ``ITB``); a bundle name is its own."""
    return name.rstrip("0123456789").removesuffix("_r")


def femur_load_breakdown(model: KneeModel, frames: KneeFrames, loads: KneeLoads, k: int
                         ) -> dict[str, tuple[np.ndarray, float]]:
    """Frame ``k``'s loads on femur+patella by source (module docstring): name -> (force in the tibia
    frame (3,) N, moment about the flexion axis N m)."""
    x = frames.unknowns[k][None]
    flexion = np.radians(frames.knee_flexion_deg[k])
    frame = _frame_loads(loads, k, loads.body_mass_kg * 9.80665)
    out = model.forces(flexion, x, frame)
    rot, pos, (_, _, flex_axis) = model.poses(flexion, x)
    centre = model._to_tibia(rot, pos, FEMUR, model.femur_knee_origin_m)[0]
    axis = flex_axis[0]
    parts: dict[str, tuple[np.ndarray, float]] = {}

    def add(name: str, force: np.ndarray, at: np.ndarray) -> None:
        f, m = parts.get(name, (np.zeros(3), 0.0))
        parts[name] = (f + force, m + float(_cross(at - centre, force) @ axis))

    for side in ("medial", "lateral"):
        add(f"contact_{side}", out[f"{side}_force_on_a_N"][0], out[f"{side}_centroid_m"][0])
    origin, insertion = out["ligament_origin_m"][0], out["ligament_insertion_m"][0]
    on_origin = out["ligament_f_on_origin_N"][0]
    for j, name in enumerate(model.ligaments.names):
        origin_held = model.lig_origin_body[j] != TIBIA
        insertion_held = model.lig_insertion_body[j] != TIBIA
        if origin_held and not insertion_held:
            add(f"ligament:{strand_group(name)}", on_origin[j], origin[j])
        elif insertion_held and not origin_held:
            add(f"ligament:{strand_group(name)}", -on_origin[j], insertion[j])
    for name, line in model.muscles.items():
        if line.reaction_on_b:  # femur -> patella (the vasti): internal
            continue
        tension = frame["muscle_force_N"][name][0]
        a = model._to_tibia(rot, pos, line.body_a, line.point_a_m)[0]
        b = model._to_tibia(rot, pos, line.body_b, line.point_b_m)[0]
        add(f"muscle:{name}", tension * (b - a) / np.linalg.norm(b - a), a)
    r_tf = rot[FEMUR][0]
    parts["reaction"] = (r_tf @ frame["femur_force_N"][0], float(r_tf @ frame["femur_moment_Nm"][0] @ axis))
    return parts
