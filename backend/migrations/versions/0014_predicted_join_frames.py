"""predicted motions: ``join_frames``, each phase join's second node (the later phase's first), which
the frames (one per instant) leave out and the cup optimisation now searches with them

A prediction stored before kept only the join's first value in its frames and series; the second is
not in the stored result (it is a decision of the solve, so only a new solve gives it). An old result
gets ``join_frames`` = null, which the result model defines as "not kept": a cup search of it sees one
hip force per instant, as it did, and can miss the worst instant of the movement (the healthy
sit-to-stand's lift-off: minimum AED at the Lewinnek centre 47.3 instead of 44.1 deg,
docs/validation.md "The cup search over every node"). Re-running the prediction fills it.

Revision ID: 0014
Revises: 0013
"""
import sqlalchemy as sa
from alembic import op

revision = '0014'
down_revision = '0013'
branch_labels = None
depends_on = None


def backfilled(result: dict) -> dict | None:
    """``result`` with ``join_frames`` null (not kept); None: nothing to fill (it has them, or it
    holds no frames: a result of before frames is not the cup's input)."""
    if not isinstance(result, dict) or 'frames' not in result or 'join_frames' in result:
        return None
    return {**result, 'join_frames': None}


def upgrade() -> None:
    bind = op.get_bind()
    jobs = sa.table('jobs', sa.column('id', sa.Uuid()), sa.column('kind', sa.String()), sa.column('result', sa.JSON()))
    query = sa.select(jobs.c.id, jobs.c.result).where(jobs.c.kind == 'predictive_simulation', jobs.c.result.is_not(None))
    for row in bind.execute(query).mappings().all():
        result = backfilled(row['result'])
        if result is not None:
            bind.execute(jobs.update().where(jobs.c.id == row['id']).values(result=result))


def downgrade() -> None:
    pass  # null states that the joins' second nodes were not kept: nothing to take back
