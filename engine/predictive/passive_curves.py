"""Per-muscle passive force-length curves of the hip units, as calibrated in the OpenSim model.

The RajagopalLaiUhlrich2023 model carries, for every muscle, a ``FiberForceLengthCurve``
calibrated by Uhlrich et al. (2022) to the passive hip and knee moments measured by Silder et al.
(2007): the fibre strain at which passive force starts (``strain_at_zero_force``) and at which it
reaches one isometric force (``strain_at_one_norm_force``). ``engine.muscles.hill`` uses
the generic De Groote (2016) curve for every muscle instead (zero at l~ = 1, one at l~ = 1.6). For
the hamstrings that generic curve starts 14-15 % of l_opt earlier than the calibration, and in a
stoop (hip flexed, knee straight) their passive force then carried the whole hip moment and most
of the hip contact force (docs/validation.md, "Predictive problems").

Here the De Groote exponential shape (kPE = 4) is kept and mapped onto each unit's calibrated
strain range,

    f_p(l~) = (exp(kPE (l~ - 1 - e_zero) / (e_one - e_zero)) - 1) / (exp(kPE) - 1),

so that f_p = 0 at l~ = 1 + e_zero and 1 at l~ = 1 + e_one, as in the model. Lumped units
(glmax = glmax1-3, addmagIsch + addmagDist; see ``engine.muscles``) take the F_max-weighted
mean strains of their bundles.

Deep hip flexion. Uhlrich et al. calibrated these curves to Silder's data between
-15 and 40 deg hip flexion and 0-75 deg knee flexion only; beyond that the model extrapolates.
With the knee straight the hamstrings then give, per leg at 80 deg hip flexion, a passive hip
extension moment of 132 N m in OpenSim 4.6 (105 N m here), where the passive joint moments
measured by Riener & Edrich (1999, J Biomech 32:539-544, ten healthy subjects) give 36 N m
(tools/predictive/opensim_passive_moments.py; docs/validation.md, "Predictive problems"). The three
hamstrings (``BIARTICULAR_HIP_EXTENSORS``) are therefore recalibrated: one shift of both strains,
common to the three, fitted (``calibrate_deep_flexion``) so that the knee-dependent part of the
passive hip moment, M(hip, knee) - M(hip, 90 deg knee), matches Riener & Edrich's on
``CALIBRATION_HIP_DEG`` x ``CALIBRATION_KNEE_DEG``. The other units keep the model's curves.

The table ``hip_passive_curves.json`` is written by running ``python -m
engine.predictive.passive_calibration`` with the model file at hand: the model's strains, then the
deep-flexion shift.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

TABLE_FILE = Path(__file__).with_name("hip_passive_curves.json")
#: The Rajagopal model in the shared data (REPO/../shared/data/...): the offline table writer and its test only.
MODEL_FILE = (Path(__file__).resolve().parents[2].parent / "shared" / "data" / "opensim-models" / "Rajagopal"
              / "RajagopalLaiUhlrich2023.osim")
#: De Groote et al. (2016) shape factor of the passive exponential
SHAPE_FACTOR = 4.0
#: the units recalibrated in deep hip flexion (see the module docstring)
BIARTICULAR_HIP_EXTENSORS = ("semimem", "semiten", "bflh")
#: the calibration grid (deg): hip flexion beyond Silder's 40 deg, the knee from straight to where
#: the hamstrings are slack; the knee-independent part is taken at ``CALIBRATION_REFERENCE_KNEE_DEG``
CALIBRATION_HIP_DEG = (40.0, 50.0, 60.0, 70.0, 80.0, 90.0)
CALIBRATION_KNEE_DEG = (0.0, 15.0, 30.0, 45.0, 60.0)
CALIBRATION_REFERENCE_KNEE_DEG = 90.0
RIENER_EDRICH_SOURCE = ("Riener R, Edrich T (1999) Identification of passive elastic joint moments in the lower "
                        "extremities. J Biomech 32:539-544")


@dataclass(frozen=True)
class PassiveCurve:
    """Fibre strains (l~ - 1) at zero and at one isometric passive force."""

    strain_at_zero_force: float
    strain_at_one_norm_force: float

    def force(self, normalized_fibre_length, exp=math.exp):
        """f_p (dimensionless) for numbers or CasADi symbols (pass ``exp=ca.exp``)."""
        x = (normalized_fibre_length - 1.0 - self.strain_at_zero_force) / (
            self.strain_at_one_norm_force - self.strain_at_zero_force)
        return (exp(SHAPE_FACTOR * x) - 1.0) / (math.exp(SHAPE_FACTOR) - 1.0)

    def slope(self, normalized_fibre_length, exp=math.exp):
        """d f_p / d l~."""
        span = self.strain_at_one_norm_force - self.strain_at_zero_force
        x = (normalized_fibre_length - 1.0 - self.strain_at_zero_force) / span
        return SHAPE_FACTOR / span * exp(SHAPE_FACTOR * x) / (math.exp(SHAPE_FACTOR) - 1.0)


def riener_edrich_hip_moment_Nm(hip_deg: float, knee_deg: float) -> float:
    """Passive hip flexion moment of one leg (N m, flexion +) of all passive structures, Riener &
    Edrich (1999) fit; angles in deg, flexion + (knee flexion +)."""
    return (math.exp(1.4655 - 0.0034 * knee_deg - 0.0750 * hip_deg)
            - math.exp(1.3403 - 0.0226 * knee_deg + 0.0305 * hip_deg) + 8.072)


def riener_edrich_knee_moment_Nm(hip_deg: float, knee_deg: float, ankle_deg: float = 0.0) -> float:
    """Passive knee flexion moment of one leg (N m, flexion +), Riener & Edrich (1999) fit; ankle
    dorsiflexion +."""
    return (math.exp(1.800 + 0.0460 * ankle_deg - 0.0352 * knee_deg + 0.0217 * hip_deg)
            - math.exp(-3.971 + 0.0004 * ankle_deg + 0.0495 * knee_deg - 0.0128 * hip_deg)
            - 4.820 + math.exp(2.220 - 0.150 * knee_deg))


def _shifted(curves: dict[str, PassiveCurve], shift_zero: float, shift_one: float) -> dict[str, PassiveCurve]:
    out = dict(curves)
    for name in BIARTICULAR_HIP_EXTENSORS:
        c = curves[name]
        out[name] = PassiveCurve(c.strain_at_zero_force + shift_zero, c.strain_at_one_norm_force + shift_one)
    return out


def model_passive_curves() -> dict[str, PassiveCurve]:
    """The OpenSim model's curves (the table's ``units``), without the deep-flexion shift."""
    data = json.loads(TABLE_FILE.read_text())
    return {name: PassiveCurve(**values) for name, values in data["units"].items()}


@lru_cache(maxsize=1)
def passive_curves() -> dict[str, PassiveCurve]:
    """The curves the predictive model uses: unit name -> passive curve (the model's, with the
    hamstrings' deep-flexion shift)."""
    deep = json.loads(TABLE_FILE.read_text())["deep_flexion"]
    return _shifted(model_passive_curves(), deep["strain_shift_at_zero_force"], deep["strain_shift_at_one_norm_force"])
