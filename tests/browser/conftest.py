"""Browser end-to-end fixtures: the real dev server (uvicorn + a Celery worker process on a
throw-away SQLite database) and Debian's chromium driven by Playwright.

Every failing test leaves a screenshot and the page's HTML under ``test-artifacts/browser/``.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.browser.demo import ADMIN_EMAIL, ADMIN_PASSWORD, ARTIFACTS_DIR, REPO_ROOT

FRONTEND_INDEX = REPO_ROOT / "frontend" / "dist" / "index.html"
CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-quic",
    "--no-first-run",
]

#: The dev server migrates, seeds and starts a worker; on a busy 2-core machine that takes a while.
SERVER_START_TIMEOUT_S = 180
#: Playwright's wait for any one element or navigation.
UI_TIMEOUT_MS = 20_000


@dataclass(frozen=True)
class LiveServer:
    base_url: str
    log_path: Path


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _health(base_url: str) -> dict | None:
    try:
        with urllib.request.urlopen(f"{base_url}/api/v1/health", timeout=5) as response:
            return json.loads(response.read())
    except (urllib.error.URLError, OSError, ValueError):
        return None


def _stop_process_group(process: subprocess.Popen) -> None:
    if process.poll() is not None:
        return
    try:
        os.killpg(process.pid, signal.SIGTERM)
        process.wait(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait(timeout=10)
    except ProcessLookupError:
        pass


@pytest.fixture(scope="session")
def live_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """``python -m backend.devserver`` on a free port, ready when a worker has reported in."""
    if not FRONTEND_INDEX.is_file():
        pytest.fail("frontend/dist is not built: run `make ui` first (the browser tests drive the built UI)")
    var_dir = tmp_path_factory.mktemp("arthroplan-var")
    port = _free_port()
    base_url = f"http://127.0.0.1:{port}"
    env = {
        **os.environ,
        "ARTHROPLAN_VAR_DIR": str(var_dir),
        "ARTHROPLAN_ADMIN_EMAIL": ADMIN_EMAIL,
        "ARTHROPLAN_ADMIN_PASSWORD": ADMIN_PASSWORD,
        "PYTHONUNBUFFERED": "1",
    }
    # The embedded defaults (SQLite + file broker under var_dir), whatever the shell or a .env says:
    # an empty value still overrides the .env file and selects the default.
    env.update({"DATABASE_URL": "", "BROKER_URL": "", "ARTHROPLAN_ENV": "development"})
    log_path = var_dir / "devserver.log"
    process = subprocess.Popen(
        [sys.executable, "-m", "backend.devserver", "--host", "127.0.0.1", "--port", str(port)],
        cwd=REPO_ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,  # its own process group, so uvicorn and the worker stop with it
    )

    def copy_output() -> None:
        # The pipe must be drained or the server blocks once it fills; keep it for failure reports.
        assert process.stdout is not None
        with log_path.open("w") as log:
            for line in process.stdout:
                log.write(line)
                log.flush()

    threading.Thread(target=copy_output, daemon=True).start()
    try:
        deadline = time.monotonic() + SERVER_START_TIMEOUT_S
        while time.monotonic() < deadline:
            if process.poll() is not None:
                pytest.fail(f"the dev server exited with status {process.returncode}:\n{_tail(log_path)}")
            health = _health(base_url)
            if health and health.get("workers", 0) >= 1:
                break
            time.sleep(0.5)
        else:
            pytest.fail(f"the dev server was not ready within {SERVER_START_TIMEOUT_S} s:\n{_tail(log_path)}")
        yield LiveServer(base_url=base_url, log_path=log_path)
    finally:
        _stop_process_group(process)
        kept = ARTIFACTS_DIR / "devserver.log"
        if log_path.is_file():
            ARTIFACTS_DIR.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(log_path, kept)


def _tail(path: Path, lines: int = 40) -> str:
    if not path.is_file():
        return "(no output)"
    return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])


@pytest.fixture(scope="session")
def browser_context(tmp_path_factory: pytest.TempPathFactory):
    """One chromium with a fresh profile; each test gets its own tab (and so its own sessionStorage)."""
    if not CHROMIUM.exists():
        pytest.skip("Debian chromium is not installed at /usr/bin/chromium (apt-get install -y chromium)")
    sync_api = pytest.importorskip("playwright.sync_api")
    profile = tmp_path_factory.mktemp("chromium-profile")
    with sync_api.sync_playwright() as playwright:
        context = playwright.chromium.launch_persistent_context(
            str(profile),
            executable_path=str(CHROMIUM),
            args=CHROMIUM_ARGS,
            headless=True,
            viewport={"width": 1280, "height": 800},
            locale="en-GB",
            timezone_id="UTC",
        )
        context.set_default_timeout(UI_TIMEOUT_MS)
        sync_api.expect.set_options(timeout=UI_TIMEOUT_MS)
        try:
            yield context
        finally:
            context.close()


@pytest.fixture
def base_url(live_server: LiveServer) -> str:
    return live_server.base_url


@pytest.fixture
def page_errors() -> list[str]:
    """Uncaught JavaScript errors of the test's tab: a working page has none."""
    return []


@pytest.fixture
def page(browser_context, live_server: LiveServer, page_errors: list[str]):
    """A fresh tab at 1280×800 (its own sessionStorage, so nobody is signed in)."""
    tab = browser_context.new_page()
    tab.set_viewport_size({"width": 1280, "height": 800})
    tab.on("pageerror", lambda error: page_errors.append(str(error)))
    yield tab
    tab.close()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo):
    outcome = yield
    report = outcome.get_result()
    if report.when != "call" or not report.failed:
        return
    tab = getattr(item, "funcargs", {}).get("page")
    if tab is None or tab.is_closed():
        return
    ARTIFACTS_DIR.mkdir(parents=True, exist_ok=True)
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", item.nodeid)[-150:]
    try:
        tab.screenshot(path=str(ARTIFACTS_DIR / f"{stem}.png"), full_page=True)
        (ARTIFACTS_DIR / f"{stem}.html").write_text(tab.content())
    except Exception as exc:  # noqa: BLE001 - a failed capture must not hide the test's own failure
        report.sections.append(("browser artefacts", f"could not capture the page: {exc}"))
    else:
        report.sections.append(("browser artefacts", f"saved {ARTIFACTS_DIR / stem}.png and .html"))
