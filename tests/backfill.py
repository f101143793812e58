"""Migration 0011's ``backfilled`` (its module's name starts with a digit, so it is loaded from its
file) and ``refilled``: a real result stripped of fields the migration fills, then filled again, for
tests that check the migration gives back what the runner wrote."""

from __future__ import annotations

import copy
import importlib.util
from functools import cache
from pathlib import Path

MIGRATION = Path(__file__).resolve().parents[1] / "backend" / "migrations" / "versions" / "0011_result_backfill.py"


@cache
def backfilled():
    spec = importlib.util.spec_from_file_location("result_backfill_0011", MIGRATION)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.backfilled


def refilled(kind: str, result: dict, dropped: tuple[str, ...], parameters: dict | None = None) -> dict:
    """``result`` without the top-level keys ``dropped``, back-filled by migration 0011."""
    old = {k: copy.deepcopy(v) for k, v in result.items() if k not in dropped}
    return backfilled()(kind, old, parameters or {})
