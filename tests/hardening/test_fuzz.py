"""schemathesis over the committed spec (``openapi/openapi.json``), signed in as an organisation's
administrator, with a bounded number of examples per operation: no server error, and every response
(status code, content type, headers, body, and a 405 with the path's ``Allow``) conforms to the spec.
``ARTHROPLAN_FUZZ_EXAMPLES`` raises the bound (``make bench`` runs a longer pass);
``ARTHROPLAN_FUZZ_REPORT`` (a file) records every case's status and failed checks there as JSON
lines instead of failing (``bench/bench_fuzz.py`` counts them).

The spec types each job kind's parameters (``POST /jobs`` is a union told apart by ``kind``), so the
fuzz submits valid jobs of every kind, knee and predictive solves included, and plans that queue
them. None of them runs: no worker consumes this stack's queues during the fuzz (the session's
workers are started by tests/integration, after tests/hardening, and by the hardening tests that stop
theirs), every operation's teardown checks that none of its jobs was started, and cancels them,
so a worker started later in the session skips them (a worker claims only queued rows)."""

from __future__ import annotations

import json
import os

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    allow_header_conformance,
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
    unsupported_method,
)

from tests.conftest import REPO

EXAMPLES = int(os.environ.get("ARTHROPLAN_FUZZ_EXAMPLES", "8"))
ALL_CHECKS = os.environ.get("ARTHROPLAN_FUZZ_ALL_CHECKS") == "1"
REPORT = os.environ.get("ARTHROPLAN_FUZZ_REPORT")
schema = schemathesis.openapi.from_dict(json.loads((REPO / "openapi" / "openapi.json").read_text()))
# the credentials are the administrator's token (below); generated API keys would sign every call out
schema.config.generation.update(with_security_parameters=False)


class _CurrentApp:
    """The ASGI app schemathesis calls: the app of the running test's database backend."""

    app = None

    async def __call__(self, scope, receive, send):  # noqa: ANN001
        await self.app(scope, receive, send)


CURRENT = _CurrentApp()
#: what must hold for every generated request: no server error, the response is the documented one,
#: and a method the path does not have is a 405 listing the path's methods in ``Allow``. Not enforced
#: here (their counts are in docs/validation.md): ``positive_data_acceptance`` (a request valid by
#: the schema may still be refused for what a schema cannot say: an opaque cursor, a cross-field
#: rule, an unknown job kind, a host that does not resolve) and ``negative_data_rejection``.
CONTRACT = [not_a_server_error, status_code_conformance, content_type_conformance, response_headers_conformance,
            response_schema_conformance, unsupported_method, allow_header_conformance]
schema.app = CURRENT


@pytest.fixture
def fuzz_jobs_never_run(client, tenant):
    """After one operation's examples: the jobs of the fuzz's organisation were not started by any
    worker, and those still queued (all of them) are cancelled, with their plans. The webhooks the fuzz
    registered go first (with their deliveries): else each cancelled job's ``job.finished`` event
    would queue deliveries to the fuzz's random addresses for the next worker of the webhooks queue
    (seen: a later test's dead letter waited over 120 s behind them)."""
    yield
    from sqlalchemy import delete, select

    from backend.db.models import Job, Webhook, WebhookDelivery
    from backend.db.session import session_scope
    from backend.jobs import state

    with session_scope() as session:
        hooks = select(Webhook.id).where(Webhook.organisation_id == tenant.organisation_id)
        session.execute(delete(WebhookDelivery).where(WebhookDelivery.webhook_id.in_(hooks)))
        session.execute(delete(Webhook).where(Webhook.organisation_id == tenant.organisation_id))
        session.commit()
        jobs = session.scalars(select(Job).where(Job.organisation_id == tenant.organisation_id)).all()
        started = [f"{job.kind} on {job.worker_host}" for job in jobs if job.started_at or job.worker_host]
        state.cancel_and_follow(session, [job for job in jobs if not job.status.terminal], "the fuzz's teardown")
    assert not started, f"a worker ran jobs the fuzz created: {started}"


@schema.parametrize()
@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True,
          database=None)
def test_api_conforms_to_its_spec_under_fuzzing(case, client, tenant, fuzz_jobs_never_run):
    CURRENT.app = client.app
    if REPORT:
        _record(case, tenant.admin)
    elif ALL_CHECKS:  # the report run: every check but the method ones, failures counted by code
        case.call_and_validate(headers=tenant.admin, excluded_checks=[unsupported_method, allow_header_conformance])
    else:
        case.call_and_validate(headers=tenant.admin, checks=CONTRACT)


def _record(case, headers: dict[str, str]) -> None:
    """One case's status and the contract checks it fails, appended to ``REPORT`` (never raises for a
    finding: every case of the pass is counted, none shrunk)."""
    from schemathesis.core.failures import Failure, FailureGroup

    response = case.call(headers=headers)
    failures: list[str] = []
    try:
        case.validate_response(response, checks=CONTRACT, headers=headers)
    except FailureGroup as group:
        failures = [f"{type(f).__name__}: {f.title}" for f in group.exceptions]
    except Failure as failure:
        failures = [f"{type(failure).__name__}: {failure.title}"]
    line = {"operation": case.operation.label, "method": case.method, "status": response.status_code,
            "failures": failures}
    with open(REPORT, "a", encoding="utf-8") as report:
        report.write(json.dumps(line) + "\n")
