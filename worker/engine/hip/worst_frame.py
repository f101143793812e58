"""The worst frame of every cell of a cup grid, exactly: a compiled branch-and-bound (numba).

For AID and AED alike the worst frame of a cell is the frame whose direction ``v`` (neck axis
``u_P``, or cup-force direction for the pole ``p = −n``) has the smallest dot product with the
cell's axis ``a`` (:mod:`optimise`). The brute force evaluates every frame for every cell; this
kernel evaluates, for each cell, only the frames that can still be its minimum, and gives the
brute force's answer bit for bit:

- The grid is cut into tiles of cells (32 × 32, then 8 × 8 inside). A tile's axes lie within a
  distance ``r`` of its centre axis ``c``. With ``f*`` the frame smallest for ``c``, for every
  axis ``a`` of the tile ``a·v_g − a·v_f* ≥ c·(v_g − v_f*) − r·|v_g − v_f*|`` (Cauchy–Schwarz on
  ``(a − c)·(v_g − v_f*)``). A frame for which the right side exceeds ``1e-10`` is strictly worse
  than ``f*`` for every axis of the tile, by six orders of magnitude more than the round-off of a
  three-term dot product, so it can neither be the minimum nor tie it: it is dropped.
- Then against a pair: with ``h`` the kept frame farthest from ``f*`` and ``t ∈ [0, 1]`` (the
  projection of ``v_g`` on the segment), ``u = v_g − (1 − t)·v_f* − t·v_h`` gives
  ``a·v_g ≥ a·u + min(a·v_f*, a·v_h)``, and ``a·u ≥ c·u − r·|u|``: a frame for which that exceeds
  ``1e-10`` is beaten by ``f*`` or ``h`` for every axis of the tile and is dropped (``f*`` and
  ``h`` themselves have ``u = 0`` and stay). The 8 × 8 tiles filter what their 32 × 32 tile kept.
- Each cell then scans what its 8 × 8 tile kept, in frame order, keeping the first smallest
  value: the first-frame tie rule of ``argmin`` over all frames. The tile's cells are scanned
  side by side (frames outside, cells inside), which the compiler vectorises.

Several grids in one call (:func:`worst_frames_of_sets`, the pelvic tilts of a sweep): a tile's
ball encloses the same cells of ``GRIDS_PER_POOL`` consecutive grids (a 1° tilt moves an axis by
at most 0.0175), so one filtering serves them all; the bounds hold for any ball that encloses the
axes. A ball depends on the axes only, so it serves every frame set too (a pole ``−a`` lies in the
ball ``−c``, same ``r``).

The dot products are ``a₀v₀ + a₁v₁ + a₂v₂`` in that order, without fused multiply-adds (numba's
default), which is what :func:`worst_frames_exhaustive` computes with numpy over every frame: the
two give identical minima and frames, ties included (the tests' reference).

:mod:`optimise` imports this module on first use only (numba takes a fraction of a second to
import): the API process imports the hip package for its data classes and stays light. The kernel
is compiled once and cached on disk (``cache=True``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

#: Side lengths (cells) of the outer and inner tiles.
OUTER_TILE_CELLS = 32
INNER_TILE_CELLS = 8
#: Consecutive grids (tilts of a sweep) whose tiles are filtered together.
GRIDS_PER_POOL = 4
#: A frame worse than the tile's best by more than this (after the bound) is dropped.
DROP_MARGIN = 1e-10


def worst_frames(axes_grid: np.ndarray, vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per cell, the smallest ``a·v`` over the vectors and the first vector reaching it.

    ``axes_grid`` (n_anteversion, n_inclination, 3) unit axes, ``vectors`` (n, 3) with n ≥ 1.
    Returns (min dot (cells,), frame number (cells,)), cells in grid order.
    """
    min_dot, frame = worst_frames_of_sets(np.asarray(axes_grid)[np.newaxis], [vectors], [1.0])
    return min_dot[0, 0].ravel(), frame[0, 0].ravel()


def worst_frames_of_sets(
    axes_grids: np.ndarray, vector_sets: Sequence[np.ndarray], signs: Sequence[float]
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`worst_frames` for several grids of axes and several frame sets, in one compiled call.

    ``axes_grids`` (n_grids, n_anteversion, n_inclination, 3) unit axes (the grid at each pelvic
    tilt of a sweep); ``vector_sets`` S arrays (n_s, 3), n_s ≥ 1; ``signs`` S values ±1: set s is
    compared with ``signs[s]·a`` (−1: the cups' poles ``p = −n``). Returns (min dot, frame number
    within the set), both (S, n_grids, n_anteversion, n_inclination).
    """
    axes = np.ascontiguousarray(axes_grids, dtype=np.float64)
    if axes.ndim != 4 or axes.shape[3] != 3:
        raise ValueError("axes_grids must be (n_grids, n_anteversion, n_inclination, 3)")
    sets = [np.ascontiguousarray(v, dtype=np.float64).reshape(-1, 3) for v in vector_sets]
    sizes = np.array([v.shape[0] for v in sets], dtype=np.intp)
    if len(sets) != len(signs) or not sets or np.any(sizes == 0):
        raise ValueError("worst_frames needs at least one vector per set, and one sign per set")
    starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.intp)
    longest = int(sizes.max())
    shape = (len(sets), *axes.shape[:3])
    min_dot, frame = np.empty(shape), np.empty(shape, dtype=np.intp)
    pools = np.empty((3, longest), dtype=np.intp)
    pools[0] = np.arange(longest)
    _kernel(
        axes,
        np.concatenate(sets),
        starts,
        np.asarray(signs, dtype=np.float64),
        GRIDS_PER_POOL,
        OUTER_TILE_CELLS,
        INNER_TILE_CELLS,
        DROP_MARGIN,
        min_dot,
        frame,
        pools,
        np.empty(longest),
    )
    return min_dot, frame


def worst_frames_exhaustive(axes: np.ndarray, vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The brute force: every (cell, frame) dot product, then ``argmin`` (first frame on ties).

    ``axes`` (cells, 3), ``vectors`` (n, 3); the same arithmetic as the kernel, column by column.
    """
    dots = axes[:, 0:1] * vectors[:, 0] + axes[:, 1:2] * vectors[:, 1] + axes[:, 2:3] * vectors[:, 2]
    frame = dots.argmin(axis=1)
    return dots[np.arange(frame.size), frame], frame


@numba.njit(cache=True, nogil=True)
def _tile_ball(axes_grids, k0, k1, i0, i1, j0, j1):
    """Centre axis (normalised mean) and radius of the axes of cells [i0, i1) × [j0, j1) of grids
    [k0, k1); radius −1: no useful centre."""
    c0 = c1 = c2 = 0.0
    for k in range(k0, k1):
        for i in range(i0, i1):
            for j in range(j0, j1):
                c0 += axes_grids[k, i, j, 0]
                c1 += axes_grids[k, i, j, 1]
                c2 += axes_grids[k, i, j, 2]
    norm = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    if norm < 1e-3:  # axes all round the sphere: the bound would drop nothing
        return 0.0, 0.0, 0.0, -1.0
    c0, c1, c2 = c0 / norm, c1 / norm, c2 / norm
    r2 = 0.0
    for k in range(k0, k1):
        for i in range(i0, i1):
            for j in range(j0, j1):
                d0 = axes_grids[k, i, j, 0] - c0
                d1 = axes_grids[k, i, j, 1] - c1
                d2 = axes_grids[k, i, j, 2] - c2
                r2 = max(r2, d0 * d0 + d1 * d1 + d2 * d2)
    return c0, c1, c2, np.sqrt(r2) * (1.0 + 1e-9) + 1e-12


@numba.njit(cache=True, nogil=True)
def _tile_filter(c0, c1, c2, radius, v, parent, k_parent, out, dots, margin):
    """Frames of ``parent[:k_parent]`` that can be the minimum for some axis within ``radius`` of ``c``; count."""
    if radius < 0.0:
        out[:k_parent] = parent[:k_parent]
        return k_parent
    low, best = np.inf, parent[0]
    for q in range(k_parent):
        g = parent[q]
        dots[q] = c0 * v[g, 0] + c1 * v[g, 1] + c2 * v[g, 2]
        if dots[q] < low:
            low, best = dots[q], g
    b0, b1, b2 = v[best, 0], v[best, 1], v[best, 2]
    kept, far, far_distance = 0, best, 0.0
    for q in range(k_parent):
        g = parent[q]
        d0, d1, d2 = v[g, 0] - b0, v[g, 1] - b1, v[g, 2] - b2
        distance = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if dots[q] - low - radius * distance <= margin:
            out[kept] = g
            kept += 1
            if distance > far_distance:
                far, far_distance = g, distance
    if kept <= 2 or far_distance == 0.0:  # nothing to gain, or every kept frame equals f*
        return kept
    # Second test, against the pair (best, far): see the module docstring.
    e0, e1, e2 = v[far, 0] - b0, v[far, 1] - b1, v[far, 2] - b2
    e_squared = e0 * e0 + e1 * e1 + e2 * e2
    still = 0
    for q in range(kept):
        g = out[q]
        w0, w1, w2 = v[g, 0] - b0, v[g, 1] - b1, v[g, 2] - b2
        t = min(max((w0 * e0 + w1 * e1 + w2 * e2) / e_squared, 0.0), 1.0)
        u0, u1, u2 = w0 - t * e0, w1 - t * e1, w2 - t * e2
        if c0 * u0 + c1 * u1 + c2 * u2 - radius * np.sqrt(u0 * u0 + u1 * u1 + u2 * u2) <= margin:
            out[still] = g
            still += 1
    return still


@numba.njit(cache=True, nogil=True)
def _kernel(axes_grids, vectors, starts, signs, grids_per_pool, outer, inner, margin, min_dot, frame, pools, dots):
    n_grids, n_ante, n_incl = axes_grids.shape[0], axes_grids.shape[1], axes_grids.shape[2]
    every, outer_pool, inner_pool = pools[0], pools[1], pools[2]
    per_side = (outer + inner - 1) // inner
    inner_balls = np.empty((per_side * per_side, 4))
    inner_tiles = np.empty((per_side * per_side, 4), dtype=np.intp)
    most_cells = grids_per_pool * inner * inner
    cell_axes, lows, bests = np.empty((3, most_cells)), np.empty(most_cells), np.empty(most_cells, dtype=np.intp)
    for k0 in range(0, n_grids, grids_per_pool):
        k1 = min(k0 + grids_per_pool, n_grids)
        for oi in range(0, n_ante, outer):
            oi_end = min(oi + outer, n_ante)
            for oj in range(0, n_incl, outer):
                oj_end = min(oj + outer, n_incl)
                # A tile's ball (over the group's grids) depends on the axes only: it serves every
                # set (a pole's ball is −c).
                o0, o1, o2, o_radius = _tile_ball(axes_grids, k0, k1, oi, oi_end, oj, oj_end)
                n_inner = 0
                for ii in range(oi, oi_end, inner):
                    for ij in range(oj, oj_end, inner):
                        ii_end, ij_end = min(ii + inner, oi_end), min(ij + inner, oj_end)
                        inner_tiles[n_inner] = (ii, ii_end, ij, ij_end)
                        inner_balls[n_inner] = _tile_ball(axes_grids, k0, k1, ii, ii_end, ij, ij_end)
                        n_inner += 1
                for s in range(starts.size - 1):
                    v, sign = vectors[starts[s] : starts[s + 1]], signs[s]
                    k_outer = _tile_filter(
                        sign * o0, sign * o1, sign * o2, o_radius, v, every, v.shape[0], outer_pool, dots, margin
                    )
                    for b in range(n_inner):
                        ii, ii_end, ij, ij_end = inner_tiles[b]
                        c0, c1, c2, radius = inner_balls[b]
                        k_inner = _tile_filter(
                            sign * c0, sign * c1, sign * c2, radius, v, outer_pool, k_outer, inner_pool, dots, margin
                        )
                        n_cells = 0
                        for k in range(k0, k1):
                            for i in range(ii, ii_end):
                                for j in range(ij, ij_end):
                                    cell_axes[0, n_cells] = sign * axes_grids[k, i, j, 0]
                                    cell_axes[1, n_cells] = sign * axes_grids[k, i, j, 1]
                                    cell_axes[2, n_cells] = sign * axes_grids[k, i, j, 2]
                                    n_cells += 1
                        _scan(cell_axes, n_cells, v, inner_pool, k_inner, lows, bests)
                        n_cells = 0
                        for k in range(k0, k1):
                            for i in range(ii, ii_end):
                                for j in range(ij, ij_end):
                                    min_dot[s, k, i, j] = lows[n_cells]
                                    frame[s, k, i, j] = inner_pool[bests[n_cells]]
                                    n_cells += 1


@numba.njit(cache=True, nogil=True)
def _scan(cell_axes, n_cells, v, pool, k_pool, lows, bests):
    """Every cell against every frame of the pool, frames in order, cells side by side."""
    a0, a1, a2 = cell_axes[0, :n_cells], cell_axes[1, :n_cells], cell_axes[2, :n_cells]
    low, best = lows[:n_cells], bests[:n_cells]
    low[:] = np.inf
    best[:] = 0
    for q in range(k_pool):
        g = pool[q]
        v0, v1, v2 = v[g, 0], v[g, 1], v[g, 2]
        for c in range(n_cells):
            dot = a0[c] * v0 + a1[c] * v1 + a2[c] * v2
            if dot < low[c]:  # strictly lower: a tie keeps the earlier frame
                low[c] = dot
                best[c] = q


@numba.njit(cache=True, nogil=True)
def _lowest_of_sets(min_dot, frame, near_tie, clipped, which, frame_of, near):
    n_sets, n_cells = min_dot.shape[0], min_dot.shape[1]
    clipped[:] = np.inf
    which[:] = 0
    for s in range(n_sets):
        for c in range(n_cells):
            value = min(max(min_dot[s, c], -1.0), 1.0)
            if value < clipped[c]:  # strictly lower: a tie keeps the earlier set
                clipped[c], which[c] = value, s
    near[:] = False
    for s in range(n_sets):
        for c in range(n_cells):
            value = min(max(min_dot[s, c], -1.0), 1.0)
            if clipped[c] < value <= clipped[c] + near_tie:
                near[c] = True
    for c in range(n_cells):
        frame_of[c] = frame[which[c], c]


def lowest_of_sets(
    min_dot: np.ndarray, frame: np.ndarray, near_tie: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per cell, the smallest of several sets' minimum cosines, clipped to [−1, 1] as ``arccos`` needs.

    ``min_dot``, ``frame`` (n_sets, cells) as :func:`worst_frames_of_sets` returns them (cells
    flattened). Returns, each (cells,): the clipped smallest cosine, the first set reaching it, its
    frame, and ``near``: another set's clipped cosine lies above the smallest by at most ``near_tie``.
    """
    min_dot = np.ascontiguousarray(min_dot, dtype=np.float64)
    frame = np.ascontiguousarray(frame, dtype=np.intp)
    n_cells = min_dot.shape[1]
    clipped, near = np.empty(n_cells), np.empty(n_cells, dtype=np.bool_)
    which, frame_of = np.empty(n_cells, dtype=np.intp), np.empty(n_cells, dtype=np.intp)
    _lowest_of_sets(min_dot, frame, near_tie, clipped, which, frame_of, near)
    return clipped, which, frame_of, near
