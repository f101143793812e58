"""Architecture rules: the engine is a pure library; docker-compose defines the deployment."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
WEB_STACK = ("fastapi", "starlette", "sqlalchemy", "celery", "kombu", "pydantic", "backend", "alembic")


def test_engine_imports_nothing_from_the_web_stack():
    engine = REPO / "engine"
    modules = sorted(
        "engine." + ".".join(p.relative_to(engine).with_suffix("").parts).removesuffix(".__init__")
        for p in engine.rglob("*.py")
    )
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}:\n    importlib.import_module(m.removesuffix('.'))\n"
        f"bad = sorted({{n.split('.')[0] for n in sys.modules}} & set({WEB_STACK!r}))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"the engine imported {out.stdout.strip()}"


def test_compose_defines_the_services_with_healthchecks():
    compose = yaml.safe_load((REPO / "docker-compose.yml").read_text())
    services = compose["services"]
    assert {"postgres", "redis", "api", "worker", "flower"} <= set(services)
    assert services["postgres"]["image"].startswith("postgres:")
    assert services["redis"]["image"].startswith("redis:")
    for name in ("postgres", "redis", "api"):
        assert "healthcheck" in services[name], name
    for name in ("api", "worker"):
        build = services[name]["build"]
        assert (REPO / build["context"] / build["dockerfile"]).is_file(), name
        env = services[name]["environment"]
        assert env["DATABASE_URL"].startswith("postgresql+psycopg://")
        assert env["BROKER_URL"].startswith("redis://")
    assert "backend.db.migrate" in " ".join(services["api"]["command"])  # migrations before serving
    assert "celery" in services["worker"]["command"] and "worker" in services["worker"]["command"]
    assert "container_name" not in services["worker"]  # --scale worker=N needs anonymous containers
    assert "flower" in " ".join(services["flower"]["command"])
    assert services["worker"]["depends_on"]["postgres"]["condition"] == "service_healthy"


def test_cli_entry_point_is_installed():
    exe = Path(sys.executable).parent / "arthroplan"
    out = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "hip" in out.stdout and "predict" in out.stdout


def test_product_code_names_no_tracker_issue():
    """The code says what a thing is for, not which tracker issue asked for it ("issue 22" means nothing
    to a reader of the source; the docs and commit messages carry that history)."""
    import re

    root = Path(__file__).resolve().parents[1]
    pattern = re.compile(r"\bissues? #?\d+", re.IGNORECASE)
    files = [p for folder in ("engine", "worker", "backend", "bench", "tools") for p in (root / folder).rglob("*.py")]
    files += [p for p in (root / "frontend" / "src").rglob("*.ts") if p.name != "schema.d.ts"]
    found = [f"{p.relative_to(root)}:{n}" for p in files
             for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1) if pattern.search(line)]
    assert len(files) > 100 and found == []
