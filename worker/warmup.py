"""Each pool process compiles the hip optimiser's kernel (``engine.hip.worst_frame``, numba) and
then the hip inverse pipeline's kernels (forward kinematics, muscle paths, static optimisation,
spline coefficients) in a background thread as it starts, so the first cup optimisation or hip
forces job a surgeon runs does not wait for them (the cup kernel 1.7 s from numba's on-disk cache,
14 s on a fresh checkout; docs/validation.md, "Hip optimisation" and "Hip inverse dynamics"). A
job that arrives meanwhile waits for the same compilation, never for a second one."""

from __future__ import annotations

import threading

import numpy as np
from celery.signals import worker_process_init


def warm_hip_kernel() -> None:
    """Compile (or load from cache) the worst-frame kernel on a 2 × 2 grid and two frames, and the
    tilt sweep's minimum over motions."""
    from worker.engine.hip.worst_frame import lowest_of_sets, worst_frames

    axes = np.zeros((2, 2, 3))
    axes[..., 2] = 1.0
    min_dot, frame = worst_frames(axes, np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]))
    lowest_of_sets(np.stack([min_dot, min_dot]), np.stack([frame, frame]), 1e-12)


def warm_inverse_kernels() -> None:
    """Compile (or load from cache) the inverse pipeline's kernels: one straight muscle path and
    a one-muscle static optimisation on two frames of the §3.3.1 model."""
    from worker.engine.inverse.model import SimmSpline
    from worker.engine.inverse.muscle_paths import MusclePath, PathPoint, path_geometry
    from worker.engine.inverse.scaled import scaled_model
    from worker.engine.inverse.static_optimisation import solve_static_optimisation

    SimmSpline((0.0, 1.0, 2.0, 3.0), (0.0, 1.0, 4.0, 9.0))
    model, _ = scaled_model(1.75, 75.0)
    pelvis, femur = model.body("pelvis"), model.body("femur_r")
    points = (PathPoint(pelvis, (0.0, 0.0, 0.0)), PathPoint(femur, (0.0, -0.1, 0.0)))
    paths = {"warm": MusclePath("warm", 100.0, 0.1, 0.1, 0.0, points, wrapped=False)}
    q = {c: np.zeros(2) for c in model.coordinates}
    path_geometry(model, paths, {"warm": ("warm",)}, q, ("hip_flexion_r",), pelvis=pelvis, femur=femur)
    solve_static_optimisation(np.ones((2, 1, 1)), np.ones(1), np.ones((2, 1)))


def _warm_all() -> None:
    warm_hip_kernel()
    warm_inverse_kernels()


@worker_process_init.connect
def _warm_in_background(**_kwargs) -> None:  # noqa: ANN003
    threading.Thread(target=_warm_all, name="warm-kernels", daemon=True).start()
