"""``GET /api/v1/reference``: the numbers the UI shows and checks with, from their one source."""

from __future__ import annotations

import json
from pathlib import Path

REFERENCE_JSON = Path(__file__).resolve().parents[2] / "frontend" / "src" / "api" / "reference.json"


def test_the_reference_is_the_engines_and_the_uis(client, tenant):
    from backend.jobs.hip_implant import HIP_DEFAULTS
    from engine.hip.optimise import LEWINNEK_ANTEVERSION_DEG, LEWINNEK_INCLINATION_DEG, TIE_TOLERANCE_DEG
    from engine.knee.indices import BAND_EDGES_DEG
    from engine.knee.optimise import PRESETS
    from engine.predictive.pelvis import TILT_LIMIT_DEG

    assert client.get("/api/v1/reference").status_code == 401
    body = client.get("/api/v1/reference", headers=tenant.surgeon).json()
    assert body == json.loads(REFERENCE_JSON.read_text())
    assert {p["preset"]: (p["w_LD"], p["w_LB"], p["w_VV"]) for p in body["knee_presets"]} == PRESETS
    assert tuple(body["knee_flexion_band_edges_deg"]) == BAND_EDGES_DEG
    assert body["pelvic_tilt_limit_deg"] == TILT_LIMIT_DEG
    ante, incl = body["lewinnek_zone"]["anteversion"], body["lewinnek_zone"]["inclination"]
    assert (ante["centre_deg"], ante["half_width_deg"]) == LEWINNEK_ANTEVERSION_DEG
    assert (incl["centre_deg"], incl["half_width_deg"]) == LEWINNEK_INCLINATION_DEG
    assert body["cup_tie_tolerance_deg"] == TIE_TOLERANCE_DEG
    from engine.knee.ligaments import CALIBRATED_SETS  # the shipped calibrated sets, each a file

    assert body["knee_calibrated_ligament_sets"] == list(CALIBRATED_SETS)
    assert all(path.is_file() for path in CALIBRATED_SETS.values())
    assert body["hip_implant_defaults"] == {k: HIP_DEFAULTS[k] for k in body["hip_implant_defaults"]}
    # the knee model's limitations and the sensitivity note: the PDF's sentences, from their one source
    from backend.reports import KNEE_LIMITATIONS
    from engine.knee import validation_statements

    assert body["knee_limitations"] == validation_statements.limitations() == KNEE_LIMITATIONS
    assert body["knee_sensitivity_note"] == validation_statements.sensitivity_note()
    assert body["knee_sensitivity_note"] in body["knee_limitations"]
    assert f"{validation_statements.PEAK_FORCE_DM_BW:.2f} body weights" in body["knee_limitations"][2]
