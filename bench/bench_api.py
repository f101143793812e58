"""API throughput: ``GET /api/v1/patients`` (a 50-row page) at concurrency 8 against a real uvicorn,
on the embedded default (SQLite) and, when the server at 127.0.0.1:5432 answers, on PostgreSQL;
with 1 and 2 uvicorn worker processes (``ARTHROPLAN_BENCH_API_WORKERS``, e.g. ``2,3,4``), signed in
with a bearer token (and, on PostgreSQL with 2 workers, with an integration API key).

The load generator runs on the same machine: ``wrk`` (C, one thread, 8 connections; installed with
apt-get when missing and this runs as root, as ``make browser`` installs chromium), or, when it
cannot be had, 8 Python threads with httpx, which cost several ms of CPU per request themselves and
so take a core from the server. ``.generator`` says which ran (1 wrk, 0 httpx) and ``.gen_cpu`` its
CPU ms per request.

Besides req/s and p50/p99 latency, each case reports the API processes' CPU time per request
(``.cpu``, user + system of the uvicorn process tree) and the 1-minute load average while it ran
(``.load``): on a shared machine the rate and latencies follow what else runs, the CPU time per
request much less so."""

from __future__ import annotations

import contextlib
import os
import resource
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PG_ADMIN_URL = os.environ.get("ARTHROPLAN_TEST_PG", "postgresql+psycopg://postgres@127.0.0.1:5432/postgres")
CONCURRENCY = 8
DURATION_S = float(os.environ.get("ARTHROPLAN_BENCH_API_S", "8"))
API_WORKERS = [int(n) for n in os.environ.get("ARTHROPLAN_BENCH_API_WORKERS", "1,2").split(",")]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _prepare(env: dict[str, str]) -> tuple[str, str]:
    """Migrate, create an organisation, a surgeon, an API key and 60 patients; return the surgeon's
    e-mail and the key."""
    script = (
        "import uuid\n"
        "from backend.db.migrate import upgrade_head\n"
        "from backend.core.security import hash_password, new_api_key\n"
        "from backend.db.models import ApiKey, Organisation, Patient, Role, User\n"
        "from backend.db.session import session_scope\n"
        "upgrade_head()\n"
        "with session_scope() as s:\n"
        "    o = Organisation(name='Bench ' + uuid.uuid4().hex[:6]); s.add(o); s.flush()\n"
        "    s.add(User(email='bench@bench.local', full_name='', password_hash=hash_password('bench-password'),"
        " role=Role.surgeon, organisation_id=o.id))\n"
        "    s.add_all(Patient(organisation_id=o.id, external_id=f'B-{i}', sex='female', birth_year=1950, height_m=1.7,"
        " mass_kg=70, operated_side='left') for i in range(60))\n"
        "    key, prefix, key_hash = new_api_key()\n"
        "    s.add(ApiKey(name='bench', prefix=prefix, key_hash=key_hash, organisation_id=o.id))\n"
        "print(key)\n"
    )
    done = subprocess.run([sys.executable, "-c", script], cwd=REPO, env=env, check=True, capture_output=True, text=True)
    return "bench@bench.local", done.stdout.strip().splitlines()[-1]


def _tree_cpu_s(pid: int) -> float:
    """User + system CPU time, s, of process ``pid`` and its live descendants (Linux /proc)."""
    tick = os.sysconf("SC_CLK_TCK")
    children: dict[int, list[int]] = {}
    cpu: dict[int, float] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(entry.name))  # fields[1]: ppid
        cpu[int(entry.name)] = (int(fields[11]) + int(fields[12])) / tick  # utime, stime
    total, todo = 0.0, [pid]
    while todo:
        current = todo.pop()
        total += cpu.get(current, 0.0)
        todo += children.get(current, [])
    return total


WRK_REPORT = """
done = function(summary, latency, requests)
  local e = summary.errors
  io.write(string.format("WRK %d %d %d %d %d %d\\n", summary.requests, summary.duration,
    latency:percentile(50), latency:percentile(99), e.status, e.connect + e.read + e.write + e.timeout))
end
"""


def _wrk() -> str | None:
    """``wrk``'s path; installed from Debian when missing and we may (root with apt-get)."""
    if shutil.which("wrk") is None and os.geteuid() == 0 and shutil.which("apt-get"):
        print("installing Debian wrk for the API benchmark", flush=True)
        subprocess.run("apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq wrk",
                       shell=True, check=False, capture_output=True)
    return shutil.which("wrk")


def _load(base: str, headers: dict[str, str]) -> tuple[float, float, float, int, float]:
    """(req/s, p50 ms, p99 ms, requests, the generator's CPU ms per request) of ``DURATION_S`` at
    ``CONCURRENCY``; every response must be 200."""
    wrk = _wrk()
    return _load_wrk(wrk, base, headers) if wrk else _load_httpx(base, headers)


def _load_wrk(wrk: str, base: str, headers: dict[str, str]) -> tuple[float, float, float, int, float]:
    with tempfile.NamedTemporaryFile("w", suffix=".lua", delete=False) as script:
        script.write(WRK_REPORT)
    header_args = [arg for name, value in headers.items() for arg in ("-H", f"{name}: {value}")]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    try:
        done = subprocess.run([wrk, "-t1", f"-c{CONCURRENCY}", f"-d{DURATION_S:g}s", "--timeout", "30s", "-s",
                               script.name, *header_args, f"{base}/api/v1/patients?limit=50"],
                              capture_output=True, text=True, check=True)
    finally:
        os.unlink(script.name)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    line = next(line for line in done.stdout.splitlines() if line.startswith("WRK "))
    requests, duration_us, p50_us, p99_us, bad_status, socket_errors = map(int, line.split()[1:])
    assert bad_status == 0 and socket_errors == 0, done.stdout
    gen_cpu_s = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return requests / (duration_us / 1e6), p50_us / 1000, p99_us / 1000, requests, gen_cpu_s / requests * 1000


def _load_httpx(base: str, headers: dict[str, str]) -> tuple[float, float, float, int, float]:
    import httpx

    latencies: list[float] = []
    lock = threading.Lock()
    stop_at = time.monotonic() + DURATION_S

    def user() -> None:
        mine = []
        with httpx.Client(base_url=base, headers=headers, timeout=30) as client:
            while time.monotonic() < stop_at:
                start = time.perf_counter()
                response = client.get("/api/v1/patients", params={"limit": 50})
                mine.append(time.perf_counter() - start)
                assert response.status_code == 200, response.text
        with lock:
            latencies.extend(mine)

    started, cpu0 = time.monotonic(), time.process_time()
    threads = [threading.Thread(target=user) for _ in range(CONCURRENCY)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    elapsed, gen_cpu_s = time.monotonic() - started, time.process_time() - cpu0
    latencies.sort()
    return (len(latencies) / elapsed, statistics.median(latencies) * 1000,
            latencies[int(0.99 * (len(latencies) - 1))] * 1000, len(latencies), gen_cpu_s / len(latencies) * 1000)


def _measure(name: str, database_url: str, api_workers: int, with_key: bool = False) -> list[tuple[str, float, str]]:
    import httpx

    var = tempfile.mkdtemp(prefix="bench-api-")
    env = {**os.environ, "ARTHROPLAN_VAR_DIR": var, "ARTHROPLAN_ENV": "test", "DATABASE_URL": database_url,
           "ARTHROPLAN_SECRET_KEY": uuid.uuid4().hex}
    email, api_key = _prepare(env)
    port = _free_port()
    server = subprocess.Popen([sys.executable, "-m", "uvicorn", "backend.main:app", "--port", str(port),
                               "--workers", str(api_workers), "--log-level", "warning"], cwd=REPO, env=env)
    base = f"http://127.0.0.1:{port}"
    try:
        for _ in range(200):
            try:
                httpx.get(f"{base}/api/v1/health", timeout=1)
                break
            except httpx.HTTPError:
                time.sleep(0.1)
        token = httpx.post(f"{base}/api/v1/auth/token", data={"username": email, "password": "bench-password"}).json()
        cases = [("", {"Authorization": f"Bearer {token['access_token']}"})]
        if with_key:
            cases.append((".key", {"X-API-Key": api_key}))
        figures = []
        for suffix, headers in cases:
            _load(base, headers)  # warm-up
            cpu0 = _tree_cpu_s(server.pid)
            rate, p50, p99, requests, gen_cpu_ms = _load(base, headers)
            cpu_ms = (_tree_cpu_s(server.pid) - cpu0) / requests * 1000
            label = f"api.patients.list.{name}.w{api_workers}.c{CONCURRENCY}{suffix}"
            figures += [(f"{label}.rate", rate, "req/s"), (f"{label}.p50", p50, "ms"), (f"{label}.p99", p99, "ms"),
                        (f"{label}.cpu", cpu_ms, "ms/req"), (f"{label}.gen_cpu", gen_cpu_ms, "ms/req"),
                        (f"{label}.generator", 1.0 if _wrk() else 0.0, "wrk=1"),
                        (f"{label}.load", os.getloadavg()[0], "load-1min")]
    finally:
        server.terminate()
        server.wait(timeout=20)
    return figures


def _postgres_url() -> str | None:
    try:
        import psycopg

        name = f"arthroplan_bench_{uuid.uuid4().hex[:8]}"
        with psycopg.connect(PG_ADMIN_URL.replace("+psycopg", ""), autocommit=True, connect_timeout=3) as conn:
            conn.execute(f'CREATE DATABASE "{name}"')
        return PG_ADMIN_URL.rsplit("/", 1)[0] + "/" + name
    except Exception:  # noqa: BLE001 - no server: the embedded figures only
        return None


def run() -> list[tuple[str, float, str]]:
    figures = []
    for workers in API_WORKERS:
        figures += _measure("sqlite", f"sqlite:///{tempfile.mkdtemp(prefix='bench-db-')}/a.db", workers)
        pg = _postgres_url()
        if pg:
            try:
                figures += _measure("postgresql", pg, workers, with_key=workers == 2)
            finally:
                _drop(pg)
    return figures


@contextlib.contextmanager
def in_process_database(kind: str, prefix: str) -> Iterator[tuple[str, str]]:
    """For a tool that runs the app in its own process: a fresh database (``sqlite`` or ``postgresql``)
    with ``_prepare``'s data, set in this process's environment; yields (the surgeon's e-mail, the API
    key); afterwards the engine is disposed and a PostgreSQL database dropped."""
    var = tempfile.mkdtemp(prefix=prefix)
    database_url = f"sqlite:///{var}/a.db" if kind == "sqlite" else _postgres_url()
    assert database_url, "PostgreSQL is not answering at 127.0.0.1:5432"
    os.environ.update({"ARTHROPLAN_VAR_DIR": var, "ARTHROPLAN_ENV": "test", "DATABASE_URL": database_url,
                       "ARTHROPLAN_SECRET_KEY": uuid.uuid4().hex})
    try:
        yield _prepare(dict(os.environ))
    finally:
        if kind != "sqlite":
            session_module = sys.modules.get("backend.db.session")
            if session_module is not None:
                session_module.get_engine().dispose()
            _drop(database_url)


def _drop(url: str) -> None:
    import psycopg

    with psycopg.connect(PG_ADMIN_URL.replace("+psycopg", ""), autocommit=True) as conn:
        conn.execute(f'DROP DATABASE IF EXISTS "{url.rsplit("/", 1)[1]}" WITH (FORCE)')


if __name__ == "__main__":
    for name, value, unit in run():
        print(f"BENCH {name} {value:.4g} {unit}")
