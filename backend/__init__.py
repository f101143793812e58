"""ArthroPlan API: FastAPI app, SQLAlchemy 2 models, Alembic migrations, schemas, auth."""
