"""Request dependencies as ``Annotated`` aliases, so a route's signature says what it needs."""

from __future__ import annotations

import hmac
import uuid
from collections.abc import AsyncIterator, Iterator
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from functools import lru_cache
from typing import Annotated

import psycopg
from fastapi import Depends, HTTPException, Request, status
from fastapi.security import APIKeyHeader, OAuth2PasswordBearer
from fastapi.security.utils import get_authorization_scheme_param
from sqlalchemy import Row, bindparam, select, update
from sqlalchemy.exc import DBAPIError
from sqlalchemy.ext.asyncio import AsyncConnection, AsyncEngine
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from backend.core.security import api_key_prefix, decode_access_token, hash_api_key
from backend.core.throttle import client_address
from backend.db.models import ApiKey, Role, User
from backend.db.session import FRESH_CONNECTION, get_read_engine, new_session, session_scope

#: an API key's ``last_used_at`` is rewritten at most this often: writing it on every request made each
#: read a write, and concurrent requests with one key queued on that row's lock
API_KEY_LAST_USED_RESOLUTION = timedelta(minutes=1)

#: what a bearer token's check reads of the user, in one light query on every request (no ORM object;
#: the statement built once, which costs more than running it); read anew each time, so a deactivated
#: user or a changed token version is refused on the next request in every process
_SIGNED_IN_USER = select(User.id, User.organisation_id, User.role, User.email, User.is_active,
                         User.is_platform_operator, User.token_version).where(User.id == bindparam("user_id"))
_API_KEY = select(ApiKey).where(ApiKey.prefix == bindparam("prefix"))
#: the key check's columns, for ``read_access`` (no ORM object), and its ``last_used_at`` write
_API_KEY_ROW = select(ApiKey.id, ApiKey.prefix, ApiKey.key_hash, ApiKey.revoked_at, ApiKey.organisation_id,
                      ApiKey.last_used_at).where(ApiKey.prefix == bindparam("prefix"))
_KEY_USED = update(ApiKey).where(ApiKey.id == bindparam("key_id")).values(last_used_at=bindparam("used_at"))

def request_client_address(request: Request | None) -> str | None:
    """The client's address: the connection's peer, or what a trusted proxy says it forwarded for
    (``ARTHROPLAN_TRUSTED_PROXIES``, none by default; ``backend.core.throttle.client_address``)."""
    if request is None or request.client is None:
        return None
    return client_address(request.client.host, request.headers.get("x-forwarded-for"))


oauth2_scheme = OAuth2PasswordBearer(tokenUrl="/api/v1/auth/token", auto_error=False)
api_key_scheme = APIKeyHeader(name="X-API-Key", auto_error=False)


def get_session() -> Iterator[Session]:
    """One transaction per request (``session_scope``): committed only when the endpoint returns normally."""
    with session_scope() as session:
        yield session


#: ``scope="function"``: the commit happens before the response is sent, so a client that reads right
#: after a 2xx sees its change (the default scope would commit after the response).
SessionDep = Annotated[Session, Depends(get_session, scope="function")]


@dataclass(frozen=True)
class Principal:
    """Who is calling: a signed-in user or an integration API key, always within one organisation."""

    organisation_id: uuid.UUID
    role: Role
    #: the signed-in user's ``_SIGNED_IN_USER`` columns (or a ``User``); ``CurrentUser`` loads the row
    user: Row | User | None = None
    #: the key's ``ApiKey`` row (or its ``_API_KEY_ROW`` columns)
    api_key: Row | ApiKey | None = None

    @property
    def user_id(self) -> uuid.UUID | None:
        return self.user.id if self.user else None

    @property
    def api_key_id(self) -> uuid.UUID | None:
        return self.api_key.id if self.api_key else None

    @property
    def is_platform_operator(self) -> bool:
        return self.user is not None and self.user.is_platform_operator

    def may_act_in(self, organisation_id: uuid.UUID) -> bool:
        """Own organisation always; another one only as a platform operator."""
        return organisation_id == self.organisation_id or self.is_platform_operator

    @property
    def label(self) -> str:
        return self.user.email if self.user else f"api-key:{self.api_key.prefix}"  # type: ignore[union-attr]


_UNAUTHENTICATED = HTTPException(
    status.HTTP_401_UNAUTHORIZED,
    detail="Not signed in: send a bearer token (POST /api/v1/auth/token) or an X-API-Key header",
    headers={"WWW-Authenticate": "Bearer"},
)


def get_principal(
    session: SessionDep,
    token: Annotated[str | None, Depends(oauth2_scheme)],
    api_key: Annotated[str | None, Depends(api_key_scheme)],
) -> Principal:
    if api_key:
        prefix = api_key_prefix(api_key)
        key = session.scalar(_API_KEY, {"prefix": prefix}) if prefix else None
        principal = _key_principal(api_key, key)
        if _key_use_due(key):
            key.last_used_at = datetime.now(UTC)
        return principal
    if token:
        user_id, token_version = _token_claims(token)
        user = (session.connection().execute(_SIGNED_IN_USER, {"user_id": user_id}).first()
                if user_id is not None else None)
        return _user_principal(user, token_version)
    raise _UNAUTHENTICATED


def _key_principal(api_key: str, key: Row | ApiKey | None) -> Principal:
    """The principal of a valid, unrevoked integration key ``key`` (its row, found by prefix), else 401."""
    if key is None or key.revoked_at is not None or not hmac.compare_digest(key.key_hash, hash_api_key(api_key)):
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, detail="Invalid or revoked API key")
    # Integration keys act with surgeon rights inside their organisation; never admin.
    return Principal(organisation_id=key.organisation_id, role=Role.surgeon, api_key=key)


def _key_use_due(key: Row | ApiKey) -> bool:
    """Whether the key's ``last_used_at`` is older than ``API_KEY_LAST_USED_RESOLUTION``."""
    return key.last_used_at is None or key.last_used_at <= datetime.now(UTC) - API_KEY_LAST_USED_RESOLUTION


def _token_claims(token: str) -> tuple[uuid.UUID | None, int | None]:
    """(user id, token version) of a valid, unexpired bearer token, else (None, None)."""
    decoded = decode_access_token(token)
    if decoded is None or not _is_uuid(decoded[0]):
        return None, None
    return uuid.UUID(decoded[0]), decoded[1]


def _user_principal(user: Row | None, token_version: int | None) -> Principal:
    """The principal of an active user (``_SIGNED_IN_USER``'s row) whose token version still matches, else 401."""
    if user is None or not user.is_active or user.token_version != token_version:
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED,
            detail="Your session has expired or is invalid; please sign in again",
            headers={"WWW-Authenticate": "Bearer"},
        )
    return Principal(organisation_id=user.organisation_id, role=user.role, user=user)


def _is_uuid(value: str) -> bool:
    try:
        uuid.UUID(value)
    except ValueError:
        return False
    return True


CurrentPrincipal = Annotated[Principal, Depends(get_principal)]


#: the signed-in user's organisation, or no row when the bearer token's user is gone, deactivated or on
#: another token version (``_user_principal``'s refusals): a read statement that filters by it checks the
#: sign-in in its own round trip (``ReadAccess``); its bind parameters are ``ReadAccess.scope``'s
SIGNED_IN_ORGANISATION = (select(User.organisation_id)
                          .where(User.id == bindparam("signed_in_user_id"), User.is_active.is_(True),
                                 User.token_version == bindparam("signed_in_token_version"))
                          .scalar_subquery())


@dataclass
class ReadAccess:
    """A read-only request's principal and where its statements run: an autocommit connection of the
    read engine on PostgreSQL (on the event loop, no thread hand-offs), else a session (in the thread pool).

    With a bearer token on PostgreSQL the sign-in is not checked by a statement of its own: ``principal``
    is None and ``claims`` holds the token's (user id, token version) until the endpoint's first statement,
    which filters by ``SIGNED_IN_ORGANISATION`` (``scope``), checks it: a row proves the user active on
    the token's version; no row is followed by ``get_principal``'s full check (``check``), which is also
    run when the endpoint ends without a statement, with an error (a 422 included) or not, so a refused
    sign-in is a 401 whatever else the request did wrong."""

    principal: Principal | None
    connection: AsyncConnection | None = None
    session: Session | None = None
    engine: AsyncEngine | None = None
    claims: tuple[uuid.UUID, int | None] | None = None
    #: the connection came from the pool unchecked: its first statement replaces it once if it is dead
    reused: bool = False

    @property
    def checked(self) -> bool:
        return self.claims is None

    @property
    def scope(self) -> dict:
        """The organisation's bind parameters: ``organisation_id``, or ``SIGNED_IN_ORGANISATION``'s."""
        if self.claims is None:
            return {"organisation_id": self.principal.organisation_id}  # type: ignore[union-attr]
        return {"signed_in_user_id": self.claims[0], "signed_in_token_version": self.claims[1]}

    async def execute(self, statement, params: dict) -> tuple[list[str], list[Row]]:
        """(column names, rows) of ``statement``. On the read engine the statement's SQL, compiled once,
        runs on the driver's connection: SQLAlchemy's execution layer cost more CPU than the statement
        (``driver_sql``; its rows are the driver's values, as SQLAlchemy passes them on for columns without
        a result processor). A failure that left the connection dead goes through SQLAlchemy's own
        execution instead, so that it handles the disconnection as before (``_run``)."""
        if self.connection is None:
            return await run_in_threadpool(_execute_sync, self.session, statement, params)
        sql, processors = driver_sql(statement, self.engine.dialect)  # type: ignore[union-attr]
        if processors:
            params = {name: processors[name](value) if name in processors else value
                      for name, value in params.items()}
        driver = self.connection.sync_connection.connection.driver_connection
        try:
            cursor = driver.cursor()
            await cursor.execute(sql, params)
            rows = await cursor.fetchall()
            self.reused = False
            names = _COLUMN_NAMES.get(sql)
            if names is None:  # the driver builds a description's columns anew on each call
                names = _COLUMN_NAMES[sql] = [column.name for column in cursor.description]
            return names, rows
        except psycopg.Error as exc:
            if not (driver.broken or driver.closed):
                raise DBAPIError.instance(sql, params, exc, psycopg.Error) from exc
        result = await self._run(statement, params)
        return list(result.keys()), result.all()

    async def signed_in(self, found_rows: bool) -> None:
        """After a statement filtered by ``SIGNED_IN_ORGANISATION``: rows prove the sign-in; without any,
        ``check`` says whether there are none or the sign-in is refused (401)."""
        if self.claims is not None:
            if found_rows:
                self.claims = None
            else:
                await self.check()

    async def check(self) -> None:
        """``get_principal``'s check of the bearer token's user (401 when refused); sets ``principal``."""
        if self.claims is not None:
            user = (await self._run(_SIGNED_IN_USER, {"user_id": self.claims[0]})).first()
            self.principal = _user_principal(user, self.claims[1])
            self.claims = None

    async def _run(self, statement, params: dict):
        """``statement`` on the connection; the first one on a connection from the pool is the pool's
        pre-ping too: a dead connection (the server restarted, or did not answer: a disconnection, which
        invalidates the pool's older connections) is replaced once by a new one, whose failure is the
        request's (503)."""
        try:
            return await self.connection.execute(statement, params)  # type: ignore[union-attr]
        except DBAPIError as exc:
            if not (self.reused and exc.connection_invalidated):
                raise
            await self.connection.close()  # type: ignore[union-attr]
            self.connection = None
            self.connection = await self.engine.connect()  # type: ignore[union-attr]
            self.connection.sync_connection.connection.info.pop(FRESH_CONNECTION, None)
            return await self.connection.execute(statement, params)
        finally:
            self.reused = False


#: the column names of ``driver_sql``'s statements, by their SQL
_COLUMN_NAMES: dict[str, list[str]] = {}


@lru_cache(maxsize=64)
def driver_sql(statement, dialect) -> tuple[str, dict]:
    """``statement``'s SQL for the driver, with named placeholders, and its bind parameters' processors
    by name (SQLAlchemy's, e.g. ``UTCDateTime``'s); ``statement`` by identity (a module constant), whose
    bind parameters all have names and no values of their own."""
    compiled = statement.compile(dialect=dialect)
    if any(bind.value is not None or bind.callable is not None for bind in compiled.binds.values()):
        raise ValueError(f"a bind parameter with a value of its own: {compiled.string}")
    return compiled.string, dict(compiled._bind_processors)


def _execute_sync(session: Session, statement, params: dict) -> tuple[list[str], list[Row]]:
    result = session.connection().execute(statement, params)
    return list(result.keys()), result.all()


#: the OpenAPI security of a route with ``ReadAccessDep`` (``openapi_extra``), which reads the two
#: schemes' headers itself: as dependencies of their own they cost FastAPI's solving of two more
READ_ACCESS_SECURITY = {"security": [{oauth2_scheme.scheme_name: []}, {api_key_scheme.scheme_name: []}]}


def _credentials(request: Request) -> tuple[str | None, str | None]:
    """(bearer token, API key) as ``oauth2_scheme`` and ``api_key_scheme`` read them."""
    authorization = request.headers.get("Authorization")
    scheme, token = get_authorization_scheme_param(authorization)
    return (token if authorization and scheme.lower() == "bearer" else None,
            request.headers.get(api_key_scheme.model.name) or None)


async def read_access(request: Request) -> AsyncIterator[ReadAccess]:
    """``get_principal``'s checks (read anew on every request, so a revoked key or a deactivated user is
    refused on the next request in every process) for an endpoint that only reads: on PostgreSQL on the
    event loop, with the read engine (a bearer token's user checked by the endpoint's first statement:
    ``ReadAccess``); on SQLite in the thread pool, in one transaction like ``get_session``. Its route
    states ``READ_ACCESS_SECURITY``."""
    token, api_key = _credentials(request)
    engine = get_read_engine()
    if engine is None:
        session = new_session()
        try:
            principal = await run_in_threadpool(get_principal, session, token, api_key)
            yield ReadAccess(principal, session=session)
        except BaseException:
            await run_in_threadpool(_end_session, session, False)
            raise
        await run_in_threadpool(_end_session, session, True)
        return
    claims = _token_claims(token) if token and not api_key else (None, None)
    if claims[0] is None:
        connection, principal = await _checked_connection(engine, token, api_key)
        access = ReadAccess(principal, connection=connection, engine=engine)
    else:
        connection = await engine.connect()
        reused = not connection.sync_connection.connection.info.pop(FRESH_CONNECTION, False)
        access = ReadAccess(None, connection=connection, engine=engine, claims=claims, reused=reused)
    try:
        try:
            yield access
        except DBAPIError:  # the database failed: 503 whoever asks, as when the check ran first
            raise
        except Exception:
            await access.check()
            raise
        await access.check()
    finally:
        if access.connection is not None:
            await access.connection.close()


async def _checked_connection(engine: AsyncEngine, token: str | None,
                              api_key: str | None) -> tuple[AsyncConnection, Principal]:
    """A connection of the read engine and the principal, checked on it, as the pool's pre-ping did it
    without the ping's round trip on every request: the principal's statement is the ping. When it
    finds a connection from the pool dead (the server restarted, or did not answer: a disconnection,
    which invalidates the pool's older connections), the check is run once more on a new connection,
    whose failure is the request's (503); a new connection's own failure is not retried, as the
    pre-ping did not ping one. When the check needs no statement (no or unusable credentials: 401),
    a connection from the pool is pinged, so the answer when the database is down stays the same."""
    connection = await engine.connect()
    try:
        reused = not connection.sync_connection.connection.info.pop(FRESH_CONNECTION, False)
        try:
            return connection, await _principal_on(connection, token, api_key)
        except DBAPIError as exc:
            if not (reused and exc.connection_invalidated):
                raise
        except HTTPException:
            if reused and not _looks_up(token, api_key):
                await _ping(engine, connection)
            raise
    except BaseException:
        await connection.close()
        raise
    await connection.close()
    connection = await engine.connect()
    try:
        connection.sync_connection.connection.info.pop(FRESH_CONNECTION, None)
        return connection, await _principal_on(connection, token, api_key)
    except BaseException:
        await connection.close()
        raise


def _looks_up(token: str | None, api_key: str | None) -> bool:
    """Whether ``_principal_on`` runs a statement for these credentials."""
    if api_key:
        return api_key_prefix(api_key) is not None
    return bool(token) and _token_claims(token)[0] is not None


async def _ping(engine: AsyncEngine, connection: AsyncConnection) -> None:
    """The pre-ping: a connection from the pool that is dead is replaced by a new one (whose failure to
    open, the server being down, is raised)."""
    try:
        await connection.exec_driver_sql("SELECT 1")
    except DBAPIError as exc:
        if not exc.connection_invalidated:
            raise
        async with engine.connect() as replacement:
            replacement.sync_connection.connection.info.pop(FRESH_CONNECTION, None)


def _end_session(session: Session, commit: bool) -> None:
    try:
        session.commit() if commit else session.rollback()
    finally:
        session.close()


async def _principal_on(connection: AsyncConnection, token: str | None, api_key: str | None) -> Principal:
    """``get_principal`` on an autocommit connection (a key's ``last_used_at`` write commits at once)."""
    if api_key:
        prefix = api_key_prefix(api_key)
        key = (await connection.execute(_API_KEY_ROW, {"prefix": prefix})).first() if prefix else None
        principal = _key_principal(api_key, key)
        if _key_use_due(key):
            await connection.execute(_KEY_USED, {"key_id": key.id, "used_at": datetime.now(UTC)})
        return principal
    if token:
        user_id, token_version = _token_claims(token)
        user = ((await connection.execute(_SIGNED_IN_USER, {"user_id": user_id})).first()
                if user_id is not None else None)
        return _user_principal(user, token_version)
    raise _UNAUTHENTICATED


#: ``scope="function"``: the connection (or session) is given back before the response is sent
ReadAccessDep = Annotated[ReadAccess, Depends(read_access, scope="function")]


def get_current_user(principal: CurrentPrincipal, session: SessionDep) -> User:
    if principal.user is None:
        raise HTTPException(status.HTTP_403_FORBIDDEN, detail="This endpoint needs a signed-in user")
    user = session.get(User, principal.user.id)
    if user is None:  # deleted since the check, within this request
        raise _UNAUTHENTICATED
    return user


CurrentUser = Annotated[User, Depends(get_current_user)]


def require_admin(principal: CurrentPrincipal) -> Principal:
    if principal.role != Role.admin:
        raise HTTPException(status.HTTP_403_FORBIDDEN, detail="Administrator role required")
    return principal


AdminPrincipal = Annotated[Principal, Depends(require_admin)]


def require_operator(principal: CurrentPrincipal) -> Principal:
    if not principal.is_platform_operator:
        raise HTTPException(status.HTTP_403_FORBIDDEN,
                            detail="Platform operator required: this acts across organisations")
    return principal


OperatorPrincipal = Annotated[Principal, Depends(require_operator)]
