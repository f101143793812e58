"""Migration 0011: results stored before a field existed get it from the rest of the result, so the
result models can declare those fields as always present. Each kind's old-style result is filled in
with values worked out by hand from it; a result that lacks nothing is left alone; ``alembic upgrade``
rewrites a stored row."""

from __future__ import annotations

import json
import uuid

import pytest

from tests.backfill import backfilled as migration_backfilled


@pytest.fixture(scope="module")
def backfilled():
    return migration_backfilled()


def recorded(grf_source: str, peak_bw: float) -> dict:
    """A ``hip_inverse_dynamics`` result as stored before balance, strengths, seat-off and reactions."""
    return {"source": "walk.mot", "side": "right", "grf_source": grf_source, "muscle_geometry": "fit",
            "summary": {"n_frames": 3, "peak_hip_force_bw": peak_bw, "peak_time_s": 0.1}}


def test_a_recorded_motion_with_plates_gets_no_seat_off_and_its_load_check(backfilled):
    new = backfilled("hip_inverse_dynamics", recorded("measured", 4.5), {})
    assert new["static_optimisation_balance"] == "hip"  # eq. 3.14, the only balance then
    assert new["static_optimisation_strengths"] == "generic"
    assert new["summary"]["seat_off_s"] == new["summary"]["peak_after_seat_off_bw"] == new["seat_off_s"] == []
    assert new["phase"] is None
    assert new["hip_load_check"]["peak_bw"] == 4.5
    assert new["hip_load_check"]["above_measured"] is True  # above 3.90 BW
    assert "4.5 × body weight" in new["hip_load_limitation"]
    assert new["reactions"].startswith("Ground reactions: measured with force plates.")
    assert "chair" not in new["reactions"]  # no seat-off: no chair estimate


def test_an_estimated_recording_keeps_its_unknown_seat_off_null(backfilled):
    new = backfilled("hip_inverse_dynamics", recorded("estimated", 2.0), {})
    assert new["summary"]["seat_off_s"] is None and new["seat_off_s"] is None
    assert new["summary"]["peak_after_seat_off_bw"] is None
    assert new["hip_load_check"]["above_measured"] is False  # inside 1.72–3.90 BW
    assert new["hip_load_limitation"] is None
    assert "measured with force plates" not in new["reactions"]


def test_a_predicted_motion_gets_its_horizon_movement_end_tilts_and_hip_muscles(backfilled):
    from engine.muscles import MUSCLE_NAMES

    old = {"activity": "sit_to_stand", "settling_time_s": 0.7, "peak_hip_contact_force_bw": 3.0,
           "series": {"time_s": [0.0, 0.5, 1.0, 1.5],
                      "joint_angles_deg": {"ankle": [10.0, 8.0, 4.0, 2.0], "knee": [90.0, 60.0, 20.0, 5.0],
                                           "hip": [95.0, 70.0, 25.0, 6.0]},
                      "activations": {"knee_extensor": [0.1] * 4, MUSCLE_NAMES[0]: [0.2] * 4,
                                      MUSCLE_NAMES[1]: [0.3] * 4}}}
    new = backfilled("predictive_simulation", old, {})
    assert new["series_until_s"] == new["simulated_until_s"] == 1.5  # the series ran to the horizon
    assert new["movement_end_s"] == 1.0  # the first node at or after settling (0.7 s)
    assert new["start_hip_flexion_deg"] == 95.0
    assert new["start_pelvic_tilt_deg"] == 10.0 - 90.0 + 95.0
    assert new["end_pelvic_tilt_deg"] == 2.0 - 5.0 + 6.0
    assert new["hip_muscle_count"] == 2
    assert new["hip_load_check"]["peak_bw"] == 3.0 and new["hip_load_check"]["above_measured"] is False
    assert new["hip_load_limitation"] is None


def knee_frame(flexion_deg: float, converged: bool = True, I_LD: float | None = 0.1) -> dict:
    return {"time_s": flexion_deg / 100, "knee_flexion_deg": flexion_deg, "converged": converged,
            "I_LD": I_LD, "I_LB": 0.2, "alpha_VV_deg": 1.0}


def test_a_knee_evaluation_gets_bands_its_whole_movement_and_the_default_geometry(backfilled):
    frames = [knee_frame(10), knee_frame(45, I_LD=None), knee_frame(60), knee_frame(70, converged=False)]
    implant = str(uuid.uuid4())
    new = backfilled("knee_evaluation", {"implant": "DM", "frames": frames}, {"knee_implant_id": implant})
    assert [f["band"] for f in new["frames"]] == ["low", "mid", "mid", "high"]  # 60° is mid: high is > 60°
    assert all(f["in_movement"] for f in new["frames"])  # every frame was used then
    assert new["movement_window_s"] is None
    assert new["solver_converged"] is False  # the 70° frame
    assert new["undefined_frames"] == {"I_LD": [1], "I_LB": []}
    assert new["band_frames"] == {
        "low": {"n_frames": 1, "undefined": {"I_LD": 0, "I_LB": 0, "alpha_VV_deg": 0}},
        "mid": {"n_frames": 2, "undefined": {"I_LD": 1, "I_LB": 0, "alpha_VV_deg": 0}},
        "high": {"n_frames": 0, "undefined": {"I_LD": 0, "I_LB": 0, "alpha_VV_deg": 0}}}  # unconverged: unused
    assert new["implant_geometry"] == {"knee_implant_id": implant, "geometry_source": "default",
                                       "geometry_name": "DM", "files_sha256": None}


def test_a_knee_placement_gets_its_fixed_load_cost_defined_indices_and_bounds_reached(backfilled):
    old = {"implant": "DM", "cost_before": 0.5, "cost_after": 53.25, "converged": True, "bounds_mm": 3.0,
           "bounds_deg": 5.0,
           "displacement": {"femoral": {"anterior": 3.0, "superior": 1.0, "lateral": 0.0, "abduction": -5.0,
                                        "internal": 3.0, "flexion": 0.0},
                            "tibial": {"anterior": 0.0, "superior": -3.0, "lateral": 0.0, "abduction": 0.0,
                                       "internal": 0.0, "flexion": 0.0}},
           "frames_before": [knee_frame(20, I_LD=None)], "frames_after": [knee_frame(20), knee_frame(40)]}
    new = backfilled("knee_placement", old, {})
    assert new["fixed_load_cost_after"] == 53.25  # before re-co-simulation cost_after was that cost
    # J then was the index terms + ‖X‖² (λ = 1): ‖X‖² = 3² + 1² + 5² + 3² + 3² = 53
    assert new["index_cost_before"] == 0.5  # from the reference, X = 0
    assert new["index_cost_after"] == pytest.approx(0.25, abs=1e-12)
    assert new["status"] == "converged" and new["trial_solves_converged"] is True
    assert new["indices_defined"] is True
    assert new["at_bounds"] == [{"component": "femoral", "dof": "anterior", "value": 3.0},
                                {"component": "femoral", "dof": "abduction", "value": -5.0},
                                {"component": "tibial", "dof": "superior", "value": -3.0}]
    assert new["frames_before"][0]["band"] == "low"
    undefined = backfilled("knee_placement", old | {"frames_after": [knee_frame(20, I_LD=None)], "converged": False},
                           {})
    assert undefined["indices_defined"] is False
    assert "status" not in undefined and "trial_solves_converged" not in undefined  # why it failed: not said


def test_a_knee_sensitivity_gets_the_default_geometry(backfilled):
    new = backfilled("knee_sensitivity", {"implant": "DM"}, {})
    assert new["implant_geometry"]["geometry_source"] == "default"
    assert new["implant_geometry"]["knee_implant_id"] is None


@pytest.mark.parametrize("kind, old", [
    ("hip_inverse_dynamics", recorded("measured", 4.5)),
    ("knee_evaluation", {"implant": "DM", "frames": [knee_frame(10)]}),
    ("knee_sensitivity", {"implant": "DM"}),
])
def test_a_result_that_lacks_nothing_is_left_alone(backfilled, kind, old):
    once = backfilled(kind, old, {})
    assert once is not None and backfilled(kind, once, {}) is None


@pytest.fixture
def old_database(tmp_path, monkeypatch):
    """A fresh SQLite database for the migrations: (upgrade to a revision, engine, an organisation id to
    insert once the tables exist)."""
    from alembic import command
    from alembic.config import Config
    from sqlalchemy import create_engine

    from backend.core.config import get_settings
    from backend.db.migrate import ALEMBIC_INI

    url = f"sqlite:///{tmp_path / 'old.db'}"
    monkeypatch.setenv("DATABASE_URL", url)
    get_settings.cache_clear()
    config, engine = Config(str(ALEMBIC_INI)), create_engine(url)
    try:
        yield (lambda revision: command.upgrade(config, revision)), engine, uuid.uuid4().hex
    finally:
        engine.dispose()
        get_settings.cache_clear()


ORGANISATION = "INSERT INTO organisations (id, name, created_at) VALUES (:id, 'o', '2026-12-20')"
#: a finished knee sensitivity job with its stored result (:result, JSON)
SENSITIVITY_JOB = ("INSERT INTO jobs (id, organisation_id, kind, parameters, status, progress, progress_message, "
                   "result, queue, attempts, created_at, updated_at) VALUES (:id, :org, 'knee_sensitivity', '{}', "
                   "'succeeded', 1.0, '', :result, 'default', 1, '2026-12-20', '2026-12-20')")


def test_alembic_upgrade_rewrites_a_stored_result(old_database):
    from sqlalchemy import text

    upgrade, engine, org = old_database
    upgrade("0010")
    job = uuid.uuid4().hex
    with engine.begin() as conn:
        conn.execute(text(ORGANISATION), {"id": org})
        conn.execute(text(SENSITIVITY_JOB), {"id": job, "org": org, "result": json.dumps({"implant": "DM"})})
    upgrade("0011")
    with engine.connect() as conn:
        stored = json.loads(conn.execute(text("SELECT result FROM jobs")).scalar_one())
    assert stored["implant_geometry"]["geometry_name"] == "DM"


def test_a_load_case_stored_without_its_implant_gets_the_default_it_was_co_simulated_with(old_database):
    """Migration 0012: a knee load case written before load cases kept their implant (null) gets DM's
    default geometry, the only one then, and the column is NOT NULL afterwards."""
    from sqlalchemy import exc, text

    from engine.knee.implant import Implant, default_implant

    upgrade, engine, org = old_database
    upgrade("0011")
    job, case = uuid.uuid4().hex, uuid.uuid4().hex
    with engine.begin() as conn:
        conn.execute(text(ORGANISATION), {"id": org})
        conn.execute(text(
            "INSERT INTO jobs (id, organisation_id, kind, parameters, status, progress, progress_message, "
            "queue, attempts, created_at, updated_at) VALUES (:id, :org, 'knee_placement', '{}', "
            "'running', 0.5, '', 'default', 1, '2026-12-20', '2026-12-20')"), {"id": job, "org": org})
        conn.execute(text(
            "INSERT INTO knee_load_cases (id, job_id, organisation_id, loads, ligaments, initial_unknowns, "
            "implant, created_at) VALUES (:id, :job, :org, '{}', 'dm', '{\"values\": []}', NULL, '2026-12-20')"),
            {"id": case, "job": job, "org": org})
    upgrade("0012")
    with engine.connect() as conn:
        stored = json.loads(conn.execute(text("SELECT implant FROM knee_load_cases")).scalar_one())
    with pytest.raises(exc.IntegrityError), engine.begin() as conn:
        conn.execute(text("UPDATE knee_load_cases SET implant = NULL"))
    assert stored == default_implant().to_json_dict()
    assert Implant.from_json_dict(stored).to_json_dict() == stored


def test_an_old_sensitivity_effect_keeps_what_was_said_of_it(old_database):
    """Migration 0013: a sensitivity effect stored with only ``converged`` gets ``solver_converged`` equal
    to it and no undefined frames (the plan then read an unconverged effect as unsolved positions; which
    cause it was is not in the stored result), so the stored result reads under the new model and the plan
    says of it what it said before; an effect that has the fields is left as it is."""
    from sqlalchemy import text

    from backend.jobs.kinds.knee_sensitivity import SensitivityEffect

    upgrade, engine, org = old_database
    upgrade("0012")
    old = {"component": "femoral", "dof": "anterior", "step": 1.0, "band": "low", "d_I_LD": 0.1, "d_I_LB": None,
           "d_alpha_VV_deg": 0.2, "n_frames": 9}
    new = {**old, "band": "mid", "converged": False, "solver_converged": True,
           "undefined_frames": {"I_LD": [], "I_LB": [38]}}
    job = uuid.uuid4().hex
    with engine.begin() as conn:
        conn.execute(text(ORGANISATION), {"id": org})
        conn.execute(text(SENSITIVITY_JOB), {"id": job, "org": org, "result": json.dumps({"converged": False, "effects": [
                {**old, "converged": False}, {**old, "band": "high", "converged": True}, new]})})
    upgrade("0013")
    with engine.connect() as conn:
        effects = json.loads(conn.execute(text("SELECT result FROM jobs")).scalar_one())["effects"]
    assert [(e["solver_converged"], e["undefined_frames"]) for e in effects[:2]] == [
        (False, {"I_LD": [], "I_LB": []}), (True, {"I_LD": [], "I_LB": []})]
    assert effects[2] == new
    for effect in effects:
        SensitivityEffect.model_validate(effect)


def test_an_old_prediction_says_its_join_frames_were_not_kept(old_database):
    """Migration 0014: a prediction stored before the joins' second nodes were kept gets ``join_frames``
    null ("not kept": that value is a decision of the solve, not in the stored result), and the cup
    search reads its frames as before; one that has them is left as it is."""
    from sqlalchemy import text

    from backend.jobs.kinds.cup_optimisation import job_frames_fetcher
    from backend.jobs.kinds.predictive_simulation import PredictiveSimulationResult

    upgrade, engine, org = old_database
    upgrade("0013")
    frames = {"time": [0.0, 0.5], "hip_flexion": [90.0, 10.0], "hip_adduction": [0.0, 0.0],
              "hip_rotation": [0.0, 0.0], "force_x": [1.0, 2.0], "force_y": [-700.0, -800.0], "force_z": [3.0, 4.0]}
    joins = {**{k: v[1:] for k, v in frames.items()}, "force_y": [-1500.0]}
    old, new = uuid.uuid4().hex, uuid.uuid4().hex
    insert = SENSITIVITY_JOB.replace("'knee_sensitivity'", "'predictive_simulation'")
    with engine.begin() as conn:
        conn.execute(text(ORGANISATION), {"id": org})
        conn.execute(text(insert), {"id": old, "org": org, "result": json.dumps({"frames": frames})})
        conn.execute(text(insert), {"id": new, "org": org, "result": json.dumps({"frames": frames,
                                                                                   "join_frames": joins})})
    upgrade("0014")
    with engine.connect() as conn:
        stored = {row[0].replace("-", ""): json.loads(row[1]) for row in conn.execute(text("SELECT id, result FROM jobs"))}
    assert stored[old] == {"frames": frames, "join_frames": None}
    assert stored[new] == {"frames": frames, "join_frames": joins}
    assert PredictiveSimulationResult.model_fields["join_frames"].is_required()  # present in every stored result

    from sqlalchemy.orm import Session

    with Session(engine) as session:
        fetch = job_frames_fetcher(session, uuid.UUID(org))
        assert fetch(uuid.UUID(old)) == frames  # one value per instant, as before
        merged = fetch(uuid.UUID(new))
        assert merged["time"] == [0.0, 0.5, 0.5]  # the join's second node after its first
        assert merged["force_y"] == [-700.0, -800.0, -1500.0]
