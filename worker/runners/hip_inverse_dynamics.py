"""The ``hip_inverse_dynamics`` job: a recorded motion to per-frame hip angles and contact forces."""

from __future__ import annotations

import json
import re
import tempfile
from pathlib import Path

from backend.jobs.kinds.hip_inverse_dynamics import HipInverseDynamicsParameters, HipInverseDynamicsResult
from worker.runners.context import JobContext


def run(params: HipInverseDynamicsParameters, ctx: JobContext) -> HipInverseDynamicsResult:
    from engine.frames import frames_lists
    from engine.inverse import HipForcesSettings, hip_forces
    from engine.inverse.reactions import reactions_statement
    from engine.predictive.plausibility import HipLoadCheck

    patient = ctx.patient() or {}
    with tempfile.TemporaryDirectory() as tmp:
        paths: dict[str, Path] = {}
        for field in ("motion_upload_id", "grf_mot_upload_id", "grf_xml_upload_id", "model_upload_id"):
            upload_id = getattr(params, field)
            if upload_id is not None:
                filename, content = ctx.read_upload(upload_id)
                path = Path(tmp) / field / Path(filename).name  # original names: the .xml refers to the .mot
                path.parent.mkdir()
                path.write_bytes(content)
                paths[field] = path
        ctx.progress(0.05, "files read", force=True)
        try:
            result = hip_forces(
                paths["motion_upload_id"],
                HipForcesSettings(side=params.side or patient.get("operated_side", "right"), cutoff_hz=params.cutoff_hz),
                grf_mot=paths.get("grf_mot_upload_id"), grf_xml=paths.get("grf_xml_upload_id"),
                model_osim=paths.get("model_upload_id"), height_m=params.height_m or patient.get("height_m"),
                mass_kg=params.mass_kg or patient.get("mass_kg"),
                on_progress=lambda fraction, message="": ctx.progress(0.05 + 0.9 * fraction, message),
            )
        except (ValueError, OSError) as exc:  # name the user's file, not the worker's temporary copy
            raise ValueError(re.sub(re.escape(tmp) + r"/[a-z_]+/", "", str(exc))) from exc
    ctx.add_artifact("frames.csv", "text/csv", result.frames_csv_text().encode())
    ctx.add_artifact("forces.mot", "text/plain", result.mot_text().encode())
    data = json.loads(result.to_json())
    data["frames"] = frames_lists(result.frames_columns())
    # what the surgeon reads beside these forces: which reactions they rest on, and a peak above
    # what instrumented implants measure flagged with its source
    data["reactions"] = reactions_statement(result.grf_source,
                                            chair_estimated=result.grf_source == "measured" and bool(result.seat_off_s))
    check = HipLoadCheck(data["summary"]["peak_hip_force_bw"])
    data["hip_load_check"] = check.to_json()
    data["hip_load_limitation"] = check.limitation("motion", recorded=True)
    return HipInverseDynamicsResult.model_validate(data)
