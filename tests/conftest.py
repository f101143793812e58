"""Shared fixtures: real databases (SQLite file and the PostgreSQL server), real brokers (the
filesystem transport and the Redis server) and real worker processes. Nothing is mocked.

``ARTHROPLAN_TEST_BACKENDS`` (default ``sqlite,postgresql``) chooses the database backends and
``ARTHROPLAN_TEST_REDIS_DB`` (default 14) the Redis database of the test broker.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

REPO = Path(__file__).resolve().parents[1]
#: the shared validation data (third-party; see each folder's README), beside the repository
SHARED_DATA = REPO.parent / "shared" / "data"
PG_ADMIN_URL = os.environ.get("ARTHROPLAN_TEST_PG", "postgresql+psycopg://postgres@127.0.0.1:5432/postgres")
REDIS_URL = os.environ.get("ARTHROPLAN_TEST_REDIS", "redis://127.0.0.1:6379")
BACKENDS = [b for b in os.environ.get("ARTHROPLAN_TEST_BACKENDS", "sqlite,postgresql").split(",") if b]
# Redis database of the test broker; separate runs on one machine (several work trees) pick different ones.
REDIS_DB = int(os.environ.get("ARTHROPLAN_TEST_REDIS_DB", "14"))


#: the database deadlines of the tests' own API and workers: on a 2-core CI machine running the suite,
#: PostgreSQL once took over 2 s (the product's round-trip deadline) to answer a one-row SELECT, a
#: spurious 503. The tests of the deadlines themselves (tests/hardening/test_outages.py) run with the
#: product's defaults (``PRODUCT_DEADLINES``).
LOADED_MACHINE_DEADLINES = {"ARTHROPLAN_DB_ROUND_TRIP_TIMEOUT_S": "15", "ARTHROPLAN_DB_STATEMENT_TIMEOUT_S": "12",
                            "ARTHROPLAN_DB_POOL_TIMEOUT_S": "15"}


def product_deadlines() -> dict[str, str]:
    """The deadlines' defaults as the product ships them (from the settings' own fields)."""
    from backend.core.config import Settings

    fields = Settings.model_fields
    return {fields[name].validation_alias: str(fields[name].default)
            for name in ("db_round_trip_timeout_s", "db_statement_timeout_s", "db_pool_timeout_s")}


@dataclass
class Stack:
    """One database + broker pair, with the environment that selects it."""

    name: str
    database_url: str
    broker_url: str
    var_dir: Path

    @property
    def env(self) -> dict[str, str]:
        return {"DATABASE_URL": self.database_url, "BROKER_URL": self.broker_url,
                "ARTHROPLAN_VAR_DIR": str(self.var_dir), "ARTHROPLAN_ENV": "test",
                # the tests' webhook receivers listen on loopback
                "ARTHROPLAN_WEBHOOK_ALLOWED_NETWORKS": "127.0.0.0/8,::1/128",
                **LOADED_MACHINE_DEADLINES}


def activate(stack: Stack) -> None:
    """Point this process's settings, engines and Celery publisher at ``stack``."""
    from backend.core.config import get_settings

    os.environ.update(stack.env)
    get_settings.cache_clear()


def _create_pg_database() -> str:
    import psycopg

    name = f"arthroplan_test_{uuid.uuid4().hex[:10]}"
    with psycopg.connect(PG_ADMIN_URL.replace("+psycopg", ""), autocommit=True) as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    return PG_ADMIN_URL.rsplit("/", 1)[0] + "/" + name


def _drop_pg_database(url: str) -> None:
    import psycopg

    from backend.db.session import _engine_for

    _engine_for.cache_clear()  # close pooled connections before dropping
    name = url.rsplit("/", 1)[1]
    with psycopg.connect(PG_ADMIN_URL.replace("+psycopg", ""), autocommit=True) as conn:
        conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


def make_stack(kind: str, tmp: Path, redis_db: int) -> Stack:
    if kind == "sqlite":
        return Stack("sqlite", f"sqlite:///{tmp / 'arthroplan.db'}", "filesystem://", tmp)
    if kind == "postgresql":
        return Stack("postgresql", _create_pg_database(), f"{REDIS_URL}/{redis_db}", tmp)
    raise ValueError(kind)


def flush_redis(url: str) -> None:
    import redis

    redis.Redis.from_url(url).flushdb()


#: fixtures whose tests kill a worker process and wait for the recovery (tests/hardening/test_faults.py)
WORKER_KILLING_FIXTURES = frozenset({"fault_env"})
#: folders of tests/ whose every test is ``slow``: the fault and attack suite (outages, fuzzing, hostile
#: input against real workers) and the jobs end to end through worker processes. With the modules below
#: they took 640 of the 840 s the quick tier (``make test-fast``) spent on 2026-12-25 (load 5).
SLOW_FOLDERS = frozenset({"hardening", "integration"})
#: modules of numerical solves (co-simulations, predictive builds, 12-DoF sweeps), subprocesses (the CLI,
#: the implant fit's child) and real-data pipelines, each 7–56 s in that run
SLOW_MODULES = frozenset({
    "engine/knee/test_knee_placement_directions.py", "engine/knee/test_cosimulation.py",
    "engine/knee/test_gait_validation.py", "engine/knee/test_knee_calibration.py", "engine/knee/test_knee_cost.py",
    "engine/knee/test_knee_optimise_batch.py", "engine/predictive/test_predict_shared_build.py",
    "engine/predictive/test_predict_chair_friction.py", "engine/inverse/test_plates_knee.py",
    "engine/hip/test_hip_cli.py", "engine/hip/test_hip_worst_frame.py", "api/test_knee_implant_stl.py",
})


@pytest.hookimpl(tryfirst=True)  # before ``-m`` deselects: a marker added later selects nothing
def pytest_collection_modifyitems(config, items) -> None:
    """Tier markers known at collection: a test on the ``postgresql`` stack needs the PostgreSQL
    server and Redis (its broker); a test that kills a worker, or in ``SLOW_FOLDERS`` /
    ``SLOW_MODULES``, is ``slow``."""
    for item in items:
        callspec = getattr(item, "callspec", None)
        if callspec is not None and callspec.params.get("stack") == "postgresql":
            item.add_marker(pytest.mark.postgres)
            item.add_marker(pytest.mark.redis)
        if WORKER_KILLING_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)
        where = Path(item.path).resolve().relative_to(REPO / "tests")
        if where.parts[0] in SLOW_FOLDERS or where.as_posix() in SLOW_MODULES:
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session", params=BACKENDS)
def stack(request, tmp_path_factory) -> Iterator[Stack]:
    """A migrated database and its broker, once per backend for the whole session."""
    kind = request.param
    s = make_stack(kind, tmp_path_factory.mktemp(f"stack-{kind}"), redis_db=REDIS_DB)
    if s.broker_url.startswith("redis"):
        flush_redis(s.broker_url)
    activate(s)
    from backend.db.migrate import upgrade_head

    upgrade_head()
    yield s
    if kind == "postgresql":
        flush_redis(s.broker_url)
        _drop_pg_database(s.database_url)


@dataclass
class WorkerProcess:
    proc: subprocess.Popen
    log_path: Path

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")


def start_worker(stack: Stack, name: str, queues: str = "default,simulations,webhooks", concurrency: int = 1,
                 env: dict[str, str] | None = None, pool: str = "prefork") -> WorkerProcess:
    """A Celery worker process on ``stack`` (by default one that also delivers webhooks); ``env``
    overrides the stack's settings (e.g. its DATABASE_URL); ``pool="threads"`` as the webhook worker runs."""
    log_path = stack.var_dir / f"{name}.log"
    env = {**os.environ, **stack.env, "ARTHROPLAN_WEBHOOK_BACKOFF_S": "0.5", **(env or {})}
    proc = subprocess.Popen(
        [sys.executable, "-m", "celery", "-A", "worker.celery_app", "worker", "--loglevel", "INFO",
         "-Q", queues, "--pool", pool, "--concurrency", str(concurrency), "-n", f"{name}@%h", "--without-mingle",
         "--without-gossip"],
        cwd=REPO, env=env, stdout=log_path.open("w"), stderr=subprocess.STDOUT, start_new_session=True,
    )
    return WorkerProcess(proc, log_path)


def stop_worker(worker: WorkerProcess) -> None:
    if worker.proc.poll() is None:
        worker.proc.terminate()
        try:
            worker.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(worker.proc.pid, 9)
            worker.proc.wait()


def wait_for(predicate, timeout_s: float = 60, interval_s: float = 0.2, what: str = "condition"):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval_s)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


@pytest.fixture(scope="session")
def shared_data():
    """``shared_data("folder/file")``: the path of a file of ``../shared/data``. A missing file
    FAILS the test (never skips it): a golden test without its data has validated nothing."""

    def path(relative: str) -> Path:
        found = SHARED_DATA / relative
        if not found.exists():
            pytest.fail(f"shared data missing: {found} (the validation data must sit beside the repository "
                        "in ../shared/data; see its README)", pytrace=False)
        return found

    return path


# --- API clients and tenants ------------------------------------------------------------
@pytest.fixture
def client(stack):
    activate(stack)
    from backend.main import create_app

    with TestClient(create_app()) as test_client:
        yield test_client


@dataclass
class Tenant:
    organisation_id: uuid.UUID
    surgeon: dict[str, str]  # auth headers
    admin: dict[str, str]
    surgeon_email: str


#: every test tenant's users sign in with this password
TENANT_PASSWORD = "correct-horse-battery"


@lru_cache(maxsize=1)
def _tenant_password_hash() -> str:
    """TENANT_PASSWORD's argon2id hash, computed once per session: a hash costs as much as a sign-in
    (deliberately), and every API test makes a tenant of two users."""
    from backend.core.security import hash_password

    return hash_password(TENANT_PASSWORD)


def _token(client: TestClient, email: str, password: str) -> dict[str, str]:
    response = client.post("/api/v1/auth/token", data={"username": email, "password": password})
    assert response.status_code == 200, response.text
    return {"Authorization": f"Bearer {response.json()['access_token']}"}


@pytest.fixture
def make_tenant(client):
    """Create an organisation with one surgeon and one admin, directly in the database."""
    from backend.db.models import Organisation, Role, User
    from backend.db.session import session_scope

    def factory() -> Tenant:
        tag = uuid.uuid4().hex[:8]
        password = TENANT_PASSWORD
        with session_scope() as session:
            org = Organisation(name=f"Hospital {tag}")
            session.add(org)
            session.flush()
            for role in (Role.surgeon, Role.admin):
                session.add(User(email=f"{role.value}-{tag}@test.local", full_name=f"{role.value} {tag}",
                                 password_hash=_tenant_password_hash(), role=role, organisation_id=org.id))
            org_id = org.id
        return Tenant(org_id, _token(client, f"surgeon-{tag}@test.local", password),
                      _token(client, f"admin-{tag}@test.local", password), f"surgeon-{tag}@test.local")

    return factory


@pytest.fixture
def tenant(make_tenant) -> Tenant:
    return make_tenant()
