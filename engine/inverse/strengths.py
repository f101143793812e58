"""Muscle strengths (maximal isometric forces F_max, N) of the subject's own OpenSim model.

The static optimisation (eqs. 3.13–3.15) normalises every muscle force by its strength, so the
strengths decide how a joint moment is shared and hence the hip contact force (eq. 3.16). The
engine's default geometry (moment arms, pull directions) is the Rajagopal fit of
``engine.muscles`` (a via-point model's own paths replace it, ``muscle_paths.py``); its
default strengths are Rajagopal's (Handsfield et al. 2014 MRI
volumes) scaled by (mass / 75.337 kg)^(2/3). When the caller supplies an ``.osim`` model, its
muscles' ``max_isometric_force`` are subject-model data exactly like its segment inertias,
which the pipeline already uses as they are: a study that brings a (scaled or calibrated) model
brings its strengths, and OpenSim's own static optimisation of that model uses them. This module
reads them and maps them onto the engine's hip units (those of a unit set of ``engine.muscles``;
recorded motions use ``RECORDED_UNIT_SET``) and 15 knee/ankle muscles.

Mapping (one side, ``_r`` or ``_l``):

- Rajagopal-family models (``RajagopalLaiUhlrich2023`` and descendants): each unit's
  ``opensim_names`` (``engine.muscles.HIP_MUSCLES``) and the leg muscles' own names.
- gait2392 / gait2354 family (Delp et al. 1990; Anderson & Pandy 1999 F_max): the table
  ``GAIT2392_UNITS`` below. Bundles are summed like the Rajagopal lumping (glmax 1–3 into
  ``glmax``, or each into ``glmax1``–``glmax3`` of the bundle set; add_long + add_brev into ``addlong``). add_mag1/2/3 are the proximal, middle and
  ischial (distal) adductor magnus bundles. Hip-crossing muscles without a Rajagopal
  counterpart are added to the anatomically nearest unit, so that no strength of the model is
  dropped: pectineus (pubic pecten to the pectineal line, beside adductor brevis) to
  ``addlong``; quadratus femoris and the gemelli (the short external rotators beside
  piriformis) to ``piri``; peroneus tertius (a slip of extensor digitorum longus) to ``edl``.

A model whose muscles do not cover every unit (e.g. a model without muscles) yields ``None``:
the caller keeps the generic strengths. Only F_max is taken: fibre and tendon lengths belong to
the geometry and stay Rajagopal's.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: engine unit → gait2392 muscles (right-side names without the ``_r`` suffix)
GAIT2392_UNITS: dict[str, tuple[str, ...]] = {
    "addmagIsch": ("add_mag3",), "addmagMid": ("add_mag2",), "addmagProx": ("add_mag1",),
    "bflh": ("bifemlh",), "glmax": ("glut_max1", "glut_max2", "glut_max3"),
    "glmax1": ("glut_max1",), "glmax2": ("glut_max2",), "glmax3": ("glut_max3",),
    "glmed1": ("glut_med1",), "glmed2": ("glut_med2",), "glmed3": ("glut_med3",),
    "glmin1": ("glut_min1",), "glmin2": ("glut_min2",), "glmin3": ("glut_min3",),
    "grac": ("grac",), "iliacus": ("iliacus",), "piri": ("peri", "quad_fem", "gem"),
    "psoas": ("psoas",), "recfem": ("rect_fem",), "sart": ("sar",), "tfl": ("tfl",),
    "semimem": ("semimem",), "semiten": ("semiten",), "addlong": ("add_long", "add_brev", "pect"),
    "vasmed": ("vas_med",), "vasint": ("vas_int",), "vaslat": ("vas_lat",), "bfsh": ("bifemsh",),
    "gasmed": ("med_gas",), "gaslat": ("lat_gas",), "soleus": ("soleus",), "tibant": ("tib_ant",),
    "tibpost": ("tib_post",), "perbrev": ("per_brev",), "perlong": ("per_long",),
    "edl": ("ext_dig", "per_tert"), "ehl": ("ext_hal",), "fdl": ("flex_dig",), "fhl": ("flex_hal",),
}  # fmt: skip


@dataclass(frozen=True)
class ModelStrengths:
    """F_max (N) of the hip units of one unit set and the 15 knee/ankle muscles, engine order, from a model."""

    hip_N: np.ndarray  # (units of the set,)
    leg_N: np.ndarray  # (15,)
    family: str  # "rajagopal" or "gait2392"


def read_max_isometric_forces(path: str | Path) -> dict[str, float]:
    """``max_isometric_force`` (N) of every muscle in an ``.osim`` file, by muscle name."""
    from .muscle_paths import read_muscle_paths

    return {name: muscle.max_isometric_force_N for name, muscle in read_muscle_paths(path).items()}


def _family_tables(unit_set: str) -> dict[str, dict[str, tuple[str, ...]]]:
    from engine.muscles import hip_units, leg

    rajagopal = {u.name: tuple(n.removesuffix("_r") for n in u.opensim_names) for u in hip_units(unit_set)}
    rajagopal.update({m.name: (m.name,) for m in leg.leg_muscles()})
    return {"rajagopal": rajagopal, "gait2392": GAIT2392_UNITS}


def model_units(
    forces_by_name: dict[str, float], side: str, unit_set: str = "thesis"
) -> tuple[str, dict[str, tuple[str, ...]]] | None:
    """(family, engine unit → the model's muscle names of side ``"r"``/``"l"``) for the hip units
    of ``unit_set`` then the 15 knee/ankle muscles, or None if the model's muscles miss any unit."""
    from engine.muscles import leg, unit_names

    leg_names = tuple(m.name for m in leg.leg_muscles())
    for family, table in _family_tables(unit_set).items():
        members = {}
        for unit in unit_names(unit_set) + leg_names:
            present = tuple(f"{n}_{side}" for n in table[unit] if f"{n}_{side}" in forces_by_name)
            if not present:
                break
            members[unit] = present
        else:
            return family, members
    return None


def model_strengths(
    forces_by_name: dict[str, float], side: str, unit_set: str = "thesis"
) -> ModelStrengths | None:
    """The model's strengths for side ``"r"``/``"l"`` on ``unit_set``'s hip units, or None if its
    muscles miss any unit."""
    from engine.muscles import unit_names

    found = model_units(forces_by_name, side, unit_set)
    if found is None:
        return None
    family, members = found
    totals = {unit: float(sum(forces_by_name[n] for n in names)) for unit, names in members.items()}
    hip_names = unit_names(unit_set)
    hip = [totals[u] for u in hip_names]
    leg = [totals[u] for u in members if u not in hip_names]
    return ModelStrengths(np.array(hip), np.array(leg), family)


__all__ = ["GAIT2392_UNITS", "ModelStrengths", "model_strengths", "model_units", "read_max_isometric_forces"]
