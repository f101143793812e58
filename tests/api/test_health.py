"""Health names the failing component with 503."""

from __future__ import annotations

import os

from tests.conftest import activate


def test_health_ok(client):
    body = client.get("/api/v1/health").json()
    assert body["status"] == "ok" and body["database"] == "ok" and body["broker"] == "ok"
    assert isinstance(body["workers"], int)


def test_health_503_names_the_database(stack):
    from fastapi.testclient import TestClient

    from backend.core.config import get_settings
    from backend.main import create_app

    activate(stack)
    os.environ["DATABASE_URL"] = "postgresql+psycopg://nobody@127.0.0.1:1/none"
    get_settings.cache_clear()
    try:
        response = TestClient(create_app()).get("/api/v1/health")
    finally:
        activate(stack)
    assert response.status_code == 503
    assert response.json()["database"].startswith("unavailable") and response.json()["broker"] == "ok"


def test_health_503_names_the_broker(stack):
    from fastapi.testclient import TestClient

    from backend.core.config import get_settings
    from backend.main import create_app

    activate(stack)
    os.environ["BROKER_URL"] = "redis://127.0.0.1:1/0"
    get_settings.cache_clear()
    try:
        response = TestClient(create_app()).get("/api/v1/health")
    finally:
        activate(stack)
    assert response.status_code == 503
    assert response.json()["broker"].startswith("unavailable") and response.json()["database"] == "ok"
