"""Hip engine benchmark: cup optimisation on the 2,601-cell grid × 3 criteria, 1,000 frames.

The motion is synthetic (walking, sit-to-stand and bending, see ``worker.engine.hip.synthetic``),
because the thesis's own motion-capture data are not available; frame count and grid are the
issue's. Single-threaded BLAS so the figure means "one core". ``grid2601x1000`` is the optimisation
(combined grids, the three optima); ``_with_activity_maps`` also computes each activity's own grids,
which a result computes on first use (its JSON and plots). ``robust_freehand`` adds the safe zone robust
to freehand placement error (indices on the grid padded by 4 SD, then two Gaussian filters). Thesis reference: 3.7 s for 50
optimisations = 74 ms each (MATLAB, Intel Core i7).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import statistics
import time

from worker.engine.hip import (
    CupGrid,
    Implant,
    optimise,
    synthetic,
)
from worker.engine.hip.robust import PLACEMENT_PRESETS
from worker.engine.hip.tilt import tilt_sweep

THESIS_MS_PER_OPTIMISATION = 3700.0 / 50
REPEATS = 31


def _median_ms(work, repeats: int) -> float:
    work()  # warm caches and imports outside the timing
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        samples.append((time.perf_counter() - start) * 1e3)
    return statistics.median(samples)


def run() -> list[tuple[str, float, str]]:
    motions = synthetic.daily_activities(1000)
    implant = Implant()
    grid = CupGrid.from_ranges()
    assert grid.shape == (51, 51) and sum(m.n_frames for m in motions) == 1000
    optimise_ms = _median_ms(lambda: optimise(motions, implant, grid=grid), REPEATS)
    # The per-activity grids are computed when first asked for (the JSON and the plots ask).
    with_maps_ms = _median_ms(lambda: optimise(motions, implant, grid=grid).per_motion, REPEATS)
    # A grid caches its axes; a request builds a new one, so time that as well.
    fresh_grid_ms = _median_ms(lambda: optimise(motions, implant, grid=CupGrid.from_ranges()), REPEATS)
    freehand = PLACEMENT_PRESETS["freehand"]
    robust_ms = _median_ms(lambda: optimise(motions, implant, grid=grid, placement=freehand), 5)
    offsets = range(-20, 21)
    sweep_ms = _median_ms(lambda: tilt_sweep(motions, implant, offsets_deg=offsets, grid=grid), 7)
    figures = [
        ("hip.optimise.grid2601x1000", optimise_ms, "ms"),
        ("hip.optimise.grid2601x1000_fresh_grid", fresh_grid_ms, "ms"),
        ("hip.optimise.grid2601x1000_with_activity_maps", with_maps_ms, "ms"),
        ("hip.optimise.robust_freehand", robust_ms, "ms"),
        ("hip.tilt_sweep.41offsets", sweep_ms, "ms"),
        ("hip.tilt_sweep.per_offset", sweep_ms / len(offsets), "ms"),
        ("hip.optimise.thesis_ms", THESIS_MS_PER_OPTIMISATION, "ms"),
        ("hip.optimise.speedup_vs_thesis", THESIS_MS_PER_OPTIMISATION / optimise_ms, "x"),
    ]
    print(f"{'figure':40s} {'median':>10s}")
    for name, value, unit in figures:
        print(f"{name:40s} {value:10.2f} {unit}")
    return figures


if __name__ == "__main__":
    run()
