"""A real Celery worker process per backend, shared by the integration tests."""

from __future__ import annotations

import pytest

from tests.conftest import start_worker, stop_worker, wait_for

URL = "/api/v1/jobs"


@pytest.fixture(scope="session")
def worker(stack):
    process = start_worker(stack, f"itest-{stack.name}")
    yield process
    stop_worker(process)


@pytest.fixture
def live(client, worker):
    """A client whose health reports the worker online."""
    try:
        wait_for(lambda: client.get("/api/v1/health").json()["workers"] >= 1, timeout_s=90, what="worker heartbeat")
    except AssertionError:
        raise AssertionError("worker did not come up; its log:\n" + worker.log()[-3000:]) from None
    return client


def job_when(client, headers, job_id, predicate, timeout_s=60, what="job state", interval_s=0.2):
    return wait_for(lambda: (j := client.get(f"{URL}/{job_id}", headers=headers).json()) and predicate(j) and j,
                    timeout_s=timeout_s, interval_s=interval_s, what=what)


