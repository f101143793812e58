"""The API's own cost of ``GET /api/v1/patients?limit=50`` (token, 50 of 60 rows), without HTTP:
``python bench/asgi_cost.py [sqlite|postgresql] [requests]``.

Calls the ASGI app in this process at concurrency 8 on a fresh database (the bench's organisation,
surgeon and 60 patients, ``bench_api._prepare``) and prints the process's CPU time per request, in
20 chunks (min, first quartile, median): on a shared machine the minimum moves least with the load.

Under callgrind it counts instructions instead, which do not depend on the load at all:
``ARTHROPLAN_ASGI_CALLGRIND=1 valgrind --tool=callgrind --instr-atstart=no python bench/asgi_cost.py
postgresql 200``: the instrumentation is switched on (``callgrind_control``) after start-up and 20
warm-up requests, the counters are dumped after the requests, and the dump's ``summary`` divided by the
number of requests is the figure (instructions of this process: the app, SQLAlchemy, psycopg, libpq;
not PostgreSQL's nor the kernel's). A developer tool, not part of ``make bench``."""

from __future__ import annotations

import asyncio
import importlib.util
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("bench_api", HERE / "bench_api.py")
bench_api = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench_api)  # type: ignore[union-attr]

CONCURRENCY = 8
CALLGRIND = os.environ.get("ARTHROPLAN_ASGI_CALLGRIND") == "1"


def _callgrind_control(*options: str) -> None:
    """``callgrind_control`` on this process, blocking: the requests wait while it acts."""
    subprocess.run(["callgrind_control", *options, str(os.getpid())], check=True, capture_output=True)


def main(kind: str, requests: int) -> None:
    with bench_api.in_process_database(kind, "asgi-cost-") as (email, _):
        sys.path.insert(0, str(HERE.parent))
        import uvloop
        from sqlalchemy import select

        from backend.core.security import create_access_token
        from backend.db.models import User
        from backend.db.session import session_scope
        from backend.main import app

        with session_scope() as session:
            user = session.scalar(select(User).where(User.email == email))
            token = create_access_token(str(user.id), user.token_version)
        scope = {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "GET",
                 "scheme": "http", "path": "/api/v1/patients", "raw_path": b"/api/v1/patients", "root_path": "",
                 "query_string": b"limit=50", "client": ("127.0.0.1", 50000), "server": ("127.0.0.1", 8000),
                 "headers": [(b"host", b"127.0.0.1:8000"), (b"authorization", f"Bearer {token}".encode())]}

        async def receive() -> dict:
            return {"type": "http.request", "body": b"", "more_body": False}

        async def one() -> None:
            statuses: list[int] = []

            async def send(message: dict) -> None:
                if message["type"] == "http.response.start":
                    statuses.append(message["status"])

            await app(dict(scope), receive, send)
            assert statuses == [200], statuses

        async def run(n: int) -> None:
            async def user_loop() -> None:
                for _ in range(n // CONCURRENCY):
                    await one()

            await asyncio.gather(*(user_loop() for _ in range(CONCURRENCY)))

        async def measure() -> None:
            for _ in range(100 if not CALLGRIND else 20):
                await one()
            if CALLGRIND:
                _callgrind_control("-i", "on")
                for _ in range(20):
                    await one()
                _callgrind_control("-z")
                await run(requests)
                _callgrind_control("-d")
                print(f"ASGI {kind}: {requests // CONCURRENCY * CONCURRENCY} requests counted "
                      "(instructions: the dump's summary)")
                return
            chunk = max(requests // 20 // CONCURRENCY, 1) * CONCURRENCY
            per_request_ms = []
            for _ in range(20):
                cpu0 = time.process_time()
                await run(chunk)
                per_request_ms.append((time.process_time() - cpu0) / chunk * 1000)
            per_request_ms.sort()
            print(f"ASGI {kind}: CPU ms per request min {per_request_ms[0]:.3f}, p25 {per_request_ms[5]:.3f}, "
                  f"median {per_request_ms[10]:.3f} ({20 * chunk} requests, load {os.getloadavg()[0]:.2f})")

        uvloop.run(measure())


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "postgresql", int(sys.argv[2]) if len(sys.argv) > 2 else 4000)
