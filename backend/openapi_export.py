"""Write the OpenAPI spec of the app (``make openapi``); a test fails when the committed one is stale."""

from __future__ import annotations

import json
import sys
from pathlib import Path


def spec_text() -> str:
    from backend.main import create_app

    return json.dumps(create_app().openapi(), indent=2, sort_keys=True) + "\n"


if __name__ == "__main__":
    target = Path(sys.argv[1] if len(sys.argv) > 1 else "openapi/openapi.json")
    target.write_text(spec_text())
    print(f"wrote {target}")
