"""knee load cases: the co-simulation's prediction, kept with a knee_evaluation's loads

A knee_placement on a knee_evaluation's stored loads re-co-simulates the sit-to-stand at the
placements it finds (thesis Fig. 5.5's loop on the same predicted motion); without the prediction
stored it re-ran the predictive simulation first. The column holds the engine's ``Solution``,
pickled and compressed by the worker that made it (``worker.runners.knee.jobs.prediction_bytes``);
rows written before, and the fan-out's per-batch rows, have none (null: the prediction is re-run).

Revision ID: 0015
Revises: 0014
"""
import sqlalchemy as sa
from alembic import op

revision = '0015'
down_revision = '0014'
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table('knee_load_cases') as batch:
        batch.add_column(sa.Column('prediction', sa.LargeBinary(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table('knee_load_cases') as batch:
        batch.drop_column('prediction')
