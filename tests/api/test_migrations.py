"""The Alembic migrations build exactly the schema of the ORM models, on every backend."""

from __future__ import annotations

from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext


def test_migrated_schema_matches_the_models(stack):
    from backend.db.models import Base
    from backend.db.session import get_engine
    from tests.conftest import activate

    activate(stack)
    with get_engine().connect() as connection:
        differences = compare_metadata(MigrationContext.configure(connection), Base.metadata)
    assert differences == []
