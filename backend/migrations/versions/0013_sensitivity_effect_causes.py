"""knee sensitivity results: each effect says why it is not converged — positions the 12-DoF solver
could not solve (``solver_converged``) or solved positions where an index is undefined
(``undefined_frames``: a compartment unloaded, one side's ligaments slack)

Effects stored before kept only ``converged``, which meant both, and the plan then read every
unconverged effect as unsolved positions. Which of the two it was is not in the stored result, so an
old effect keeps exactly what was said of it then: ``solver_converged`` = ``converged`` and no
undefined frames.

Revision ID: 0013
Revises: 0012
"""
import sqlalchemy as sa
from alembic import op

revision = '0013'
down_revision = '0012'
branch_labels = None
depends_on = None


def backfilled(result: dict) -> dict | None:
    """``result`` with every effect's causes filled in as described above; None: nothing to fill."""
    effects = result.get('effects')
    if not isinstance(effects, list) or all({'solver_converged', 'undefined_frames'} <= set(e) for e in effects):
        return None
    new = dict(result)
    new['effects'] = [e if {'solver_converged', 'undefined_frames'} <= set(e) else
                      {**e, 'solver_converged': e.get('solver_converged', e['converged']),
                       'undefined_frames': e.get('undefined_frames', {'I_LD': [], 'I_LB': []})}
                      for e in effects]
    return new


def upgrade() -> None:
    bind = op.get_bind()
    jobs = sa.table('jobs', sa.column('id', sa.Uuid()), sa.column('kind', sa.String()), sa.column('result', sa.JSON()))
    query = sa.select(jobs.c.id, jobs.c.result).where(jobs.c.kind == 'knee_sensitivity', jobs.c.result.is_not(None))
    for row in bind.execute(query).mappings().all():
        result = backfilled(row['result'])
        if result is not None:
            bind.execute(jobs.update().where(jobs.c.id == row['id']).values(result=result))


def downgrade() -> None:
    pass  # the added fields restate what ``converged`` said: nothing to take back
