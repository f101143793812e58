"""``GET /api/v1/reference``: the numbers the UI shows and checks with, each taken from its one
source (the engine's leaf modules, the hip implant defaults), so that no page copies them."""

from __future__ import annotations

from pydantic import BaseModel, Field

from backend.jobs.hip_implant import HIP_DEFAULTS
from backend.jobs.kinds.knee_placement import DEFAULT_PRESET
from engine.hip.grid import LEWINNEK_ANTEVERSION_DEG, LEWINNEK_INCLINATION_DEG, TIE_TOLERANCE_DEG
from engine.knee import validation_statements
from engine.knee.constants import BAND_EDGES_DEG, CALIBRATED_LIGAMENT_SETS, PRESETS
from engine.spinopelvic import PELVIC_TILT_LIMIT_DEG


class KneePreset(BaseModel):
    preset: int = Field(description="Table 5.3's number")
    w_LD: float
    w_LB: float
    w_VV: float


class ZoneRange(BaseModel):
    centre_deg: float
    half_width_deg: float


class LewinnekZone(BaseModel):
    """Lewinnek et al. (1978), radiographic definitions; edges included."""

    anteversion: ZoneRange
    inclination: ZoneRange


class HipImplantDefaults(BaseModel):
    """Thesis Table 3.1 with stem antetorsion 15° (a new hip implant's values)."""

    head_diameter_mm: float
    neck_diameter_mm: float
    cup_opening_deg: float
    neck_shaft_angle_deg: float
    stem_flexion_deg: float
    stem_adduction_deg: float
    stem_antetorsion_deg: float


class Reference(BaseModel):
    knee_presets: list[KneePreset] = Field(
        description="Table 5.3's weightings of the placement cost (eq. 5.16)")
    knee_default_preset: int
    knee_flexion_band_edges_deg: tuple[float, float] = Field(
        description="low < first <= mid <= second < high, degrees of knee flexion")
    knee_calibrated_ligament_sets: list[str] = Field(
        description="The knee ligament sets whose slack lengths were calibrated on another patient's measured "
                    "knee forces (not nominal, not this patient's)")
    pelvic_tilt_limit_deg: float = Field(description="Standing and sitting pelvic tilts, and the cup's tilt "
                                                     "offsets, lie within ± this, deg")
    lewinnek_zone: LewinnekZone
    cup_tie_tolerance_deg: float = Field(description="Objective values within this of the best count as tied")
    hip_implant_defaults: HipImplantDefaults
    knee_limitations: list[str] = Field(
        description="The knee model's limitations with the validation figures behind them, in the surgeon's "
                    "words (the PDF's, each figure checked against the model by a test)")
    knee_sensitivity_note: str = Field(
        description="Where the model's placement sensitivity and the thesis's study disagree (one of "
                    "knee_limitations)")


def reference() -> Reference:
    (ra0, dra), (ri0, dri) = LEWINNEK_ANTEVERSION_DEG, LEWINNEK_INCLINATION_DEG
    return Reference(
        knee_presets=[KneePreset(preset=n, w_LD=w[0], w_LB=w[1], w_VV=w[2]) for n, w in PRESETS.items()],
        knee_default_preset=DEFAULT_PRESET,
        knee_flexion_band_edges_deg=BAND_EDGES_DEG,
        knee_calibrated_ligament_sets=list(CALIBRATED_LIGAMENT_SETS),
        pelvic_tilt_limit_deg=PELVIC_TILT_LIMIT_DEG,
        lewinnek_zone=LewinnekZone(anteversion=ZoneRange(centre_deg=ra0, half_width_deg=dra),
                                   inclination=ZoneRange(centre_deg=ri0, half_width_deg=dri)),
        cup_tie_tolerance_deg=TIE_TOLERANCE_DEG,
        hip_implant_defaults=HipImplantDefaults(
            **{k: HIP_DEFAULTS[k] for k in HipImplantDefaults.model_fields}),
        knee_limitations=validation_statements.limitations(),
        knee_sensitivity_note=validation_statements.sensitivity_note(),
    )
