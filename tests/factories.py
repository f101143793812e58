"""Request bodies for tests."""

from __future__ import annotations

import uuid


def patient_body(**overrides) -> dict:
    body = {
        "external_id": f"MRN-{uuid.uuid4().hex[:8]}", "sex": "female", "birth_year": 1955, "height_m": 1.68,
        "mass_kg": 70.0, "operated_side": "right", "standing_pelvic_tilt_deg": 3.0,
        "sitting_pelvic_tilt_deg": -12.0, "lumbar_fusion": False, "hip_pain": True, "knee_pain": False,
        "chair_height_m": 0.45, "notes": "",
    }
    body.update(overrides)
    return body
