"""Patients: CRUD, validation naming the field, duplicates, isolation, pagination, atomicity."""

from __future__ import annotations

import uuid

import pytest

from tests.factories import patient_body

URL = "/api/v1/patients"


def count(client, headers) -> int:
    return client.get(URL, headers=headers).json()["count"]


def test_create_read_update_delete(client, tenant):
    created = client.post(URL, json=patient_body(external_id="MRN-1"), headers=tenant.surgeon)
    assert created.status_code == 201, created.text
    patient = created.json()
    assert patient["organisation_id"] == str(tenant.organisation_id)
    assert patient["height_m"] == 1.68
    got = client.get(f"{URL}/{patient['id']}", headers=tenant.surgeon).json()
    assert got == patient
    patched = client.patch(f"{URL}/{patient['id']}", json={"mass_kg": 75.5, "knee_pain": True},
                           headers=tenant.surgeon)
    assert patched.status_code == 200
    assert patched.json()["mass_kg"] == 75.5 and patched.json()["knee_pain"] is True
    assert patched.json()["height_m"] == 1.68  # untouched
    assert client.delete(f"{URL}/{patient['id']}", headers=tenant.surgeon).status_code == 204
    assert client.get(f"{URL}/{patient['id']}", headers=tenant.surgeon).status_code == 404


@pytest.mark.parametrize(("field", "value"), [
    ("height_m", 2.31), ("height_m", 0.99), ("mass_kg", 24.9), ("mass_kg", 251),
    ("standing_pelvic_tilt_deg", 40.5), ("sitting_pelvic_tilt_deg", -41), ("birth_year", 1800),
    ("operated_side", "both"), ("sex", "x"), ("chair_height_m", 1.5), ("external_id", ""),
])
def test_out_of_range_values_are_refused_naming_the_field(client, tenant, field, value):
    before = count(client, tenant.surgeon)
    response = client.post(URL, json=patient_body(**{field: value}), headers=tenant.surgeon)
    assert response.status_code == 422
    assert [field] == [e["loc"][-1] for e in response.json()["detail"]]
    assert count(client, tenant.surgeon) == before


def test_range_limits_are_inclusive(client, tenant):
    body = patient_body(height_m=2.3, mass_kg=25, standing_pelvic_tilt_deg=-40, sitting_pelvic_tilt_deg=40)
    assert client.post(URL, json=body, headers=tenant.surgeon).status_code == 201


def test_bad_patch_changes_nothing(client, tenant):
    patient = client.post(URL, json=patient_body(), headers=tenant.surgeon).json()
    response = client.patch(f"{URL}/{patient['id']}", json={"mass_kg": 80, "height_m": 9},
                            headers=tenant.surgeon)
    assert response.status_code == 422 and response.json()["detail"][0]["loc"] == ["body", "height_m"]
    assert client.get(f"{URL}/{patient['id']}", headers=tenant.surgeon).json()["mass_kg"] == 70.0
    null = client.patch(f"{URL}/{patient['id']}", json={"height_m": None}, headers=tenant.surgeon)
    assert null.status_code == 422 and "height_m" in null.text


def test_duplicate_mrn_is_409_and_stores_nothing(client, tenant, make_tenant):
    client.post(URL, json=patient_body(external_id="DUP-1"), headers=tenant.surgeon)
    before = count(client, tenant.surgeon)
    again = client.post(URL, json=patient_body(external_id="DUP-1"), headers=tenant.surgeon)
    assert again.status_code == 409 and again.json()["loc"] == ["body", "external_id"] and "DUP-1" in again.json()["detail"]
    assert count(client, tenant.surgeon) == before
    other = make_tenant()  # the same MRN is fine in another organisation
    assert client.post(URL, json=patient_body(external_id="DUP-1"), headers=other.surgeon).status_code == 201
    second = client.post(URL, json=patient_body(external_id="DUP-2"), headers=tenant.surgeon).json()
    clash = client.patch(f"{URL}/{second['id']}", json={"external_id": "DUP-1"}, headers=tenant.surgeon)
    assert clash.status_code == 409
    assert client.get(f"{URL}/{second['id']}", headers=tenant.surgeon).json()["external_id"] == "DUP-2"


def test_other_organisations_records_are_invisible(client, tenant, make_tenant):
    mine = client.post(URL, json=patient_body(), headers=tenant.surgeon).json()
    other = make_tenant()
    for method in ("get", "patch", "delete"):
        kwargs = {"json": {"mass_kg": 60}} if method == "patch" else {}
        response = getattr(client, method)(f"{URL}/{mine['id']}", headers=other.surgeon, **kwargs)
        assert response.status_code == 404, method
    assert mine["id"] not in {p["id"] for p in client.get(URL, headers=other.surgeon).json()["data"]}
    assert client.get(f"{URL}/{uuid.uuid4()}", headers=tenant.surgeon).status_code == 404
    assert client.get(f"{URL}/not-a-uuid", headers=tenant.surgeon).status_code == 422


def test_cursor_pagination_and_search(client, tenant):
    ids = [client.post(URL, json=patient_body(notes=f"note {i}"), headers=tenant.surgeon).json()["id"]
           for i in range(5)]
    seen, cursor = [], None
    while True:
        params = {"limit": 2, **({"cursor": cursor} if cursor else {})}
        page = client.get(URL, params=params, headers=tenant.surgeon).json()
        assert page["count"] == 5
        seen += [p["id"] for p in page["data"]]
        cursor = page["next_cursor"]
        if not cursor:
            break
    assert seen == ids[::-1]  # newest first, each exactly once
    found = client.get(URL, params={"q": "note 3"}, headers=tenant.surgeon).json()
    assert [p["id"] for p in found["data"]] == [ids[3]]
    assert client.get(URL, params={"cursor": "garbage!"}, headers=tenant.surgeon).status_code == 422
    assert client.get(URL, params={"limit": 0}, headers=tenant.surgeon).status_code == 422
    # an empty cursor (the spec's pattern allows it; the fuzzer sends it) is the first page, with or
    # without a search
    for params in ({"cursor": ""}, {"cursor": "", "q": "note"}):
        first = client.get(URL, params={"limit": 2, **params}, headers=tenant.surgeon)
        assert first.status_code == 200, first.text
        assert [p["id"] for p in first.json()["data"]] == ids[::-1][:2]


def test_a_listed_patient_is_the_patient_read_by_id(client, tenant):
    """The list is served from rows, not ORM objects: each item is the JSON ``GET /patients/{id}``
    gives, and a page past the last patient (no row to carry the count) still counts them all."""
    from datetime import datetime

    from backend.api.pagination import encode_cursor

    bodies = [patient_body(notes="Zürich\nline two", knee_pain=True, mass_kg=81.25),
              patient_body(chair_height_m=None, birth_year=1990)]
    ids = [client.post(URL, json=body, headers=tenant.surgeon).json()["id"] for body in bodies]
    listed = client.get(URL, headers=tenant.surgeon)
    assert listed.headers["content-type"] == "application/json"
    by_id = {item["id"]: item for item in listed.json()["data"]}
    read = [client.get(f"{URL}/{patient_id}", headers=tenant.surgeon).json() for patient_id in ids]
    assert [by_id[patient_id] for patient_id in ids] == read
    assert [list(by_id[patient_id]) for patient_id in ids] == [list(item) for item in read]  # the same order
    oldest = min(read, key=lambda item: item["created_at"])
    past_the_end = encode_cursor(datetime.fromisoformat(oldest["created_at"]), uuid.UUID(oldest["id"]))
    empty = client.get(URL, params={"cursor": past_the_end}, headers=tenant.surgeon).json()
    assert empty == {"data": [], "count": listed.json()["count"], "next_cursor": None}


def test_unauthenticated_requests_are_refused(client):
    assert client.get(URL).status_code == 401
    assert client.get(URL, headers={"Authorization": "Bearer nonsense"}).status_code == 401


def test_oversized_body_is_413_and_stores_nothing(client, tenant):
    from backend.core.config import get_settings

    before = count(client, tenant.surgeon)
    huge = patient_body(notes="x" * (get_settings().max_body_bytes + 10))
    response = client.post(URL, json=huge, headers=tenant.surgeon)
    assert response.status_code == 413 and "body" in response.json()["detail"]
    assert count(client, tenant.surgeon) == before
