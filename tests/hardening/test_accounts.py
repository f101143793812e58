"""Platform operators, the last administrator, sign-in throttling, token invalidation, security
headers and the webhook target guard."""

from __future__ import annotations

import uuid

URL = "/api/v1"
PASSWORD = "correct-horse-battery"


def _sign_in(client, email, password=PASSWORD):
    return client.post(f"{URL}/auth/token", data={"username": email, "password": password})


def test_platform_operator_is_made_from_the_command_line_only_and_audited(client, tenant, make_tenant):
    import os

    from backend.operators import main

    other = make_tenant()
    email = f"ops-{uuid.uuid4().hex[:6]}@platform.local"
    # the API cannot make one: the flag is not part of any request body (an unknown field is a 422)
    made = client.post(f"{URL}/users", json={"email": "x" + email, "password": "long-enough-pw",
                                              "is_platform_operator": True, "role": "admin"}, headers=tenant.admin)
    assert made.status_code == 422 and made.json()["detail"][0]["loc"][-1] == "is_platform_operator"
    made = client.post(f"{URL}/users", json={"email": "x" + email, "password": "long-enough-pw", "role": "admin"},
                       headers=tenant.admin)
    assert made.status_code == 201 and made.json()["is_platform_operator"] is False
    assert client.post(f"{URL}/organisations", json={"name": "New hospital"}, headers=tenant.admin).status_code == 403
    os.environ["ARTHROPLAN_OPERATOR_PASSWORD"] = "operator-password-1"
    try:
        assert main(["create", email]) == 0
    finally:
        del os.environ["ARTHROPLAN_OPERATOR_PASSWORD"]
    operator = {"Authorization": f"Bearer {_sign_in(client, email, 'operator-password-1').json()['access_token']}"}
    assert client.get(f"{URL}/users/me", headers=operator).json()["is_platform_operator"] is True
    created = client.post(f"{URL}/organisations", json={"name": f"Hospital {uuid.uuid4().hex[:6]}"}, headers=operator)
    assert created.status_code == 201
    users = client.get(f"{URL}/users", params={"organisation_id": str(other.organisation_id)}, headers=operator)
    assert users.status_code == 200 and users.json()["count"] == 2
    organisations = client.get(f"{URL}/organisations", headers=operator).json()["data"]
    assert {str(tenant.organisation_id), str(other.organisation_id)} <= {o["id"] for o in organisations}
    assert [o["id"] for o in client.get(f"{URL}/organisations", headers=tenant.admin).json()["data"]] == [
        str(tenant.organisation_id)]
    audit = client.get(f"{URL}/admin/audit", params={"entity_type": "user"}, headers=operator).json()["data"]
    assert any(e["actor"].startswith("operator-setup") and email in e["detail"] for e in audit)


def test_the_last_active_admin_cannot_demote_or_deactivate_itself(client, tenant):
    me = client.get(f"{URL}/users/me", headers=tenant.admin).json()
    for change in ({"role": "surgeon"}, {"is_active": False}):
        refused = client.patch(f"{URL}/users/{me['id']}", json=change, headers=tenant.admin)
        assert refused.status_code == 409 and "last active administrator" in refused.json()["detail"], change
    second = client.post(f"{URL}/users", json={"email": f"a2-{uuid.uuid4().hex[:6]}@t.local", "password": PASSWORD,
                                               "role": "admin"}, headers=tenant.admin)
    assert second.status_code == 201
    assert client.patch(f"{URL}/users/{me['id']}", json={"role": "surgeon"}, headers=tenant.admin).status_code == 200


def test_password_change_and_deactivation_void_earlier_tokens(client, tenant):
    surgeon = client.get(f"{URL}/users/me", headers=tenant.surgeon).json()
    old = tenant.surgeon
    changed = client.patch(f"{URL}/users/{surgeon['id']}", json={"password": "a-new-password-1"}, headers=tenant.admin)
    assert changed.status_code == 200
    assert client.get(f"{URL}/patients", headers=old).status_code == 401
    fresh = {"Authorization": f"Bearer {_sign_in(client, tenant.surgeon_email, 'a-new-password-1').json()['access_token']}"}
    assert client.get(f"{URL}/patients", headers=fresh).status_code == 200
    assert client.patch(f"{URL}/users/{surgeon['id']}", json={"is_active": False}, headers=tenant.admin).status_code == 200
    assert client.patch(f"{URL}/users/{surgeon['id']}", json={"is_active": True}, headers=tenant.admin).status_code == 200
    assert client.get(f"{URL}/patients", headers=fresh).status_code == 401  # reactivation does not revive it


def test_sign_in_is_throttled_per_account_with_retry_after(client, tenant):
    from backend.core.config import get_settings

    limit = get_settings().sign_in_failures_per_account
    for _ in range(limit):
        assert _sign_in(client, tenant.surgeon_email, "wrong-password").status_code == 401
    blocked = _sign_in(client, tenant.surgeon_email, PASSWORD)  # even the right password waits
    assert blocked.status_code == 429 and int(blocked.headers["Retry-After"]) > 0
    assert "Too many" in blocked.json()["detail"]
    unknown = f"nobody-{uuid.uuid4().hex[:6]}@test.local"  # an unknown account is throttled alike
    for _ in range(limit):
        assert _sign_in(client, unknown, "wrong-password").status_code == 401
    assert _sign_in(client, unknown, "wrong-password").status_code == 429


def test_sign_in_is_throttled_per_client(client, make_tenant):
    from backend.core.config import get_settings

    attempts = get_settings().sign_in_failures_per_client
    statuses = [_sign_in(client, f"spray-{i}-{uuid.uuid4().hex[:4]}@test.local", "x").status_code
                for i in range(attempts + 1)]
    assert statuses[:attempts] == [401] * attempts and statuses[-1] == 429


def test_unknown_and_known_accounts_cost_one_password_check_each(client, tenant, monkeypatch):
    """Equal work, hence equal time (measured in docs/validation.md): one argon2 verification either way."""
    from argon2 import PasswordHasher

    from backend.core import security

    calls = []

    class Counting(PasswordHasher):
        def verify(self, *args):  # noqa: ANN002
            calls.append(1)
            return super().verify(*args)

    monkeypatch.setattr(security, "_hasher", Counting())
    _sign_in(client, tenant.surgeon_email, "wrong-password-1")
    known = len(calls)
    _sign_in(client, f"ghost-{uuid.uuid4().hex[:6]}@test.local", "wrong-password-1")
    assert known == 1 and len(calls) - known == 1


def test_security_headers(client, tenant):
    patients = client.get(f"{URL}/patients", headers=tenant.surgeon)
    for response in (patients, client.get("/"), client.get(f"{URL}/health")):
        assert response.headers["x-content-type-options"] == "nosniff"
        assert response.headers["x-frame-options"] == "DENY"
        assert response.headers["referrer-policy"] == "no-referrer"
        assert "frame-ancestors 'none'" in response.headers["content-security-policy"]
        assert "strict-transport-security" not in response.headers  # plain HTTP here
    assert patients.headers["cache-control"] == "no-store"
    assert "script-src 'self';" in client.get("/").headers["content-security-policy"]
    tls = client.get(f"{URL}/health", headers={"X-Forwarded-Proto": "https"})
    assert tls.headers["strict-transport-security"].startswith("max-age=")


def test_webhook_targets_are_checked_after_resolution(client, tenant, monkeypatch):
    from backend.core.config import get_settings

    for url in ("http://10.0.0.7/hook", "http://169.254.169.254/latest/meta-data", "http://[::ffff:10.0.0.1]/x",
                "http://0.0.0.0:8000/", "http://[::1/hook", "http://[zz]/x"):  # the last two: no URL at all
        refused = client.post(f"{URL}/webhooks", json={"url": url}, headers=tenant.admin)
        assert refused.status_code == 422 and refused.json()["detail"][0]["loc"] == ["body", "url"], url
    allowed = client.post(f"{URL}/webhooks", json={"url": "http://127.0.0.1:9/hook"}, headers=tenant.admin)
    assert allowed.status_code == 201  # loopback is allow-listed in the test settings
    monkeypatch.setenv("ARTHROPLAN_WEBHOOK_ALLOWED_NETWORKS", "")
    get_settings.cache_clear()
    try:
        loopback = client.post(f"{URL}/webhooks", json={"url": "http://localhost:9/hook"}, headers=tenant.admin)
        assert loopback.status_code == 422 and "loopback" in loopback.json()["detail"][0]["msg"]
    finally:
        monkeypatch.undo()
        get_settings.cache_clear()


def test_delivery_rechecks_the_target_and_hides_closed_from_open_ports(client, tenant, monkeypatch):
    import socket

    from backend import webhooks
    from backend.core.config import get_settings
    from backend.db.models import Webhook, WebhookDelivery
    from backend.db.session import session_scope

    closed = socket.socket()
    closed.bind(("127.0.0.1", 0))
    closed_port = closed.getsockname()[1]
    closed.close()
    silent = socket.socket()  # listens, never answers
    silent.bind(("127.0.0.1", 0))
    silent.listen()
    monkeypatch.setattr(webhooks, "TIMEOUT_S", 0.5)
    errors = {}
    with session_scope() as session:
        for name, port in (("closed", closed_port), ("open", silent.getsockname()[1])):
            hook = Webhook(organisation_id=tenant.organisation_id, url=f"http://127.0.0.1:{port}/h", secret="s")
            session.add(hook)
            session.flush()
            delivery = WebhookDelivery(id=uuid.uuid4(), webhook_id=hook.id, event="ping", payload={}, attempts=0,
                                       status="pending")
            session.add(delivery)
            assert webhooks.attempt(session, delivery) is False
            errors[name] = delivery.last_error
        assert errors["closed"] == errors["open"] == webhooks.UNREACHABLE
        monkeypatch.setenv("ARTHROPLAN_WEBHOOK_ALLOWED_NETWORKS", "")
        get_settings.cache_clear()
        try:  # the network is no longer allowed when the delivery runs: refused, not retried
            assert webhooks.attempt(session, delivery) is False
            assert delivery.status == "failed" and delivery.last_error.startswith("target refused")
        finally:
            monkeypatch.undo()
            get_settings.cache_clear()
        session.rollback()
    silent.close()

