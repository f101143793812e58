"""The patients list on PostgreSQL runs on the event loop: no thread-pool hand-off (each one, with the
GIL shared between the loop and the pool, was where a request could wait for seconds under load), with
the same checks of the signed-in user and the API key on every request."""

from __future__ import annotations

import uuid

import anyio.to_thread
import pytest

from tests.factories import patient_body

URL = "/api/v1/patients"


@pytest.fixture
def thread_hand_offs(monkeypatch):
    """How many functions were handed to the thread pool since the fixture started."""
    calls: list[object] = []
    run_sync = anyio.to_thread.run_sync

    async def counted(func, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003
        calls.append(func)
        return await run_sync(func, *args, **kwargs)

    monkeypatch.setattr(anyio.to_thread, "run_sync", counted)
    return calls


def test_the_list_on_postgresql_hands_nothing_to_the_thread_pool(client, tenant, stack, thread_hand_offs):
    if stack.name != "postgresql":
        pytest.skip("SQLite has no asynchronous driver here: its statements run in the thread pool")
    assert client.post(URL, json=patient_body(external_id="LOOP-1"), headers=tenant.surgeon).status_code == 201
    thread_hand_offs.clear()
    listed = client.get(URL, params={"limit": 1, "q": "LOOP"}, headers=tenant.surgeon)
    assert listed.status_code == 200 and listed.json()["count"] == 1
    assert client.get(URL, params={"cursor": listed.json()["next_cursor"] or ""}, headers=tenant.surgeon).status_code == 200
    assert thread_hand_offs == []


def test_a_keyed_list_is_refused_once_the_key_is_revoked_and_records_its_use(client, tenant):
    from backend.db.models import ApiKey
    from backend.db.session import session_scope

    created = client.post(f"{URL.rsplit('/', 1)[0]}/api-keys", json={"name": "HIS"}, headers=tenant.admin).json()
    headers = {"X-API-Key": created["key"]}
    assert client.post(URL, json=patient_body(external_id="KEY-1"), headers=tenant.surgeon).status_code == 201
    listed = client.get(URL, headers=headers)
    assert listed.status_code == 200 and [p["external_id"] for p in listed.json()["data"]] == ["KEY-1"]
    with session_scope() as session:
        assert session.get(ApiKey, uuid.UUID(created["id"])).last_used_at is not None
    assert client.get(URL, headers={"X-API-Key": created["key"][:-1]}).status_code == 401
    assert client.post(f"{URL.rsplit('/', 1)[0]}/api-keys/{created['id']}/revoke", headers=tenant.admin).status_code == 200
    assert client.get(URL, headers=headers).status_code == 401


def test_a_deactivated_user_is_refused_by_the_list_on_the_next_request(client, tenant):
    me = client.get("/api/v1/users/me", headers=tenant.surgeon).json()
    assert client.get(URL, headers=tenant.surgeon).status_code == 200
    assert client.patch(f"/api/v1/users/{me['id']}", json={"is_active": False}, headers=tenant.admin).status_code == 200
    refused = client.get(URL, headers=tenant.surgeon)
    assert refused.status_code == 401 and refused.headers["www-authenticate"] == "Bearer"


def test_credentials_are_checked_before_the_query_parameters(client, tenant):
    """A refused sign-in is 401 whatever the parameters (as when the check ran in a dependency)."""
    assert client.get(URL, params={"limit": 0}, headers={"X-API-Key": "ap_000000000000_nope"}).status_code == 401
    assert client.get(URL, params={"limit": 0}).status_code == 401
    assert client.get(URL, params={"limit": 0}, headers=tenant.surgeon).status_code == 422


def _drop_the_api_connections() -> int:
    """The database server ends every connection to this database but the one asking (as a restart would)."""
    from sqlalchemy import text

    from backend.db.session import get_engine

    with get_engine().connect() as connection:
        return connection.execute(text("SELECT count(pg_terminate_backend(pid)) FROM pg_stat_activity "
                                       "WHERE datname = current_database() AND pid <> pg_backend_pid()")).scalar()


@pytest.mark.parametrize("credentials, status", [("token", 200), ("key", 200), ("none", 401), ("junk", 401)])
def test_the_list_is_answered_after_the_database_dropped_the_pooled_connections(client, tenant, stack,
                                                                                credentials, status):
    """The read engine's pool does not ping a connection it hands out: the sign-in check's statement finds
    the dead one and the check is run again on a new connection; a 401 that needs no statement pings it."""
    if stack.name != "postgresql":
        pytest.skip("the read engine is PostgreSQL's")
    headers = {"token": tenant.surgeon, "none": {}, "junk": {"Authorization": "Bearer junk"},
               "key": lambda: {"X-API-Key": client.post("/api/v1/api-keys", json={"name": "HIS"},
                                                        headers=tenant.admin).json()["key"]}}[credentials]
    headers = headers() if callable(headers) else headers
    for _ in range(3):
        assert client.get(URL, headers=headers).status_code == status
        assert _drop_the_api_connections() >= 1
        assert client.get(URL, headers=headers).status_code == status


def test_a_refused_bearer_token_is_401_whatever_the_parameters_and_the_page(client, tenant):
    """On PostgreSQL the list's page is the bearer token's check (its statement filters by the signed-in
    user's organisation, active and on the token's version): a page with rows proves the sign-in, one
    without any, a refused sign-in or a 422 is followed by the full check, so the answers are those of a
    check run first."""
    from datetime import UTC, datetime

    from backend.api.pagination import encode_cursor
    from backend.db.models import User
    from backend.db.session import session_scope

    past_the_end = encode_cursor(datetime(2000, 1, 1, tzinfo=UTC), uuid.uuid4())
    empty = client.get(URL, headers=tenant.surgeon)
    assert empty.status_code == 200 and empty.json() == {"data": [], "count": 0, "next_cursor": None}
    assert client.post(URL, json=patient_body(external_id="TOK-1"), headers=tenant.surgeon).status_code == 201
    assert client.get(URL, headers=tenant.surgeon).json()["count"] == 1
    beyond = client.get(URL, params={"cursor": past_the_end}, headers=tenant.surgeon)
    assert beyond.status_code == 200 and beyond.json() == {"data": [], "count": 1, "next_cursor": None}
    assert client.get(URL, params={"q": "nothing-like-it"}, headers=tenant.surgeon).json()["count"] == 0
    assert client.get(URL, params={"cursor": "abc"}, headers=tenant.surgeon).status_code == 422
    assert client.get(URL, params={"limit": 0}, headers=tenant.surgeon).status_code == 422

    cases = [{}, {"limit": 0}, {"cursor": "!!"}, {"cursor": "abc"}, {"cursor": past_the_end}, {"q": "TOK"},
             {"q": "nothing-like-it"}]
    with session_scope() as session:  # a password reset: the token's version is no longer the user's
        user = session.query(User).filter_by(email=tenant.surgeon_email).one()
        user.token_version += 1
    for params in cases:
        refused = client.get(URL, params=params, headers=tenant.surgeon)
        assert refused.status_code == 401 and refused.headers["www-authenticate"] == "Bearer", params
    with session_scope() as session:  # the version back, the user deactivated
        user = session.query(User).filter_by(email=tenant.surgeon_email).one()
        user.token_version -= 1
    assert client.get(URL, headers=tenant.surgeon).status_code == 200
    with session_scope() as session:
        session.query(User).filter_by(email=tenant.surgeon_email).one().is_active = False
    for params in cases:
        assert client.get(URL, params=params, headers=tenant.surgeon).status_code == 401, params
