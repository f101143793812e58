"""knee load cases: the implant the loads were co-simulated with, always stored

Load cases written before they kept their implant (null) were co-simulated with the only geometry there
was then, DM's default (``engine.knee.implant.default_implant``): those rows get its JSON, and the
column becomes NOT NULL, so a reader never has to guess what null meant.

The engine is imported only when a row needs it (it loads numpy and scipy).

Revision ID: 0012
Revises: 0011
"""
import sqlalchemy as sa
from alembic import op

revision = '0012'
down_revision = '0011'
branch_labels = None
depends_on = None


def upgrade() -> None:
    bind = op.get_bind()
    cases = sa.table('knee_load_cases', sa.column('id', sa.Uuid()), sa.column('implant', sa.JSON()))
    if bind.execute(sa.select(sa.func.count()).select_from(cases).where(cases.c.implant.is_(None))).scalar():
        from engine.knee.implant import default_implant

        bind.execute(cases.update().where(cases.c.implant.is_(None)).values(implant=default_implant().to_json_dict()))
    with op.batch_alter_table('knee_load_cases') as batch:
        batch.alter_column('implant', existing_type=sa.JSON(), nullable=False)


def downgrade() -> None:
    with op.batch_alter_table('knee_load_cases') as batch:
        batch.alter_column('implant', existing_type=sa.JSON(), nullable=True)
