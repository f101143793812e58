"""The hip muscle-tendon units (thesis Sec. 3.3.3's 21, and a set with glmax as its 3 bundles):
parameters and geometry, one source of truth.

Source model: Rajagopal A. et al. (2016) "Full-body musculoskeletal model for muscle-driven
simulation of human gait", IEEE TBME, in the RajagopalLaiUhlrich2023 version (with Lai et al. 2017
high-flexion paths and Uhlrich et al. 2022 hip abductor paths; see
../shared/data/opensim-models/Rajagopal/README.txt). Right leg. The model's subject: 1.70 m,
75.337 kg. Curves of the Hill model: ``engine.muscles.hill`` (De Groote et al. 2016).

Mapping of the model's bundles to the thesis's 21 units (fixed order of ``HIP_MUSCLES``)
-------------------------------------------------------------------------------------------
The thesis names 20 units (glmed and glmin with 3 bundles each, one glmax) but counts 21; the
model has 3 glmax bundles and 3 more hip-crossing adductors (addlong, addbrev, addmagDist) that the
list omits. Chosen mapping:

- ``glmax`` = glmax1 + glmax2 + glmax3 (one unit, as the thesis lists it);
- the 21st unit is ``addlong`` = addlong + addbrev (the anterior adductors, absent from the list);
- addmagDist is lumped into ``addmagIsch``, so no hip-crossing muscle of the model is dropped;
  every other unit is one OpenSim muscle. Both lumpings pair a bundle with the one whose sampled
  hip moment arms are closest (RMS difference over the training samples: addmagDist-addmagIsch
  9.0 mm vs 13.9 mm to addmagMid; addbrev-addlong 8.8 mm vs 10.1 mm to addmagProx).

Unit sets: one per path (the choice is ``PREDICTIVE_UNIT_SET`` / ``RECORDED_UNIT_SET`` below)
----------------------------------------------------------------------------------------------
- ``"thesis"`` (``HIP_MUSCLES``, ``hip_muscles.json``, ``hip_muscle_fit.npz``): the 21 units above.
  The predictive (CasADi) problems use it: their results and the thesis Table 4.1 comparison
  are calibrated on it (``engine.predictive.passive_curves`` and ``passive_calibration`` are per unit).
- ``"glmax_bundles"`` (``hip_muscles_glmax_bundles.json``, ``hip_muscle_fit_glmax_bundles.npz``): the
  same with ``glmax`` replaced by OpenSim's three bundles ``glmax1``, ``glmax2``, ``glmax3`` (23
  units), each with its own F_max, Hill parameters and fitted geometry. Recorded-motion inverse
  dynamics (``engine.inverse``, ``arthroplan hip forces``) uses it: one lumped glmax must pull
  glmax1 (an abductor) with glmax2/3, which on the right hip of the measured-plate sit-to-stand
  put the hip extension on the biarticular hamstrings (docs/validation.md, "Against OpenSim 4.6").
  Fit accuracy of the bundles (``README.md``): glmax3 as the others; glmax1 and glmax2 alone keep the
  jumps of their paths over the wrap surfaces that the lumped unit averages out (held-out moment-arm
  RMS 4.1 and 2.5 mm, largest at 25-40 deg rotation), but in sit-to-stand postures (held-out samples
  with flexion > 40 deg, |adduction| < 15 deg, |rotation| < 25 deg: 125 of 800) their hip moment-arm
  RMS is 1.0 and 1.1 mm (max 6.0 and 9.6 mm) against mean moment arms of 14-34 mm, glmax3 0.24 mm.
  The other 20 units' parameters and fits are the thesis set's (the same samples and rule; the
  coefficients agree to rounding, 1e-15).

A lumped unit has F_max = sum of its bundles' F_max; its length, moment arms and pull direction are
the F_max-weighted means of its bundles' (exact for the hip moment if the bundles share one
normalised force, f_i = (F_i / sum F) f); optimal fibre length, tendon slack length and pennation
are F_max-weighted means. The pull direction is renormalised to unit length.

Geometry (``mtu_length_m``, ``hip_moment_arms_m``, ``knee_moment_arms_m``,
``force_direction_on_femur``, ``sagittal_*``) is a polynomial fit of OpenSim 4.6 samples
(``tools/muscles/fit_from_opensim.py``; samples, tables and fit report committed here). Angles in rad,
docs/conventions.md signs (flexion +, adduction +, internal rotation +), knee flexion + (OpenSim
``knee_angle_r``, same sign). Moment arms = -dL/dq, positive when tension drives the angle positive.

Accuracy against held-out OpenSim samples (``README.md``, tested in tests/engine/muscles): moment-
arm RMS 0.13-0.56 mm for 19 units and 1.6-1.7 mm for glmax, tfl (wrapping surfaces); length RMS
< 0.9 mm; pull direction RMS < 2.3 deg (sagittal slice: moment-arm RMS <= 0.76 mm).
The pull direction was checked against OpenSim's ``PointForceDirection`` at the first leg-side
path point (identical). Valid in ``FITTED_RANGE_DEG``.

Modules: ``hill`` (normalised curves), ``mtu`` (rigid-tendon fibre state and force, eq. 4.2),
``geometry`` (the polynomial tables; ``hip_muscle_geometry`` returns everything in one call;
``sagittal_*`` accept casadi symbols, ``sagittal_geometry_function()`` is a ready casadi.Function),
``tools/muscles/fit_from_opensim.py`` (offline; the only user of ``opensim``). ``leg`` (import it explicitly):
the 15 knee/ankle-only muscles of the same model (vasti, biceps short head, gastrocnemii, soleus,
tibialis, peronei, toe flexors/extensors) with knee and ankle moment arms, for a whole-leg static
optimisation; sampled offline by ``tools/muscles/fit_leg_from_opensim.py``. They never cross the hip.

Patient scaling: by default everything is the model's (unscaled). ``scaled_muscles(height_m,
mass_kg)`` scales optimal fibre and tendon slack lengths by height / 1.70 m and F_max by
(mass / 75.337 kg)^(2/3) (geometric similarity: force ~ cross-section ~ mass^(2/3)); pass the same
``length_scale = height / 1.70`` to the geometry functions so lengths and moment arms scale alike.
Pull directions do not change with scale.

Left leg: callers mirror. Use the left hip's own angles with the same anatomical signs (as
OpenSim's ``*_l`` coordinates), and negate the Z (lateral) component of the femur-frame directions.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

from engine.muscles.geometry import (
    DATA_DIR,
    DEFAULT_UNIT_SET,
    FITTED_RANGE_DEG,
    UNIT_SET_SUFFIXES,
    HipMuscleGeometry,
    force_direction_on_femur,
    hip_moment_arms_m,
    hip_muscle_geometry,
    knee_moment_arms_m,
    moment_arms_m,
    mtu_length_m,
    sagittal_force_direction_on_femur,
    sagittal_geometry_function,
    sagittal_hip_moment_arm_m,
    sagittal_knee_moment_arm_m,
    sagittal_mtu_length_m,
)

MODEL_HEIGHT_M = 1.70
#: the unit set of the predictive (CasADi) problems: the thesis's 21 units (module docstring)
PREDICTIVE_UNIT_SET = "thesis"
#: the unit set of recorded-motion inverse dynamics: glmax as its three bundles (module docstring)
RECORDED_UNIT_SET = "glmax_bundles"


def parameters_file(unit_set: str = DEFAULT_UNIT_SET) -> Path:
    return DATA_DIR / f"hip_muscles{UNIT_SET_SUFFIXES[unit_set]}.json"


PARAMETERS_FILE = parameters_file()


@dataclass(frozen=True)
class MuscleParameters:
    """Hill-model parameters of one unit (Rajagopal 2016 values, lumped as in the module docstring)."""

    name: str
    max_isometric_force_N: float
    optimal_fiber_length_m: float
    tendon_slack_length_m: float
    pennation_at_optimal_rad: float
    crosses_knee: bool
    opensim_names: tuple[str, ...]


def _load(unit_set: str = DEFAULT_UNIT_SET) -> tuple[tuple[MuscleParameters, ...], float]:
    document = json.loads(parameters_file(unit_set).read_text())
    units = tuple(
        MuscleParameters(
            name=u["name"],
            max_isometric_force_N=u["max_isometric_force_N"],
            optimal_fiber_length_m=u["optimal_fiber_length_m"],
            tendon_slack_length_m=u["tendon_slack_length_m"],
            pennation_at_optimal_rad=u["pennation_at_optimal_rad"],
            crosses_knee=u["crosses_knee"],
            opensim_names=tuple(u["opensim_names"]),
        )
        for u in document["units"]
    )
    return units, float(document["model_mass_kg"])


HIP_MUSCLES, MODEL_MASS_KG = _load()
MUSCLE_NAMES: tuple[str, ...] = tuple(m.name for m in HIP_MUSCLES)
_UNITS: dict[str, tuple[MuscleParameters, ...]] = {DEFAULT_UNIT_SET: HIP_MUSCLES}


def hip_units(unit_set: str = DEFAULT_UNIT_SET) -> tuple[MuscleParameters, ...]:
    """The units of ``unit_set`` (``HIP_MUSCLES`` for the thesis set), in their fit's order."""
    if unit_set not in _UNITS:
        _UNITS[unit_set] = _load(unit_set)[0]
    return _UNITS[unit_set]


def unit_names(unit_set: str = DEFAULT_UNIT_SET) -> tuple[str, ...]:
    return tuple(m.name for m in hip_units(unit_set))


def scaled_muscles(
    height_m: float, mass_kg: float | None = None, unit_set: str = DEFAULT_UNIT_SET
) -> tuple[MuscleParameters, ...]:
    """``unit_set``'s units (default ``HIP_MUSCLES``) scaled to a patient: lengths x height/1.70 m,
    F_max x (mass/75.337 kg)^(2/3).

    ``mass_kg=None`` keeps the model's F_max. Use ``length_scale=height_m / MODEL_HEIGHT_M`` with
    the geometry functions for the matching musculotendon lengths and moment arms.
    """
    if not 1.0 <= height_m <= 2.5:
        raise ValueError(f"height_m must be within 1.0-2.5 m, got {height_m}")
    length_scale = height_m / MODEL_HEIGHT_M
    force_scale = 1.0 if mass_kg is None else (mass_kg / MODEL_MASS_KG) ** (2.0 / 3.0)
    return tuple(
        replace(
            m,
            max_isometric_force_N=m.max_isometric_force_N * force_scale,
            optimal_fiber_length_m=m.optimal_fiber_length_m * length_scale,
            tendon_slack_length_m=m.tendon_slack_length_m * length_scale,
        )
        for m in hip_units(unit_set)
    )


__all__ = [
    "DEFAULT_UNIT_SET",
    "FITTED_RANGE_DEG",
    "HIP_MUSCLES",
    "MODEL_HEIGHT_M",
    "MODEL_MASS_KG",
    "MUSCLE_NAMES",
    "PREDICTIVE_UNIT_SET",
    "RECORDED_UNIT_SET",
    "UNIT_SET_SUFFIXES",
    "HipMuscleGeometry",
    "MuscleParameters",
    "force_direction_on_femur",
    "hip_moment_arms_m",
    "hip_muscle_geometry",
    "hip_units",
    "knee_moment_arms_m",
    "moment_arms_m",
    "mtu_length_m",
    "sagittal_force_direction_on_femur",
    "sagittal_geometry_function",
    "sagittal_hip_moment_arm_m",
    "sagittal_knee_moment_arm_m",
    "sagittal_mtu_length_m",
    "scaled_muscles",
    "unit_names",
]
