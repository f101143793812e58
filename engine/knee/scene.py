"""The 3D scene of a solved knee: component meshes, contact spheres and ligament lines per frame.

*Predictive Dynamic Simulation of Human Movement Following Hip and Knee Replacement*, PhD thesis,
§5.4.1: the seven contact spheres of Fig. 5.3 (MFC, LFC on the femoral component's condyles,
MTG, LTG on its trochlea, MTP, LTP on the tibial insert, P on the patellar button), the
ligaments as straight strands between attachments that move with their bodies (eqs. 5.1–5.2),
and the 12-DoF pose of femur and patella on the fixed tibia that ``equilibrium.solve_frames``
finds at each frame. Placement moves the femoral and tibial components on their bones as Fig.
5.14 does (``placement.place_implant``); the patellar button is not moved.

Everything is in the tibia_r frame (DM.osim: x anterior, y superior, z lateral, right knee),
millimetres. The meshes are given once, each in its body frame (with the placement applied);
each frame gives the rigid pose of the femur and patella (``x_tibia = R x_body + t``; the tibia's
pose is the identity), the sphere centres, each ligament strand's origin and insertion and its
tension (N), and the knee flexion (deg). ``knee_scene(...)`` returns that as a JSON-ready dict.

The component meshes of DM are shipped decimated (``data/dm_meshes.json``, made by
``tools/knee/decimate_dm_meshes.py`` from the Knee Grand Challenge STLs with ``decimate``: vertex
clustering on a uniform grid, each cluster's vertices replaced by their mean).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .constants import SCENE_FILE  # noqa: F401  (re-exported: the runners store the scene under it)
from .equilibrium import BODY_INDEX, FEMUR, PATELLA, KneeFrames, KneeModel
from .placement import (
    ROTATION_DOFS,
    TRANSLATION_DOFS,
    Placement,
    femoral_component_centre_m,
    rotation_matrix,
    tibial_component_centre_m,
)

DM_MESHES_JSON = Path(__file__).resolve().parent / "data" / "dm_meshes.json"
#: frames in a scene at most (the UI's slider); every k-th converged frame is kept
MAX_SCENE_FRAMES = 30
COMPONENT_LABELS = {"femoral": "femoral component", "tibial": "tibial insert", "patellar": "patellar button"}
MESH_BODIES = {"femoral": "femur_r", "tibial": "tibia_r", "patellar": "patella_r"}
#: faces kept per component in a scene (about 3,200 in all: enough to recognise each component's shape)
SCENE_TARGET_FACES = {"femoral": 1800, "tibial": 900, "patellar": 500}
_MM = 1e3


@dataclass(frozen=True)
class ComponentMesh:
    """A component's triangle mesh in its body frame (m), at the reference placement."""

    component: str  # femoral | tibial | patellar
    body: str
    vertices_m: np.ndarray  # (V, 3)
    faces: np.ndarray  # (F, 3) int

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices_m, float)
        f = np.asarray(self.faces, np.int64)
        if v.ndim != 2 or v.shape[1] != 3 or not np.all(np.isfinite(v)):
            raise ValueError(f"{self.component} mesh: vertices must be finite (V, 3)")
        if f.ndim != 2 or f.shape[1] != 3 or (f.size and (f.min() < 0 or f.max() >= v.shape[0])):
            raise ValueError(f"{self.component} mesh: faces must be (F, 3) indices into the vertices")
        object.__setattr__(self, "vertices_m", v)
        object.__setattr__(self, "faces", f)


def decimate(vertices_m: np.ndarray, faces: np.ndarray, target_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertex-clustering decimation to at most ``target_faces`` faces.

    Vertices are binned in a uniform grid of cell size h; each occupied cell becomes one vertex
    (the mean of its vertices, so within h·√3 of each of them); faces whose corners fall in fewer
    than three distinct cells are dropped, duplicates removed. h is bisected (on a log scale) for
    the largest face count not above the target. Returns (vertices (V', 3), faces (F', 3)).
    """
    v = np.asarray(vertices_m, float)
    f = np.asarray(faces, np.int64)
    if target_faces < 1:
        raise ValueError("target_faces must be at least 1")
    if f.shape[0] <= target_faces:
        return v.copy(), f.copy()
    low = float(np.min(v, axis=0).min())
    extent = float(np.max(np.ptp(v, axis=0)))

    def cluster(h: float):
        keys = np.floor((v - low) / h).astype(np.int64)
        _, cell, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
        cell = cell.ravel()
        centres = np.zeros((counts.size, 3))
        np.add.at(centres, cell, v)
        centres /= counts[:, None]
        g = cell[f]
        keep = (g[:, 0] != g[:, 1]) & (g[:, 1] != g[:, 2]) & (g[:, 0] != g[:, 2])
        g = g[keep]
        _, first = np.unique(np.sort(g, axis=1), axis=0, return_index=True)
        g = g[np.sort(first)]
        used, remap = np.unique(g, return_inverse=True)
        return centres[used], remap.reshape(-1, 3)

    fine, coarse = extent * 1e-4, extent  # face counts: many at `fine`, ~none at `coarse`
    best = cluster(coarse)
    for _ in range(40):
        h = math.sqrt(fine * coarse)
        candidate = cluster(h)
        if candidate[1].shape[0] > target_faces:
            fine = h
        else:
            coarse, best = h, candidate
        if coarse / fine < 1.01:
            break
    return best


def load_dm_meshes(path: str | Path | None = None) -> dict[str, ComponentMesh]:
    """DM's three component meshes (decimated, body frames, m) from ``data/dm_meshes.json``."""
    data = json.loads(Path(path or DM_MESHES_JSON).read_text())
    return {
        component: ComponentMesh(component, item["body"], np.asarray(item["vertices_mm"], float) / _MM, item["faces"])
        for component, item in data["meshes"].items()
    }


def meshes_from_stl(stl_bytes: dict[str, bytes], metres_per_unit: float,
                    poses: dict | None = None) -> dict[str, ComponentMesh]:
    """An uploaded implant's three STL files (binary or ASCII, ``metres_per_unit``: 1e-3 for mm) as
    decimated ``ComponentMesh``es in their body frames, placed like the fit places them
    (``implant.dm_mesh_poses`` unless ``poses``)."""
    import io

    import trimesh

    from .implant import dm_mesh_poses

    poses = dm_mesh_poses() if poses is None else poses
    meshes = {}
    for component, body in MESH_BODIES.items():
        mesh = trimesh.load(io.BytesIO(stl_bytes[component]), file_type="stl", force="mesh")
        pose = poses[component]
        vertices_m = metres_per_unit * np.asarray(mesh.vertices, float) @ np.asarray(pose.rotation, float).T \
            + np.asarray(pose.translation_m, float)
        v, f = decimate(vertices_m, np.asarray(mesh.faces), SCENE_TARGET_FACES[component])
        meshes[component] = ComponentMesh(component, body, v, f)
    return meshes


def component_transform(implant, placement: Placement | None, component: str) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) moving a point of ``component`` from its reference position on its bone to the
    placed one (bone frame, m): x' = R x + t, the rigid move ``place_implant`` gives its spheres."""
    placement = placement or Placement()
    if component == "patellar" or placement.is_reference:
        return np.eye(3), np.zeros(3)
    centre = (femoral_component_centre_m if component == "femoral" else tibial_component_centre_m)(implant)
    values = getattr(placement, component)
    rotation = rotation_matrix(*(values[d] for d in ROTATION_DOFS))
    translation = 1e-3 * np.array([values[d] for d in TRANSLATION_DOFS])
    return rotation, centre + translation - rotation @ centre


def scene_frame_indices(frames: KneeFrames, max_frames: int = MAX_SCENE_FRAMES) -> np.ndarray:
    """At most ``max_frames`` converged frames spread evenly over the knee flexion they span (the 3D
    view's slider is in degrees: frames chosen evenly in time crowd at the seated start, where a
    sit-to-stand spends its first second near 100°), in time order, with the first and the last
    converged frame always. Each target flexion takes the nearest frame not taken yet."""
    usable = np.flatnonzero(frames.converged)
    if usable.size <= max_frames:
        return usable
    flexion = np.asarray(frames.knee_flexion_deg, float)[usable]
    chosen = {0, usable.size - 1}
    for target in np.linspace(flexion.min(), flexion.max(), max_frames):
        if len(chosen) >= max_frames:
            break
        order = np.argsort(np.abs(flexion - target), kind="stable")
        free = next((int(k) for k in order if int(k) not in chosen), None)
        if free is not None and abs(flexion[free] - target) <= (flexion.max() - flexion.min()) / max_frames:
            chosen.add(free)
    return usable[np.array(sorted(chosen))]


def _round(values, digits: int = 3) -> list:
    return np.round(np.asarray(values, float), digits).tolist()


def knee_scene(
    frames: KneeFrames,
    model: KneeModel,
    implant,
    meshes: dict[str, ComponentMesh],
    placement: Placement | None = None,
    max_frames: int = MAX_SCENE_FRAMES,
) -> dict:
    """The scene of ``frames`` solved on ``model`` (built for ``implant`` at ``placement``).

    ``implant`` is the reference (unplaced) implant the model was built from: the meshes are moved
    by the same rigid transform as its spheres. JSON-ready dict (mm, N, deg; tibia_r frame).
    """
    for component, body in MESH_BODIES.items():
        if component not in meshes:
            raise ValueError(f"the scene needs a {COMPONENT_LABELS[component]} mesh")
        if meshes[component].body != body:
            raise ValueError(f"{component} mesh is on {meshes[component].body}, expected {body}")
    chosen = scene_frame_indices(frames, max_frames)
    x = frames.unknowns[chosen]
    flexion = frames.knee_q[chosen, model.flex_index]
    rot, pos, _ = model.poses(flexion, x)
    lig = model.ligaments
    origin = KneeModel._to_tibia_many(rot, pos, model.lig_origin_body, np.asarray(lig.origin_m, float))
    insertion = KneeModel._to_tibia_many(rot, pos, model.lig_insertion_body, np.asarray(lig.insertion_m, float))

    mesh_json = {}
    for component, mesh in meshes.items():
        r, t = component_transform(implant, placement, component)
        mesh_json[component] = {
            "label": COMPONENT_LABELS[component],
            "body": mesh.body,
            "vertices_mm": _round(_MM * (mesh.vertices_m @ r.T + t), 2),
            "faces": mesh.faces.tolist(),
        }
    scene_frames = []
    for j, k in enumerate(chosen):
        poses = {
            name: {"rotation": _round(rot[index][j], 6), "translation_mm": _round(_MM * pos[index][j], 3)}
            for name, index in (("femur_r", FEMUR), ("patella_r", PATELLA))
        }
        spheres = {
            name: _round(_MM * KneeModel._to_tibia(rot, pos, model.sphere_body[name], centre)[j], 3)
            for name, centre in model.sphere_centre_m.items()
        }
        scene_frames.append(
            {
                "frame": int(k),
                "time_s": float(frames.time_s[k]),
                "knee_flexion_deg": float(frames.knee_flexion_deg[k]),
                "poses": poses,
                "sphere_centres_mm": spheres,
                "ligament_origin_mm": _round(_MM * origin[j], 2),
                "ligament_insertion_mm": _round(_MM * insertion[j], 2),
                "ligament_tension_N": _round(frames.ligament_force_N[k], 2),
            }
        )
    return {
        "frame": "tibia_r (x anterior, y superior, z lateral; right knee), millimetres",
        "placement": (placement or Placement()).to_dict(),
        "n_solved_frames": int(frames.time_s.size),
        "n_converged_frames": int(np.count_nonzero(frames.converged)),
        "meshes": mesh_json,
        "spheres": {
            name: {"body": next(b for b, i in BODY_INDEX.items() if i == model.sphere_body[name]),
                   "radius_mm": round(_MM * radius, 3), "concave": model.sphere_concave[name]}
            for name, radius in model.sphere_radius_m.items()
        },
        "ligaments": {"names": list(lig.names), "bundles": list(lig.bundle)},
        "frames": scene_frames,
    }


def knee_scene_json(frames: KneeFrames, model: KneeModel, implant, meshes=None, placement=None) -> bytes:
    """``knee_scene`` as compact UTF-8 JSON (DM's decimated meshes unless ``meshes`` is given)."""
    scene = knee_scene(frames, model, implant, load_dm_meshes() if meshes is None else meshes, placement)
    return json.dumps(scene, separators=(",", ":"), allow_nan=False).encode()
