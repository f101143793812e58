"""Idempotency-Key: a retried POST creates nothing twice; keys are per credentials."""

from __future__ import annotations

import uuid

from tests.factories import patient_body


def test_retried_post_returns_the_first_response(client, tenant, make_tenant):
    body = patient_body()
    key = {"Idempotency-Key": str(uuid.uuid4())}
    first = client.post("/api/v1/patients", json=body, headers={**tenant.surgeon, **key})
    second = client.post("/api/v1/patients", json=body, headers={**tenant.surgeon, **key})
    assert first.status_code == second.status_code == 201
    assert first.json() == second.json() and second.headers["idempotent-replayed"] == "true"
    assert client.get("/api/v1/patients", params={"q": body["external_id"]}, headers=tenant.surgeon).json()["count"] == 1
    other = make_tenant()  # the same key under other credentials is a different request
    third = client.post("/api/v1/patients", json=body, headers={**other.surgeon, **key})
    assert third.status_code == 201 and third.json()["id"] != first.json()["id"]


def test_failed_request_frees_the_key_and_reuse_for_another_body_is_refused(client, tenant):
    key = {"Idempotency-Key": str(uuid.uuid4())}
    bad = client.post("/api/v1/patients", json=patient_body(height_m=5), headers={**tenant.surgeon, **key})
    assert bad.status_code == 422
    good_body = patient_body()
    good = client.post("/api/v1/patients", json=good_body, headers={**tenant.surgeon, **key})
    assert good.status_code == 201
    reuse = client.post("/api/v1/patients", json=patient_body(), headers={**tenant.surgeon, **key})
    assert reuse.status_code == 422 and "Idempotency-Key" in reuse.json()["detail"]
    too_long = client.post("/api/v1/patients", json=good_body, headers={**tenant.surgeon, "Idempotency-Key": "k" * 201})
    assert too_long.status_code == 422
