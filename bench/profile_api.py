"""Where an API request's time goes: ``python bench/profile_api.py [sqlite|postgresql] [path ...]``.

Runs uvicorn in this process on a fresh database (the bench's organisation, surgeon and 60 patients),
drives ``GET path`` (default ``/api/v1/patients?limit=50``) at concurrency 8 from a separate process
(so the load generator's CPU is not counted), and prints

- the server's CPU time per request (user + system, ms) and SQL statements per request, which do not
  depend on what else the shared machine is doing (raw req/s does);
- the statements of one request;
- a profile of the server's threads (the event loop and the thread pool running the endpoints), each
  timed by its own CPU clock, so time spent waiting for PostgreSQL or for the other processes on the
  shared machine is not counted; with the machine's load average.

A developer tool, not part of ``make bench`` (bench/run.py runs ``bench_*.py`` only).
"""

from __future__ import annotations

import cProfile
import importlib.util
import io
import os
import pstats
import subprocess
import sys
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("bench_api", HERE / "bench_api.py")
bench_api = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench_api)  # type: ignore[union-attr]

DURATION_S = float(os.environ.get("ARTHROPLAN_PROFILE_S", "10"))
#: ``0``: CPU time and statements per request only (cProfile roughly triples the CPU time)
CPROFILE = os.environ.get("ARTHROPLAN_PROFILE_CPROFILE", "1") != "0"
#: ``1``: sign in with the integration API key instead of a bearer token
USE_KEY = os.environ.get("ARTHROPLAN_PROFILE_KEY", "0") == "1"

LOAD_SCRIPT = """
import sys, threading, time, httpx
base, path, header, value, seconds, n = sys.argv[1:5] + [float(sys.argv[5]), int(sys.argv[6])]
count = [0]
lock = threading.Lock()
stop = time.monotonic() + seconds
def user():
    with httpx.Client(base_url=base, headers={header: value}, timeout=30) as c:
        while time.monotonic() < stop:
            r = c.get(path)
            assert r.status_code == 200, r.text
            with lock:
                count[0] += 1
ts = [threading.Thread(target=user) for _ in range(n)]
[t.start() for t in ts]; [t.join() for t in ts]
print(count[0])
"""


PROFILES: list[cProfile.Profile] = []


def _profiled(run):
    """Wrap a thread's ``run`` in a cProfile timed by that thread's CPU clock."""

    def wrapper(*args, **kwargs):
        profile = cProfile.Profile(time.thread_time)
        PROFILES.append(profile)
        profile.enable()
        try:
            return run(*args, **kwargs)
        finally:
            profile.disable()

    return wrapper


def main(kind: str, paths: list[str]) -> None:
    import httpx
    import uvicorn

    with bench_api.in_process_database(kind, "profile-api-") as (email, api_key):
        sys.path.insert(0, str(HERE.parent))
        from sqlalchemy import event

        from backend.db.session import get_engine, get_read_engine
        from backend.main import app

        # the session's engine and, on PostgreSQL, the read-only endpoints' asynchronous one
        engines = [get_engine()] + ([get_read_engine().sync_engine] if get_read_engine() else [])
        statements: list[str] = []
        for engine in engines:
            event.listen(engine, "before_cursor_execute",
                         lambda conn, cursor, statement, *a: statements.append(statement))
        import anyio._backends._asyncio as anyio_asyncio

        if CPROFILE:
            anyio_asyncio.WorkerThread.run = _profiled(anyio_asyncio.WorkerThread.run)
        connects: list[int] = []
        for engine in engines:
            event.listen(engine, "connect", lambda *a: connects.append(1))
        port = bench_api._free_port()
        server = uvicorn.Server(uvicorn.Config(app, port=port, log_level="warning"))
        threading.Thread(target=_profiled(server.run) if CPROFILE else server.run, daemon=True).start()
        base = f"http://127.0.0.1:{port}"
        for _ in range(200):
            try:
                httpx.get(f"{base}/api/v1/health", timeout=1)
                break
            except httpx.HTTPError:
                time.sleep(0.1)
        token = httpx.post(f"{base}/api/v1/auth/token",
                           data={"username": email, "password": "bench-password"}).json()["access_token"]
        headers = {"X-API-Key": api_key} if USE_KEY else {"Authorization": f"Bearer {token}"}
        for path in paths:
            for _ in range(20):  # warm-up
                httpx.get(base + path, headers=headers)
            statements.clear()
            httpx.get(base + path, headers=headers)
            one_request = list(statements)

            statements.clear()
            connects.clear()
            cpu0 = os.times()
            for profile in PROFILES:  # forget the warm-up (the threads are idle now)
                profile.clear()
            done = subprocess.run([sys.executable, "-c", LOAD_SCRIPT, base, path, *next(iter(headers.items())),
                                   str(DURATION_S), "8"],
                                  capture_output=True, text=True, check=True)
            cpu1 = os.times()
            requests = int(done.stdout.strip())
            cpu_s = (cpu1.user - cpu0.user) + (cpu1.system - cpu0.system)
            load = os.getloadavg()
            print(f"== {kind} GET {path}: {requests} requests in {DURATION_S:g} s at concurrency 8, "
                  f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
            print(f"PROFILE cpu_per_request {cpu_s / requests * 1000:.2f} ms")
            print(f"PROFILE sql_per_request {len(statements) / requests:.2f}")
            print(f"PROFILE new_db_connections {len(connects)} (over {requests} requests)")
            print("-- statements of one request:")
            for s in one_request:
                print("   ", " ".join(s.split())[:160])
            if not CPROFILE:
                continue
            out = io.StringIO()
            profiles = [p for p in PROFILES if p.getstats()]  # threads that ran something
            stats = pstats.Stats(profiles[0], stream=out)
            for profile in profiles[1:]:
                stats.add(profile)
            if os.environ.get("ARTHROPLAN_PROFILE_DUMP"):  # for pstats / snakeviz
                stats.dump_stats(os.environ["ARTHROPLAN_PROFILE_DUMP"])
            stats.sort_stats("cumulative").print_stats(45)
            stats.print_callees("run' of '_contextvars")
            stats.sort_stats("tottime").print_stats(20)
            print(f"-- profile (CPU seconds of the server threads over {requests} requests):")
            print(out.getvalue())
        server.should_exit = True
        time.sleep(0.5)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "postgresql", sys.argv[2:] or ["/api/v1/patients?limit=50"])
