"""The quick tier's exclusions name real places: a renamed slow module or folder would otherwise slip
back into ``make test-fast`` unnoticed (tests/conftest.py, ``SLOW_FOLDERS`` and ``SLOW_MODULES``)."""

from __future__ import annotations

from tests.conftest import REPO, SLOW_FOLDERS, SLOW_MODULES


def test_every_slow_folder_and_module_exists():
    tests = REPO / "tests"
    assert all((tests / folder).is_dir() for folder in SLOW_FOLDERS)
    missing = sorted(m for m in SLOW_MODULES if not (tests / m).is_file())
    assert not missing, f"SLOW_MODULES names modules that do not exist: {missing}"
