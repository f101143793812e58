"""Each pool process compiles the hip optimiser's kernel (``engine.hip.worst_frame``, numba) in a
background thread as it starts, so the first cup optimisation a surgeon runs does not wait for it
(1.7 s from numba's on-disk cache, 14 s on a fresh checkout; docs/validation.md, "Hip optimisation").
A job that arrives meanwhile waits for the same compilation, never for a second one."""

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


@worker_process_init.connect
def _warm_in_background(**_kwargs) -> None:  # noqa: ANN003
    threading.Thread(target=warm_hip_kernel, name="warm-hip-kernel", daemon=True).start()
