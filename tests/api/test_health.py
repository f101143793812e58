"""Health names the failing component with 503."""

from __future__ import annotations

import os

import pytest

from tests.conftest import activate


def test_health_ok(client):
    body = client.get("/api/v1/health").json()
    assert body["status"] == "ok" and body["database"] == "ok" and body["broker"] == "ok"
    assert isinstance(body["workers"], int)


@pytest.mark.parametrize(("variable", "url", "failing", "working"), [
    ("DATABASE_URL", "postgresql+psycopg://nobody@127.0.0.1:1/none", "database", "broker"),
    ("BROKER_URL", "redis://127.0.0.1:1/0", "broker", "database"),
])
def test_health_503_names_the_failing_component(stack, variable, url, failing, working):
    from fastapi.testclient import TestClient

    from backend.core.config import get_settings
    from backend.main import create_app

    activate(stack)
    os.environ[variable] = url
    get_settings.cache_clear()
    try:
        response = TestClient(create_app()).get("/api/v1/health")
    finally:
        activate(stack)
    assert response.status_code == 503
    assert response.json()[failing].startswith("unavailable") and response.json()[working] == "ok"
