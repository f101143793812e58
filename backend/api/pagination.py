"""Cursor pagination over (created_at, id), newest first: stable under concurrent inserts."""

from __future__ import annotations

import base64
import json
import uuid
from datetime import datetime
from functools import lru_cache
from typing import Annotated, Any

from fastapi import Query
from sqlalchemy import Select, and_, bindparam, func, or_, select, type_coerce
from sqlalchemy.orm import Session

from backend.api.deps import ReadAccess
from backend.core.errors import FieldError
from backend.db.models import UTCDateTime

Limit = Annotated[int, Query(ge=1, le=200, description="Page size")]
Cursor = Annotated[str | None, Query(max_length=500, pattern=r"^[A-Za-z0-9_-]*$",
                                     description="`next_cursor` of the previous page")]


def encode_cursor(created_at: datetime, row_id: uuid.UUID) -> str:
    raw = json.dumps([created_at.isoformat(), str(row_id)]).encode()
    return base64.urlsafe_b64encode(raw).decode().rstrip("=")


def decode_cursor(cursor: str) -> tuple[datetime, uuid.UUID]:
    try:
        raw = base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4))
        created_at, row_id = json.loads(raw)
        return datetime.fromisoformat(created_at), uuid.UUID(row_id)
    except (ValueError, TypeError) as exc:
        raise FieldError(("query", "cursor"), "not a cursor returned by this API") from exc


def _older_than(model: Any, created_at: Any, row_id: Any):
    """After a cursor, newest first: (created_at, id) below the cursor's."""
    return or_(model.created_at < created_at, and_(model.created_at == created_at, model.id < row_id))


def paginate(session: Session, stmt: Select, model: Any, limit: int, cursor: str | None):
    """Run ``stmt`` (already filtered) one page at a time; returns (rows, count, next_cursor)."""
    count = session.scalar(select(func.count()).select_from(stmt.order_by(None).subquery())) or 0
    if cursor:
        stmt = stmt.where(_older_than(model, *decode_cursor(cursor)))
    rows = list(session.scalars(stmt.order_by(model.created_at.desc(), model.id.desc()).limit(limit + 1)))
    next_cursor = encode_cursor(rows[limit - 1].created_at, rows[limit - 1].id) if len(rows) > limit else None
    return rows[:limit], count, next_cursor


async def paginate_rows(access: ReadAccess, stmt: Select, model: Any, limit: int, cursor: str | None,
                        **params: Any) -> tuple[list[dict], int, str | None]:
    """``paginate`` for a Core ``select`` of columns, returning dicts instead of ORM objects, in one
    statement: the count rides along as an uncorrelated scalar subquery, which the database evaluates
    once (only a page with no rows, a cursor past the end, needs a second statement for the count).

    ``stmt`` is built once (a module constant) with its filter values as ``bindparam``s, given here as
    ``params`` and ``access.scope`` (the organisation's: with an unchecked sign-in, ``stmt`` filters by
    ``SIGNED_IN_ORGANISATION`` and its page checks the sign-in, ``ReadAccess.signed_in``): the page
    statement is then built once per process too, since building a statement and its cache key costs
    more than running it. Runs where ``access`` runs its statements (the event
    loop on PostgreSQL), without the ORM's per-row work."""
    page, counted = _page_statements(stmt, model, bool(cursor), access.connection is not None)
    params = {**params, **access.scope}
    values = {**params, "page_limit": limit + 1}
    if cursor:
        values["after_created_at"], values["after_id"] = decode_cursor(cursor)
    names, result = await access.execute(page, values)
    rows = [dict(zip(names, row)) for row in result]
    await access.signed_in(bool(rows))
    count = rows[0]["page_count"] if rows else (await access.execute(counted, params))[1][0][0]
    for row in rows:
        del row["page_count"]
    next_cursor = encode_cursor(rows[limit - 1]["created_at"], rows[limit - 1]["id"]) if len(rows) > limit else None
    return rows[:limit], count or 0, next_cursor


@lru_cache
def _page_statements(stmt: Select, model: Any, after: bool, zone_kept: bool) -> tuple[Select, Select]:
    """(the page with its count, the count alone) for ``paginate_rows``; ``stmt`` by identity.
    ``zone_kept``: on the read engine (PostgreSQL, whose ``timestamptz`` comes back with its zone) the
    ``UTCDateTime`` columns are read as their bare type: the zone it restores is the one SQLite drops,
    and its processor, called for each timestamp of each row, would return each value unchanged."""
    counted = select(func.count()).select_from(stmt.order_by(None).subquery())
    if zone_kept:
        stmt = stmt.with_only_columns(*(type_coerce(column, column.type.impl).label(column.key)
                                        if isinstance(column.type, UTCDateTime) else column
                                        for column in stmt.selected_columns))
    if after:
        stmt = stmt.where(_older_than(model, bindparam("after_created_at"), bindparam("after_id")))
    page = (stmt.add_columns(counted.scalar_subquery().correlate(None).label("page_count"))
            .order_by(model.created_at.desc(), model.id.desc()).limit(bindparam("page_limit")))
    return page, counted
