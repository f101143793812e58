"""Musculotendon geometry of the hip units: polynomial fits of OpenSim samples, evaluated fast.

Each unit set (``UNIT_SET_SUFFIXES``; ``engine.muscles`` docstring) has its own table; the numpy
functions take ``unit_set`` (default the thesis's 21 units), the sagittal casadi ones are the
thesis set's (the predictive problems). Shapes below say 21 for the thesis set.

Every unit's musculotendon length is one polynomial ``L(q)`` in the normalised joint angles
``x_j = (q_j - centre_j) / half_range_j`` (q = hip flexion, adduction, internal rotation, knee
flexion, rad, right leg, docs/conventions.md signs); moment arms are its exact gradient ``r = -dL/dq``
(the OpenSim definition), so lengths, moment arms and fibre velocities ``dL/dt = -r . qdot`` are
mutually consistent. The pull direction on the leg is a separate polynomial vector, normalised at
evaluation. Coefficients come from ``tools/muscles/fit_from_opensim.py`` (``hip_muscle_fit.npz``).

The polynomials are valid in the sampled box (``FITTED_RANGE_DEG``); they are not clipped (that
would break smoothness for the optimal-control users), so callers keep inside it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache, lru_cache
from pathlib import Path
from typing import Any

import numpy as np

DATA_DIR = Path(__file__).resolve().parent
#: the hip unit sets (``engine.muscles`` docstring) -> the suffix of their files, written by
#: ``tools/muscles/fit_from_opensim.py`` (its ``UNIT_SETS``): ``hip_muscles<suffix>.json`` (parameters)
#: and ``hip_muscle_fit<suffix>.npz`` (polynomials)
UNIT_SET_SUFFIXES = {"thesis": "", "glmax_bundles": "_glmax_bundles"}
#: the unit set every function uses unless told otherwise: the thesis's 21 units
DEFAULT_UNIT_SET = "thesis"


def fit_file(unit_set: str = DEFAULT_UNIT_SET) -> Path:
    return DATA_DIR / f"hip_muscle_fit{UNIT_SET_SUFFIXES[unit_set]}.npz"


FIT_FILE = fit_file()
#: fitted joint-angle box (deg): hip flexion, hip adduction, hip internal rotation, knee flexion
FITTED_RANGE_DEG = ((-30.0, 120.0), (-30.0, 30.0), (-40.0, 40.0), (0.0, 120.0))


@dataclass(frozen=True)
class PolynomialTables:
    """Monomial exponents (t, 4) and coefficients of the 21 units' fits, plus derived tables.

    ``derivative_coefficients_m`` holds the exact polynomial dL/dq_j (per rad) in the same basis,
    so moment arms cost one matrix product each and need no extra monomials; ``degree_groups``
    build each monomial as (a lower monomial) x (one variable).
    """

    exponents: np.ndarray  # (t, 4) int, sorted by total degree, downward closed
    length_coefficients_m: np.ndarray  # (t, 21)
    direction_coefficients: np.ndarray  # (t, 21, 3), femur frame
    centre_rad: np.ndarray  # (4,)
    half_range_rad: np.ndarray  # (4,)
    units: tuple[str, ...]
    derivative_coefficients_m: np.ndarray  # (4, t, 21): d/dq_j of the length polynomial, m/rad
    derivative_rows_m: np.ndarray  # (4, 21, t): the same, C-contiguous per coordinate
    degree_groups: tuple[tuple[np.ndarray, np.ndarray, np.ndarray], ...]  # (rows, parents, variable)

    def sagittal_rows(self) -> np.ndarray:
        """Monomials without adduction / rotation: they alone survive at adduction = rotation = 0."""
        # x = 0 at zero adduction / rotation needs those ranges centred on zero
        assert self.centre_rad[1] == 0.0 and self.centre_rad[2] == 0.0
        return np.flatnonzero((self.exponents[:, 1] == 0) & (self.exponents[:, 2] == 0))


def _derived(exponents: np.ndarray, length: np.ndarray, half_range: np.ndarray) -> tuple[np.ndarray, tuple]:
    index = {tuple(e): i for i, e in enumerate(exponents)}
    n_terms = len(exponents)
    derivative = np.zeros((4, n_terms, length.shape[1]))
    for s_row, e in enumerate(exponents):
        for j in range(4):
            up = e.copy()
            up[j] += 1
            t_row = index.get(tuple(up))
            if t_row is not None:
                derivative[j, s_row] = length[t_row] * up[j] / half_range[j]
    degree = exponents.sum(axis=1)
    groups = []
    for k in range(1, int(degree.max()) + 1):
        rows = np.flatnonzero(degree == k)
        variable = np.argmax(exponents[rows] > 0, axis=1)
        parents = []
        for r, j in zip(rows, variable):
            down = exponents[r].copy()
            down[j] -= 1
            if tuple(down) not in index:
                raise ValueError("monomial set is not downward closed")
            parents.append(index[tuple(down)])
        groups.append((rows, np.array(parents), variable))
    return derivative, tuple(groups)


@cache
def tables(unit_set: str = DEFAULT_UNIT_SET) -> PolynomialTables:
    """The polynomial tables of one unit set (``UNIT_SET_SUFFIXES``)."""
    with np.load(fit_file(unit_set)) as data:
        exponents = data["exponents"].astype(np.int64)
        length = data["length_coefficients_m"].astype(float)
        half_range = data["half_range_rad"].astype(float)
        if not np.all(exponents[0] == 0):
            raise ValueError("the first monomial must be the constant")
        derivative, groups = _derived(exponents, length, half_range)
        return PolynomialTables(
            exponents=exponents,
            length_coefficients_m=length,
            direction_coefficients=data["direction_coefficients"].astype(float),
            centre_rad=data["centre_rad"].astype(float),
            half_range_rad=half_range,
            units=tuple(str(u) for u in data["units"]),
            derivative_coefficients_m=derivative,
            derivative_rows_m=np.ascontiguousarray(np.transpose(derivative, (0, 2, 1))),
            degree_groups=groups,
        )


def _is_casadi(x: Any) -> bool:
    return type(x).__module__.startswith("casadi")


def _broadcast(*q: Any) -> tuple[tuple[int, ...], np.ndarray]:
    arrays = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in q))
    return arrays[0].shape, np.stack([a.ravel() for a in arrays])


def _monomials(q: np.ndarray, t: PolynomialTables) -> np.ndarray:
    """All monomials, shape (t, n): rows, so every step gathers contiguous rows (fast)."""
    x = (q - t.centre_rad[:, None]) / t.half_range_rad[:, None]
    value = np.empty((len(t.exponents), q.shape[1]))
    value[0] = 1.0
    for rows, parents, variable in t.degree_groups:
        value[rows] = value[parents] * x[variable]
    return value


def mtu_length_m(
    hip_flexion_rad: Any,
    hip_adduction_rad: Any,
    hip_rotation_rad: Any,
    knee_flexion_rad: Any,
    *,
    length_scale: float = 1.0,
    unit_set: str = DEFAULT_UNIT_SET,
) -> np.ndarray:
    """Musculotendon length (m) of the 21 units (or ``unit_set``'s), shape (..., 21); inputs broadcast together."""
    t = tables(unit_set)
    shape, q = _broadcast(hip_flexion_rad, hip_adduction_rad, hip_rotation_rad, knee_flexion_rad)
    length = t.length_coefficients_m.T @ _monomials(q, t)
    return (length_scale * length.T).reshape(shape + (len(t.units),))


def _arms(
    q: np.ndarray, t: PolynomialTables, coordinates: range, monomials: np.ndarray | None = None
) -> np.ndarray:
    """Moment arms (n, 21, len(coordinates)) from one stacked matrix product."""
    m = _monomials(q, t) if monomials is None else monomials
    # one (21, t) x (t, n) product per coordinate: small enough that BLAS stays single-threaded,
    # which is faster on a shared machine than one stacked multi-threaded product
    return np.stack([-(t.derivative_rows_m[j] @ m).T for j in coordinates], axis=-1)


def moment_arms_m(
    hip_flexion_rad: Any,
    hip_adduction_rad: Any,
    hip_rotation_rad: Any,
    knee_flexion_rad: Any,
    *,
    length_scale: float = 1.0,
    unit_set: str = DEFAULT_UNIT_SET,
) -> np.ndarray:
    """Moment arms -dL/dq (m) of the 21 units about [hip flexion, adduction, int. rotation, knee flexion].

    Shape (..., 21, 4) (21: the units of ``unit_set``). Positive = the muscle's tension drives the
    coordinate positive (e.g. a hip flexor has a positive flexion moment arm, a knee flexor a positive
    knee moment arm).
    """
    t = tables(unit_set)
    shape, q = _broadcast(hip_flexion_rad, hip_adduction_rad, hip_rotation_rad, knee_flexion_rad)
    return (length_scale * _arms(q, t, range(4))).reshape(shape + (len(t.units), 4))


def hip_moment_arms_m(
    hip_flexion_rad: Any,
    hip_adduction_rad: Any,
    hip_rotation_rad: Any,
    knee_flexion_rad: Any,
    *,
    length_scale: float = 1.0,
    unit_set: str = DEFAULT_UNIT_SET,
) -> np.ndarray:
    """Moment arms (m) about hip [flexion, adduction, internal rotation], shape (..., 21, 3)."""
    q = (hip_flexion_rad, hip_adduction_rad, hip_rotation_rad, knee_flexion_rad)
    return moment_arms_m(*q, length_scale=length_scale, unit_set=unit_set)[..., :3]


def knee_moment_arms_m(
    hip_flexion_rad: Any,
    hip_adduction_rad: Any,
    hip_rotation_rad: Any,
    knee_flexion_rad: Any,
    *,
    length_scale: float = 1.0,
    unit_set: str = DEFAULT_UNIT_SET,
) -> np.ndarray:
    """Knee flexion moment arms (m), shape (..., 21); exactly 0 for units not crossing the knee."""
    q = (hip_flexion_rad, hip_adduction_rad, hip_rotation_rad, knee_flexion_rad)
    return moment_arms_m(*q, length_scale=length_scale, unit_set=unit_set)[..., 3]


@dataclass(frozen=True)
class HipMuscleGeometry:
    """Everything about the 21 units at a set of configurations, from one monomial evaluation."""

    mtu_length_m: np.ndarray  # (..., 21)
    moment_arms_m: np.ndarray  # (..., 21, 4): hip flexion, adduction, internal rotation, knee flexion
    force_direction_on_femur: np.ndarray  # (..., 21, 3) unit vectors, femur frame


def hip_muscle_geometry(
    hip_flexion_rad: Any,
    hip_adduction_rad: Any,
    hip_rotation_rad: Any,
    knee_flexion_rad: Any,
    *,
    length_scale: float = 1.0,
    unit_set: str = DEFAULT_UNIT_SET,
) -> HipMuscleGeometry:
    """Lengths, moment arms and pull directions together (cheaper than three separate calls)."""
    t = tables(unit_set)
    shape, q = _broadcast(hip_flexion_rad, hip_adduction_rad, hip_rotation_rad, knee_flexion_rad)
    m = _monomials(q, t)
    n_units = len(t.units)
    length = (t.length_coefficients_m.T @ m).T
    arms = _arms(q, t, range(4), monomials=m)
    return HipMuscleGeometry(
        mtu_length_m=(length_scale * length).reshape(shape + (n_units,)),
        moment_arms_m=(length_scale * arms).reshape(shape + (n_units, 4)),
        force_direction_on_femur=_directions(t, m).reshape(shape + (n_units, 3)),
    )


def _directions(t: PolynomialTables, monomials: np.ndarray) -> np.ndarray:
    n_terms = len(t.exponents)
    d = (t.direction_coefficients.reshape(n_terms, -1).T @ monomials).T.reshape(-1, len(t.units), 3)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def force_direction_on_femur(
    hip_flexion_rad: Any,
    hip_adduction_rad: Any,
    hip_rotation_rad: Any,
    knee_flexion_rad: Any,
    *,
    unit_set: str = DEFAULT_UNIT_SET,
) -> np.ndarray:
    """Unit vectors (..., 21, 3) of each unit's pull on the leg, in the right femur frame.

    The pull acts where the path leaves the pelvis (femoral attachment, wrap tangent point, or the
    tibia/patella for units bypassing the femur), directed towards the pelvis: the muscle term
    ``u_i`` of thesis eq. 3.16 for the thigh+shank+foot free body. Femur frame = Rajagopal femur_r
    body frame (origin at the hip centre; X anterior, Y superior, Z lateral), whose Y axis lies
    0.7 deg from the knee-to-hip line of docs/conventions.md. Independent of any length scaling.
    """
    t = tables(unit_set)
    shape, q = _broadcast(hip_flexion_rad, hip_adduction_rad, hip_rotation_rad, knee_flexion_rad)
    return _directions(t, _monomials(q, t)).reshape(shape + (len(t.units), 3))


# ---------------------------------------------------------------------------------------------
# sagittal (adduction = rotation = 0), numpy or casadi
# ---------------------------------------------------------------------------------------------


@lru_cache(maxsize=1)
def _sagittal_table() -> tuple[np.ndarray, np.ndarray]:
    """(exponents of flexion and knee (s, 2), length coefficients (s, 21)) of the sagittal slice."""
    t = tables()
    rows = t.sagittal_rows()
    return t.exponents[rows][:, [0, 3]], t.length_coefficients_m[rows]


def _casadi_sagittal(hip_flexion: Any, knee_flexion: Any, derivative: int | None, length_scale: float) -> Any:
    import casadi

    t = tables()
    exps, coefficients = _sagittal_table()
    x = [
        (hip_flexion - t.centre_rad[0]) / t.half_range_rad[0],
        (knee_flexion - t.centre_rad[3]) / t.half_range_rad[3],
    ]
    scale = [t.half_range_rad[0], t.half_range_rad[3]]
    top = int(exps.max())
    powers = [[1.0] * (top + 1) for _ in range(2)]
    for v in range(2):
        for k in range(1, top + 1):
            powers[v][k] = powers[v][k - 1] * x[v]
    terms = []
    for a, b in exps:
        if derivative is None:
            terms.append(powers[0][a] * powers[1][b])
        elif derivative == 0:
            terms.append(a * powers[0][a - 1] * powers[1][b] / scale[0] if a > 0 else 0.0)
        else:
            terms.append(b * powers[0][a] * powers[1][b - 1] / scale[1] if b > 0 else 0.0)
    monomials = casadi.vertcat(*terms)
    value = casadi.mtimes(casadi.DM(coefficients.T), monomials)
    return length_scale * value if derivative is None else -length_scale * value


def sagittal_mtu_length_m(hip_flexion_rad: Any, knee_flexion_rad: Any, *, length_scale: float = 1.0) -> Any:
    """Musculotendon lengths (m) at zero hip adduction and rotation.

    casadi scalar symbols -> a 21x1 casadi expression; numbers / arrays -> numpy (..., 21).
    """
    if _is_casadi(hip_flexion_rad) or _is_casadi(knee_flexion_rad):
        return _casadi_sagittal(hip_flexion_rad, knee_flexion_rad, None, length_scale)
    return mtu_length_m(hip_flexion_rad, 0.0, 0.0, knee_flexion_rad, length_scale=length_scale)


def sagittal_hip_moment_arm_m(
    hip_flexion_rad: Any, knee_flexion_rad: Any, *, length_scale: float = 1.0
) -> Any:
    """Hip flexion moment arms -dL/d(hip flexion) (m) at zero adduction and rotation (casadi or numpy)."""
    if _is_casadi(hip_flexion_rad) or _is_casadi(knee_flexion_rad):
        return _casadi_sagittal(hip_flexion_rad, knee_flexion_rad, 0, length_scale)
    return moment_arms_m(hip_flexion_rad, 0.0, 0.0, knee_flexion_rad, length_scale=length_scale)[..., 0]


def sagittal_knee_moment_arm_m(
    hip_flexion_rad: Any, knee_flexion_rad: Any, *, length_scale: float = 1.0
) -> Any:
    """Knee flexion moment arms -dL/d(knee flexion) (m) at zero hip adduction and rotation."""
    if _is_casadi(hip_flexion_rad) or _is_casadi(knee_flexion_rad):
        return _casadi_sagittal(hip_flexion_rad, knee_flexion_rad, 1, length_scale)
    return moment_arms_m(hip_flexion_rad, 0.0, 0.0, knee_flexion_rad, length_scale=length_scale)[..., 3]


def sagittal_force_direction_on_femur(
    hip_flexion_rad: Any, knee_flexion_rad: Any, hip_adduction_rad: float = 0.0, hip_rotation_rad: float = 0.0
) -> Any:
    """Pull directions (femur frame) with hip adduction / rotation held at fixed numbers.

    casadi scalar symbols -> a 21x3 casadi expression of unit rows; numbers / arrays -> numpy
    (..., 21, 3), identical to ``force_direction_on_femur``.
    """
    if not (_is_casadi(hip_flexion_rad) or _is_casadi(knee_flexion_rad)):
        return force_direction_on_femur(
            hip_flexion_rad, hip_adduction_rad, hip_rotation_rad, knee_flexion_rad
        )
    import casadi

    t = tables()
    x_add = (hip_adduction_rad - t.centre_rad[1]) / t.half_range_rad[1]
    x_rot = (hip_rotation_rad - t.centre_rad[2]) / t.half_range_rad[2]
    # fold the fixed adduction / rotation powers into (flexion, knee) monomial coefficients
    folded: dict[tuple[int, int], np.ndarray] = {}
    for row, (e0, e1, e2, e3) in enumerate(t.exponents):
        key = (int(e0), int(e3))
        folded[key] = folded.get(key, 0.0) + x_add**e1 * x_rot**e2 * t.direction_coefficients[row]
    keys = sorted(folded)
    x0 = (hip_flexion_rad - t.centre_rad[0]) / t.half_range_rad[0]
    x3 = (knee_flexion_rad - t.centre_rad[3]) / t.half_range_rad[3]
    top = max(max(a, b) for a, b in keys)
    p0, p3 = [1.0], [1.0]
    for _ in range(top):
        p0.append(p0[-1] * x0)
        p3.append(p3[-1] * x3)
    monomials = casadi.vertcat(*[p0[a] * p3[b] for a, b in keys])
    columns = [
        casadi.mtimes(casadi.DM(np.array([folded[k][:, axis] for k in keys]).T), monomials)
        for axis in range(3)
    ]
    d = casadi.horzcat(*columns)  # (21, 3)
    return d / casadi.repmat(casadi.sqrt(casadi.sum2(d * d)), 1, 3)


@lru_cache(maxsize=1)
def sagittal_geometry_function() -> Any:
    """casadi.Function (hip_flexion_rad, knee_flexion_rad) -> (L_m, r_hip_m, r_knee_m), each 21x1.

    Built once from SX; call it on MX or SX symbols (or ``.map`` it over collocation nodes) to keep
    large optimal-control graphs small.
    """
    import casadi

    hip, knee = casadi.SX.sym("hip_flexion_rad"), casadi.SX.sym("knee_flexion_rad")
    return casadi.Function(
        "hip_muscles_sagittal",
        [hip, knee],
        [
            sagittal_mtu_length_m(hip, knee),
            sagittal_hip_moment_arm_m(hip, knee),
            sagittal_knee_moment_arm_m(hip, knee),
        ],
        ["hip_flexion_rad", "knee_flexion_rad"],
        ["mtu_length_m", "hip_moment_arm_m", "knee_moment_arm_m"],
    )
