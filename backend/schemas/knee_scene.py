"""The knee's 3D scene, a knee job's ``knee-scene.json`` artifact (``engine.knee.scene.knee_scene``
writes it; the plan page's 3D view reads it): component meshes, contact spheres (thesis Fig. 5.3)
and, per frame, the femur and patella poses, sphere centres and ligament strands (eqs. 5.1–5.2).
Everything in the tibia_r frame (x anterior, y superior, z lateral; a right knee), millimetres.
The worker validates a scene against this model before it stores it."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

# arrays of three, not tuples: the UI's client (openapi-fetch) reads a tuple in a response as an array
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Triangle = Annotated[list[int], Field(min_length=3, max_length=3)]
Body = Literal["femur_r", "tibia_r", "patella_r"]


class SceneModel(BaseModel):
    """A block of the scene: exactly the keys the engine writes."""

    model_config = ConfigDict(extra="forbid")


class SceneMesh(SceneModel):
    label: str = Field(description="The component in words, e.g. 'tibial insert'")
    body: Body = Field(description="The bone the component is fixed to")
    vertices_mm: list[Vec3] = Field(description="In the body's frame with the placement applied, mm")
    faces: list[Triangle] = Field(description="Vertex indices of each triangle")


class SceneSphere(SceneModel):
    body: Body
    radius_mm: float
    concave: bool = Field(description="True for a concave surface (the tibial plateaus)")


class SceneLigaments(SceneModel):
    names: list[str] = Field(description="One per strand, in the order of each frame's strand lists")
    bundles: list[str] = Field(description="Each strand's bundle (thesis Table 5.1), e.g. 'aMCL'")


class ScenePose(SceneModel):
    """A rigid pose on the fixed tibia: x_tibia = rotation · x_body + translation_mm."""

    rotation: list[Vec3] = Field(min_length=3, max_length=3, description="Rotation matrix, rows")
    translation_mm: Vec3


class ScenePoses(SceneModel):
    """The moving bones' poses (the tibia is fixed: the scene's frame)."""

    femur_r: ScenePose
    patella_r: ScenePose


class SceneFrame(SceneModel):
    frame: int = Field(description="Index of the frame in the job result's ``frames``")
    time_s: float = Field(description="Time in the sit-to-stand, s")
    knee_flexion_deg: float
    poses: ScenePoses
    sphere_centres_mm: dict[str, Vec3] = Field(description="Each contact sphere's centre, tibia frame, mm")
    ligament_origin_mm: list[Vec3] = Field(description="Each strand's origin, tibia frame, mm")
    ligament_insertion_mm: list[Vec3] = Field(description="Each strand's insertion, tibia frame, mm")
    ligament_tension_N: list[float] = Field(description="Each strand's tension, N (0 when slack)")


class ScenePlacement(SceneModel):
    """The placement the scene shows: per component, translations (anterior, superior, lateral) in mm
    and rotations (abduction, internal, flexion) in degrees, keyed by the engine's names."""

    femoral: dict[str, float]
    tibial: dict[str, float]


class SceneMeshes(SceneModel):
    femoral: SceneMesh
    tibial: SceneMesh
    patellar: SceneMesh


class KneeScene(SceneModel):
    """A knee job's 3D scene (``GET /jobs/{job_id}/artifacts/knee-scene.json``): the meshes once, then
    at most 30 converged frames spread over the knee flexion they span, in time order."""

    frame: str = Field(description="The coordinate frame and unit, in words")
    placement: ScenePlacement
    n_solved_frames: int = Field(description="Frames the 12-DoF knee was solved at")
    n_converged_frames: int = Field(description="Of those, the frames whose solve converged")
    meshes: SceneMeshes
    spheres: dict[str, SceneSphere] = Field(description="The seven contact spheres by name (MFC, LFC, MTG, LTG, "
                                                        "MTP, LTP, P)")
    ligaments: SceneLigaments
    frames: list[SceneFrame]
