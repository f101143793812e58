"""The browser's API client types (frontend/src/api/schema.d.ts) are generated from
openapi/openapi.json by openapi-typescript; they must be regenerated whenever the spec changes."""

from __future__ import annotations

import difflib
import json
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
FRONTEND = REPO_ROOT / "frontend"
SPEC = REPO_ROOT / "openapi" / "openapi.json"
COMMITTED = FRONTEND / "src" / "api" / "schema.d.ts"
REGENERATE = "run `npm --prefix frontend run gen:api` and commit frontend/src/api/schema.d.ts"


def generator_options() -> list[str]:
    """The openapi-typescript options of `npm run gen:api` (package.json is their one source)."""
    script = json.loads((FRONTEND / "package.json").read_text())["scripts"]["gen:api"]
    words = shlex.split(script)
    assert words[0] == "openapi-typescript", script
    options, skip = [], False
    for word in words[1:]:
        if skip:
            skip = False
        elif word in ("-o", "--output"):
            skip = True
        elif word.startswith("-"):
            options.append(word)
        elif options and options[-1].startswith("--") and word in ("true", "false"):
            options.append(word)
    return options


def test_generated_api_client_types_match_the_openapi_spec(tmp_path: Path) -> None:
    if shutil.which("node") is None or shutil.which("npx") is None:
        pytest.skip("node/npx is not installed, so openapi-typescript cannot run")
    assert SPEC.is_file(), "openapi/openapi.json is missing: run `make openapi`"
    assert COMMITTED.is_file(), f"frontend/src/api/schema.d.ts is missing: {REGENERATE}"
    if not (FRONTEND / "node_modules" / ".bin" / "openapi-typescript").exists():
        pytest.fail("frontend/node_modules is not installed: run `make ui` (npm ci) first")

    fresh = tmp_path / "schema.d.ts"
    # --no-install: use exactly the version pinned in package-lock.json, never download one.
    completed = subprocess.run(
        ["npx", "--no-install", "openapi-typescript", str(SPEC), *generator_options(), "-o", str(fresh)],
        check=False,
        cwd=FRONTEND,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert completed.returncode == 0, f"openapi-typescript failed:\n{completed.stdout}\n{completed.stderr}"

    committed_text = COMMITTED.read_text()
    fresh_text = fresh.read_text()
    if committed_text != fresh_text:
        diff = difflib.unified_diff(
            committed_text.splitlines(),
            fresh_text.splitlines(),
            "committed schema.d.ts",
            "from openapi.json",
            lineterm="",
        )
        excerpt = "\n".join(list(diff)[:60])
        pytest.fail(f"frontend/src/api/schema.d.ts is stale: {REGENERATE}\n{excerpt}")
