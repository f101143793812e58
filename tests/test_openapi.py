"""The committed OpenAPI spec and the UI's reference numbers are the app's; operation ids are stable
``tag-name``."""

from __future__ import annotations

import json
from pathlib import Path

from backend.openapi_export import reference_text, spec_text

SPEC = Path(__file__).resolve().parents[1] / "openapi" / "openapi.json"
REFERENCE = Path(__file__).resolve().parents[1] / "frontend" / "src" / "api" / "reference.json"


def test_committed_spec_is_current():
    assert SPEC.read_text() == spec_text(), "openapi/openapi.json is stale: run `make openapi` and commit it"


def test_committed_reference_numbers_are_current():
    """The UI's build reads ``GET /api/v1/reference`` from this file (``frontend/src/api/reference.ts``)."""
    assert REFERENCE.read_text() == reference_text(), (
        "frontend/src/api/reference.json is stale: run `make openapi` and commit it")


def test_operation_ids_are_tag_prefixed_and_unique():
    spec = json.loads(spec_text())
    ids = [op["operationId"] for path in spec["paths"].values() for op in path.values()]
    assert len(ids) == len(set(ids))
    for path in spec["paths"].values():
        for op in path.values():
            assert op["operationId"].startswith(op["tags"][0] + "-")


def test_a_job_body_is_typed_per_kind_from_the_registry():
    """``POST /jobs``'s body is one schema per registered kind, told apart by ``kind``, each with its
    kind's parameters model, so the client and the fuzz see every kind's real parameters."""
    from backend.jobs.kinds import JOB_KINDS

    spec = json.loads(SPEC.read_text())
    schemas = spec["components"]["schemas"]
    body_ref = spec["paths"]["/api/v1/jobs"]["post"]["requestBody"]["content"]["application/json"]["schema"]
    assert body_ref == {"$ref": "#/components/schemas/JobCreate"}  # named, not FastAPI's "Body"
    body = schemas["JobCreate"]
    assert body["title"] == "JobCreate"
    assert body["discriminator"]["propertyName"] == "kind"
    mapping = body["discriminator"]["mapping"]
    assert set(mapping) == set(JOB_KINDS)
    assert sorted(member["$ref"] for member in body["oneOf"]) == sorted(mapping.values())
    for name, kind in JOB_KINDS.items():
        member = schemas[mapping[name].rsplit("/", 1)[1]]
        assert member["properties"]["kind"]["const"] == name and member["required"] == ["kind"]
        assert member["properties"]["parameters"]["$ref"] == f"#/components/schemas/{kind.parameters.__name__}"
        assert member["additionalProperties"] is False
