"""The frames contract: the per-frame hip record every activity becomes before the cup
optimisation (docs/conventions.md, "Frames file"). One definition of the column names, their
units and the CSV text; the readers, writers and the service's stored frames all use it.

Columns, in order: ``time`` (s), ``hip_flexion``, ``hip_adduction``, ``hip_rotation`` (deg, right
hip, ISB Z-X-Y), ``force_x``, ``force_y``, ``force_z`` (N, force ON the femoral head in the femur
frame), then the optional ``body_weight`` (N, for the 5 % rule of AED).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

TIME_COLUMN = "time"
ANGLE_COLUMNS = ("hip_flexion", "hip_adduction", "hip_rotation")
FORCE_COLUMNS = ("force_x", "force_y", "force_z")
BODY_WEIGHT_COLUMN = "body_weight"
#: the required columns, in file order
REQUIRED_COLUMNS = (TIME_COLUMN, *ANGLE_COLUMNS, *FORCE_COLUMNS)
COLUMNS = (*REQUIRED_COLUMNS, BODY_WEIGHT_COLUMN)
UNITS = {TIME_COLUMN: "s", **dict.fromkeys(ANGLE_COLUMNS, "deg"), **dict.fromkeys(FORCE_COLUMNS, "N"),
         BODY_WEIGHT_COLUMN: "N"}


def frames_columns(time_s, hip_flexion_deg, hip_adduction_deg, hip_rotation_deg,  # noqa: ANN001
                   force_on_head_femur_N, body_weight_N: float | None = None) -> dict[str, np.ndarray]:
    """The columns as arrays of one length; scalar angles are held constant over the frames."""
    time_s = np.asarray(time_s, float)
    n = time_s.size
    force = np.asarray(force_on_head_femur_N, float).reshape(n, 3)
    columns = {TIME_COLUMN: time_s}
    for name, values in zip(ANGLE_COLUMNS, (hip_flexion_deg, hip_adduction_deg, hip_rotation_deg), strict=True):
        columns[name] = np.broadcast_to(np.asarray(values, float), (n,)).copy()
    for k, name in enumerate(FORCE_COLUMNS):
        columns[name] = force[:, k]
    if body_weight_N is not None:
        columns[BODY_WEIGHT_COLUMN] = np.full(n, float(body_weight_N))
    return columns


def frames_lists(columns: Mapping[str, np.ndarray]) -> dict[str, list[float]]:
    """The columns as JSON-ready lists (the service stores a job's frames this way)."""
    return {name: np.asarray(columns[name], float).tolist() for name in COLUMNS if name in columns}


def merge_frames(columns: Mapping[str, np.ndarray], extra: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``columns`` with the frames of ``extra`` (the same columns) put in time order, each after
    the frames of its own time (a phase join's second value after its first): time no longer
    increases strictly there. The columns present in both are kept."""
    names = [name for name in COLUMNS if name in columns and name in extra]
    time_s = np.concatenate([np.asarray(columns[TIME_COLUMN], float), np.asarray(extra[TIME_COLUMN], float)])
    order = np.argsort(time_s, kind="stable")
    return {name: np.concatenate([np.asarray(columns[name], float), np.asarray(extra[name], float)])[order]
            for name in names}


def frames_csv_text(columns: Mapping[str, np.ndarray], decimals: int = 6) -> str:
    """The frames CSV: a header row of the contract's names, then one row per frame."""
    names = [name for name in COLUMNS if name in columns]
    table = np.column_stack([np.asarray(columns[name], float) for name in names])
    rows = [",".join(names)] + [",".join(f"{v:.{decimals}f}" for v in row) for row in table]
    return "\n".join(rows) + "\n"
