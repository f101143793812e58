"""Knee job kinds at submission: 422s naming the field, defaults from the patient profile, the
Table 5.3 presets. These tests publish to the real broker but run no worker (tests/integration)."""

from __future__ import annotations

import uuid

import pytest

from tests.factories import patient_body

URL = "/api/v1/jobs"
KNEE_KINDS = ("knee_evaluation", "knee_sensitivity", "knee_placement")


def _post(client, tenant, kind, parameters, patient_id=None):
    body = {"kind": kind, "parameters": parameters}
    if patient_id:
        body["patient_id"] = patient_id
    return client.post(URL, json=body, headers=tenant.surgeon)


def _loc(response):
    assert response.status_code == 422, response.text
    return response.json()["detail"][0]["loc"]


def test_knee_kinds_are_listed_on_the_simulations_queue_with_units_in_their_schemas(client, tenant):
    kinds = {k["name"]: k for k in client.get(f"{URL}/kinds", headers=tenant.surgeon).json()}
    for name in KNEE_KINDS:
        assert kinds[name]["queue"] == "simulations"
        properties = kinds[name]["parameters_schema"]["properties"]
        assert {"height_m", "mass_kg", "age_years", "conditions", "ligaments", "knee_implant_id"} <= set(properties)
    assert {"targets", "preset", "weights", "bounds_mm", "bounds_deg"} <= set(
        kinds["knee_placement"]["parameters_schema"]["properties"])
    assert "fan_out" in kinds["knee_sensitivity"]["result_schema"]["properties"]


@pytest.mark.parametrize("kind", KNEE_KINDS)
def test_a_body_is_needed_from_the_parameters_or_the_patient(client, tenant, kind):
    assert _loc(_post(client, tenant, kind, {})) == ["body", "parameters", "height_m"]
    patient = client.post("/api/v1/patients", json=patient_body(), headers=tenant.surgeon).json()
    created = _post(client, tenant, kind, {}, patient["id"])
    assert created.status_code == 202, created.text
    assert created.json()["queue"] == "simulations"


@pytest.mark.parametrize(("parameters", "loc"), [
    ({"height_m": 2.6, "mass_kg": 70}, ["height_m"]),
    ({"height_m": 1.7, "mass_kg": 70, "age_years": 12}, ["age_years"]),
    ({"height_m": 1.7, "mass_kg": 70, "ligaments": "acl-only"}, ["ligaments"]),
    ({"height_m": 1.7, "mass_kg": 70, "conditions": ["flat-feet"]}, ["conditions", 0]),
    ({"height_m": 1.7, "mass_kg": 70, "placement": {"femoral": {"anterior_mm": 11}}},
     ["placement", "femoral", "anterior_mm"]),
    ({"height_m": 1.7, "mass_kg": 70, "placement": {"tibial": {"varus_deg": 1}}}, ["placement", "tibial", "varus_deg"]),
    ({"height_m": 2.2, "mass_kg": 70, "chair_height_m": 0.32}, ["chair_height_m"]),
    ({"height_m": 1.7, "mass_kg": 70, "knee_implant_id": str(uuid.uuid4())}, ["knee_implant_id"]),
])
def test_knee_evaluation_refusals_name_the_field(client, tenant, parameters, loc):
    assert _loc(_post(client, tenant, "knee_evaluation", parameters)) == ["body", "parameters", *loc]


@pytest.mark.parametrize(("parameters", "loc"), [
    ({"bounds_mm": 0}, ["bounds_mm"]),
    ({"bounds_deg": 20}, ["bounds_deg"]),
    ({"preset": 5}, ["preset"]),
    ({"weights": {"w_LD": -1, "w_LB": 0, "w_VV": 0}}, ["weights", "w_LD"]),
    ({"targets": {"alpha_VV_deg": 30}}, ["targets", "alpha_VV_deg"]),
    ({"max_iterations": 0}, ["max_iterations"]),
])
def test_knee_placement_refusals_name_the_field(client, tenant, parameters, loc):
    body = {"height_m": 1.7, "mass_kg": 70} | parameters
    assert _loc(_post(client, tenant, "knee_placement", body)) == ["body", "parameters", *loc]


def test_preset_and_custom_weights_exclude_each_other(client, tenant):
    both = _post(client, tenant, "knee_placement", {"height_m": 1.7, "mass_kg": 70, "preset": 1,
                                                    "weights": {"w_LD": 1, "w_LB": 0, "w_VV": 0}})
    assert both.status_code == 422 and "preset or weights" in both.text
    zero = _post(client, tenant, "knee_placement", {"height_m": 1.7, "mass_kg": 70,
                                                    "weights": {"w_LD": 0, "w_LB": 0, "w_VV": 0}})
    assert zero.status_code == 422 and "positive" in zero.text


def test_the_patients_age_must_be_usable(client, tenant):
    young = client.post("/api/v1/patients", json=patient_body(birth_year=2020), headers=tenant.surgeon).json()
    assert _loc(_post(client, tenant, "knee_evaluation", {}, young["id"])) == ["body", "parameters", "age_years"]
    assert _post(client, tenant, "knee_evaluation", {"age_years": 30}, young["id"]).status_code == 202


def test_presets_are_the_engines_table_5_3():
    from backend.jobs.kinds.knee_placement import PRESET_WEIGHTS, KneePlacementParameters
    from engine.knee.optimise import PRESETS

    assert PRESET_WEIGHTS == PRESETS
    assert KneePlacementParameters().weight_vector() == PRESETS[4]
    assert KneePlacementParameters(preset=2).weight_vector() == PRESETS[2]


@pytest.mark.parametrize("kind", KNEE_KINDS)
def test_every_engine_ligament_set_is_a_job_parameter_and_the_default_is_the_engines(client, tenant, kind):
    """The API accepts each set ``engine.knee.ligaments.load_ligaments`` loads, stores the one it ran with,
    and the PDF has words for each (no engine name on the page)."""
    from backend.reports import LIGAMENT_SET_WORDS
    from engine.knee.constants import DEFAULT_LIGAMENT_SET, LIGAMENT_SETS

    kinds = {k["name"]: k for k in client.get(f"{URL}/kinds", headers=tenant.surgeon).json()}
    schema = kinds[kind]["parameters_schema"]["properties"]["ligaments"]
    assert schema["enum"] == list(LIGAMENT_SETS) and schema["default"] == DEFAULT_LIGAMENT_SET
    assert "jw_calibrated" in LIGAMENT_SETS and set(LIGAMENT_SET_WORDS) == set(LIGAMENT_SETS)
    assert not any(name in words for words in LIGAMENT_SET_WORDS.values() for name in ("JW", "jw_", "dm"))
    for name in LIGAMENT_SETS:
        created = _post(client, tenant, kind, {"height_m": 1.7, "mass_kg": 70, "ligaments": name})
        assert created.status_code == 202, created.text
        assert created.json()["parameters"]["ligaments"] == name
    default = _post(client, tenant, kind, {"height_m": 1.7, "mass_kg": 70})
    assert default.json()["parameters"]["ligaments"] == DEFAULT_LIGAMENT_SET


def test_placement_parameters_are_the_engines_dofs():
    from backend.jobs.kinds.knee_evaluation import ROTATION_DOFS, TRANSLATION_DOFS, KneePlacement
    from engine.knee import placement as engine
    from engine.knee.placement import DOFS, Placement

    assert (TRANSLATION_DOFS, ROTATION_DOFS) == (engine.TRANSLATION_DOFS, engine.ROTATION_DOFS)

    placement = KneePlacement.model_validate({"femoral": {"anterior_mm": 1.5}, "tibial": {"abduction_deg": -2}})
    engine = Placement(**placement.engine_dict())
    assert set(engine.femoral) == set(DOFS)
    assert engine.femoral["anterior"] == 1.5 and engine.tibial["abduction"] == -2.0


KNEE_FORCES = b"time_s,medial_N,lateral_N\n0.0,400,200\n0.5,900,350\n1.0,500,250\n"


def test_calibration_upload_refusals_name_the_field(client, tenant, make_tenant):
    def patient():
        return client.post("/api/v1/patients", json=patient_body(), headers=tenant.surgeon).json()["id"]

    def upload(purpose, patient_id=None, who=tenant):
        data = {"purpose": purpose} | ({"activity": "sit-to-stand"} if purpose == "knee_forces" else {})
        if patient_id:
            data["patient_id"] = patient_id
        response = client.post("/api/v1/uploads", files={"file": ("k.csv", KNEE_FORCES, "text/csv")}, data=data,
                               headers=who.surgeon)
        assert response.status_code == 201, response.text
        return response.json()["id"]

    mine, other = patient(), patient()
    measured = upload("knee_forces", mine)

    def refused(upload_id, kind="knee_evaluation", patient_id=mine):
        response = _post(client, tenant, kind, {"calibration_upload_id": upload_id}, patient_id)
        return _loc(response)[-1], response.json()["detail"][0]["msg"]

    assert refused(str(uuid.uuid4())) == ("calibration_upload_id", "no upload with this id")
    assert refused(upload("knee_forces", who=make_tenant()))[1] == "no upload with this id"  # another organisation
    loc, msg = refused(upload("general"))
    assert loc == "calibration_upload_id" and "purpose knee_forces" in msg
    loc, msg = refused(measured, patient_id=other)
    assert loc == "calibration_upload_id" and "another patient" in msg
    loc, msg = refused(measured, kind="knee_sensitivity")
    assert loc == "calibration_upload_id" and "loads_job_id" in msg
    assert _loc(_post(client, tenant, "knee_placement", {"calibration_upload_id": measured}, mine))[-1] == \
        "calibration_upload_id"  # not a field of the placement kind
    accepted = _post(client, tenant, "knee_evaluation", {"calibration_upload_id": measured,
                                                         "calibration_max_iterations": 3}, mine)
    assert accepted.status_code == 202, accepted.text
    plan = client.post("/api/v1/plans", json={"patient_id": other, "knee": {"preset": 4,
                                                                             "calibration_upload_id": measured}},
                       headers=tenant.surgeon)
    assert plan.status_code == 422 and plan.json()["detail"][0]["loc"][-1] == "calibration_upload_id", plan.text
    assert _loc(_post(client, tenant, "knee_evaluation", {"calibration_max_iterations": 0}, mine))[-1] == \
        "calibration_max_iterations"
