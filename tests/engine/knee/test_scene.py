"""The knee's 3D scene: decimation (analytic: a sphere), frame selection, and the scene's geometry
against the 12-DoF solve it shows (ligament lines as long as the engine's strands, spheres at the
solved pose, the shipped meshes on their fitted spheres).

Runs on the bundled DM knee and meshes (no ../shared), except the check of the shipped meshes
against the shared STLs (the ``dm_model`` fixture: fails without ../shared/data)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from engine.knee import contact
from engine.knee.dm_model import load_dm_model
from engine.knee.evaluate import KneeCase, evaluate_case
from engine.knee.implant import default_implant
from engine.knee.ligaments import load_ligaments
from engine.knee.placement import Placement, place_implant
from engine.knee.scene import (
    MESH_BODIES,
    ComponentMesh,
    component_transform,
    decimate,
    knee_scene,
    knee_scene_json,
    load_dm_meshes,
    scene_frame_indices,
)
from engine.knee.synthetic_loads import synthetic_sit_to_stand

PLACED = Placement(femoral={"anterior": 1.5, "internal": 3.0, "abduction": -2.0},
                   tibial={"superior": -1.0, "flexion": 2.0, "lateral": 0.5})


@pytest.fixture(scope="module")
def solved():
    dm = load_dm_model()
    implant = default_implant()
    case = KneeCase(synthetic_sit_to_stand(n_frames=9), implant, load_ligaments("dm", dm=dm), dm)
    evaluation = evaluate_case(case, PLACED)
    # every 12-DoF frame converged; at this placement (tibia 1 mm inferior) the lateral Table 5.1
    # ligaments go slack in 6 of the 9 frames, so I_LB is undefined there (issue 22) and
    # ``converged`` is False: the scene does not read the indices
    assert evaluation.solver_converged
    model = case.model(PLACED)
    return evaluation.frames, model, implant, knee_scene(evaluation.frames, model, implant, load_dm_meshes(), PLACED)


def test_decimating_a_sphere_keeps_its_vertices_within_a_cell_of_the_surface():
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.03)  # 20,480 faces
    v, f = decimate(sphere.vertices, sphere.faces, 600)
    assert 300 < f.shape[0] <= 600
    assert f.min() >= 0 and f.max() == v.shape[0] - 1  # every kept vertex is used
    radius = np.linalg.norm(v, axis=1)
    # a cluster's mean lies inside the sphere and within the cell's diagonal of its vertices; the cell
    # size that gives ~600 faces on a 30 mm sphere is a few mm
    area_per_face = 4 * np.pi * 0.03**2 / f.shape[0]
    h_bound = 3 * np.sqrt(area_per_face)
    assert np.all(radius <= 0.03 + 1e-12) and np.all(radius > 0.03 - h_bound)
    # still a closed surface enclosing most of the volume
    assert trimesh.Trimesh(v, f).area > 0.85 * sphere.area


def test_decimate_leaves_a_small_mesh_alone_and_rejects_a_zero_target():
    box = trimesh.creation.box()
    v, f = decimate(box.vertices, box.faces, 100)
    np.testing.assert_array_equal(f, box.faces)
    with pytest.raises(ValueError, match="target_faces"):
        decimate(box.vertices, box.faces, 0)


def test_frame_selection_keeps_at_most_the_maximum_and_only_converged_frames(solved):
    frames = solved[0]
    assert list(scene_frame_indices(frames, 30)) == list(range(9))
    chosen = scene_frame_indices(frames, 4)
    assert chosen.size <= 4 and chosen[0] == 0 and chosen[-1] == 8 and np.all(np.diff(chosen) > 0)
    import dataclasses
    partly = dataclasses.replace(frames, converged=np.array([True, False] * 4 + [False]))
    assert list(scene_frame_indices(partly, 30)) == [0, 2, 4, 6]


def test_the_frames_shown_spread_over_flexion_not_over_time(solved):
    """A rise that sits at 100° for most of its frames (as a sit-to-stand's first second does): the
    slider's positions step through flexion instead of crowding at 100°."""
    import dataclasses

    n = 51
    flexion = np.concatenate([np.full(30, 100.0) + np.linspace(0, 0.7, 30), np.linspace(100, 0, 21)])
    frames = dataclasses.replace(solved[0], time_s=np.linspace(0, 3, n), knee_flexion_deg=flexion,
                                 converged=np.ones(n, bool))
    chosen = scene_frame_indices(frames, 26)
    assert 10 <= chosen.size <= 26 and chosen[0] == 0 and chosen[-1] == n - 1 and np.all(np.diff(chosen) > 0)
    shown = np.sort(flexion[chosen])
    assert np.sum(shown > 99.0) <= 3  # evenly in time, 15 of 26 would be at 100.0–100.7°
    assert np.max(np.diff(shown)) <= 2 * 100 / 26 + 1e-9


def test_each_ligament_line_is_as_long_as_the_engines_strand_and_carries_its_tension(solved):
    frames, _, _, scene = solved
    for item in scene["frames"]:
        k = item["frame"]
        length_mm = np.linalg.norm(np.subtract(item["ligament_insertion_mm"], item["ligament_origin_mm"]), axis=1)
        np.testing.assert_allclose(length_mm, 1e3 * frames.ligament_length_m[k], atol=0.02)
        np.testing.assert_allclose(item["ligament_tension_N"], frames.ligament_force_N[k], atol=0.006)
        assert item["knee_flexion_deg"] == pytest.approx(frames.knee_flexion_deg[k])
    assert len(scene["ligaments"]["names"]) == frames.ligament_force_N.shape[1]


def test_spheres_sit_at_the_solved_pose_their_overlap_gives_the_solved_contact_force(solved):
    frames, model, _, scene = solved
    radius = {n: s["radius_mm"] * 1e-3 for n, s in scene["spheres"].items()}
    for item in scene["frames"]:
        k = item["frame"]
        c = {n: np.asarray(v) * 1e-3 for n, v in item["sphere_centres_mm"].items()}
        # the tibia is fixed: its spheres do not move
        np.testing.assert_allclose(c["MTP"], model.sphere_centre_m["MTP"], atol=1e-6)
        # the femur's spheres follow the pose given for the femur
        pose = item["poses"]["femur_r"]
        moved = np.asarray(pose["rotation"]) @ model.sphere_centre_m["MFC"] + 1e-3 * np.asarray(pose["translation_mm"])
        np.testing.assert_allclose(c["MFC"], moved, atol=2e-6)
        for side, a, b in (("medial", "MFC", "MTP"), ("lateral", "LFC", "LTP")):
            volume, _, normal = contact.penetration(c[a], radius[a], c[b], radius[b], scene["spheres"][b]["concave"])
            force = np.linalg.norm(contact.contact_force(volume, normal, None))
            solved_force = np.linalg.norm(getattr(frames, f"{side}_force_N")[k])
            assert force == pytest.approx(solved_force, rel=0.02, abs=2.0)
    # the femur rolls back as the knee flexes: the femoral condyles' frames differ between frames
    first, last = scene["frames"][0], scene["frames"][-1]
    assert abs(first["knee_flexion_deg"] - last["knee_flexion_deg"]) > 80
    assert np.linalg.norm(np.subtract(first["sphere_centres_mm"]["P"], last["sphere_centres_mm"]["P"])) > 20


def test_placed_meshes_move_with_their_spheres(solved):
    _, model, implant, scene = solved
    meshes = load_dm_meshes()
    placed = place_implant(implant, PLACED)
    for component, sphere in (("femoral", "MFC"), ("tibial", "LTP"), ("patellar", "P")):
        r, t = component_transform(implant, PLACED, component)
        np.testing.assert_allclose(r @ implant.spheres[sphere].centre_m + t, placed.spheres[sphere].centre_m, atol=1e-12)
        vertices = np.asarray(scene["meshes"][component]["vertices_mm"]) * 1e-3
        np.testing.assert_allclose(vertices, meshes[component].vertices_m @ r.T + t, atol=1e-5)
    r, _ = component_transform(implant, PLACED, "femoral")
    assert not np.allclose(r, np.eye(3))


def test_shipped_meshes_lie_on_their_fitted_spheres_and_match_the_shared_stls(dm_model):
    # each fitted sphere has vertices of its component on its surface (within the fit's RMS + the decimation)
    implant = default_implant()
    meshes = load_dm_meshes()
    for name, sphere in implant.spheres.items():
        component = {"femur_r": "femoral", "tibia_r": "tibial", "patella_r": "patellar"}[sphere.body]
        d = np.abs(np.linalg.norm(meshes[component].vertices_m - sphere.centre_m, axis=1) - sphere.radius_m)
        assert np.count_nonzero(d < 1e-3) >= 20, name
    for component, body in MESH_BODIES.items():
        contact_mesh = dm_model.mesh_for_body(body)
        stl = trimesh.load(contact_mesh.mesh_path, file_type="stl", force="mesh")
        full = contact_mesh.placement.to_body(np.asarray(stl.vertices))
        shipped = meshes[component]
        assert shipped.faces.shape[0] < 0.1 * stl.faces.shape[0]
        np.testing.assert_allclose(shipped.vertices_m.min(axis=0), full.min(axis=0), atol=2.5e-3)
        np.testing.assert_allclose(shipped.vertices_m.max(axis=0), full.max(axis=0), atol=2.5e-3)


def test_scene_json_is_compact_and_complete(solved):
    frames, model, implant, _ = solved
    data = knee_scene_json(frames, model, implant, placement=PLACED)
    scene = json.loads(data)
    assert len(data) < 1_500_000
    assert set(scene["meshes"]) == {"femoral", "tibial", "patellar"}
    assert sum(len(m["faces"]) for m in scene["meshes"].values()) < 5000
    assert set(scene["spheres"]) == {"MFC", "LFC", "MTP", "LTP", "MTG", "LTG", "P"}
    assert "tibia_r" in scene["frame"] and "millimetres" in scene["frame"]


def test_the_scene_is_what_the_spec_says(solved):
    """The engine's scene validates as the API's ``KneeScene`` (extra keys refused) and reads back
    unchanged, so the spec and the UI's generated type describe the stored artifact."""
    from pydantic import ValidationError

    from backend.schemas.knee_scene import KneeScene

    frames, model, implant, _ = solved
    scene = json.loads(knee_scene_json(frames, model, implant, placement=PLACED))
    assert KneeScene.model_validate(scene).model_dump(mode="json") == scene
    with pytest.raises(ValidationError, match="extra"):
        KneeScene.model_validate({**scene, "unexpected": 1})
    broken = json.loads(json.dumps(scene))
    broken["frames"][0]["ligament_origin_mm"][0] = [1.0, 2.0]
    with pytest.raises(ValidationError, match="ligament_origin_mm"):
        KneeScene.model_validate(broken)


def test_a_mesh_on_the_wrong_body_or_a_missing_one_is_refused(solved):
    frames, model, implant, _ = solved
    meshes = load_dm_meshes()
    with pytest.raises(ValueError, match="patellar button"):
        knee_scene(frames, model, implant, {k: v for k, v in meshes.items() if k != "patellar"})
    wrong = dict(meshes, tibial=ComponentMesh("tibial", "femur_r", meshes["tibial"].vertices_m, meshes["tibial"].faces))
    with pytest.raises(ValueError, match="expected tibia_r"):
        knee_scene(frames, model, implant, wrong)
    with pytest.raises(ValueError, match="faces must be"):
        ComponentMesh("tibial", "tibia_r", np.zeros((3, 3)), [[0, 1, 5]])
