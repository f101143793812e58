"""Request dependencies as ``Annotated`` aliases, so a route's signature says what it needs."""

from __future__ import annotations

import hmac
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Annotated

from fastapi import Depends, HTTPException, Request, status
from fastapi.security import APIKeyHeader, OAuth2PasswordBearer
from sqlalchemy import Row, bindparam, select
from sqlalchemy.orm import Session

from backend.core.security import api_key_prefix, decode_access_token, hash_api_key
from backend.db.models import ApiKey, Role, User
from backend.db.session import new_session

#: an API key's ``last_used_at`` is rewritten at most this often: writing it on every request made each
#: read a write, and concurrent requests with one key queued on that row's lock
API_KEY_LAST_USED_RESOLUTION = timedelta(minutes=1)

#: what a bearer token's check reads of the user, in one light query on every request (no ORM object;
#: the statement built once, which costs more than running it); read anew each time, so a deactivated
#: user or a changed token version is refused on the next request in every process
_SIGNED_IN_USER = select(User.id, User.organisation_id, User.role, User.email, User.is_active,
                         User.is_platform_operator, User.token_version).where(User.id == bindparam("user_id"))
_API_KEY = select(ApiKey).where(ApiKey.prefix == bindparam("prefix"))

oauth2_scheme = OAuth2PasswordBearer(tokenUrl="/api/v1/auth/token", auto_error=False)
api_key_scheme = APIKeyHeader(name="X-API-Key", auto_error=False)


def get_session() -> Iterator[Session]:
    """One transaction per request: committed only when the endpoint returns normally."""
    session = new_session()
    try:
        yield session
        session.commit()
    except BaseException:
        session.rollback()
        raise
    finally:
        session.close()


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
    api_key: ApiKey | None = None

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
    request: Request,
    token: Annotated[str | None, Depends(oauth2_scheme)],
    api_key: Annotated[str | None, Depends(api_key_scheme)],
) -> Principal:
    if api_key:
        prefix = api_key_prefix(api_key)
        key = session.scalar(_API_KEY, {"prefix": prefix}) if prefix else None
        if key is None or key.revoked_at is not None or not hmac.compare_digest(key.key_hash, hash_api_key(api_key)):
            raise HTTPException(status.HTTP_401_UNAUTHORIZED, detail="Invalid or revoked API key")
        now = datetime.now(UTC)
        if key.last_used_at is None or key.last_used_at <= now - API_KEY_LAST_USED_RESOLUTION:
            key.last_used_at = now
        # Integration keys act with surgeon rights inside their organisation; never admin.
        return Principal(organisation_id=key.organisation_id, role=Role.surgeon, api_key=key)
    if token:
        decoded = decode_access_token(token)
        user_id, token_version = decoded if decoded else (None, None)
        user = (session.connection().execute(_SIGNED_IN_USER, {"user_id": uuid.UUID(user_id)}).first()
                if user_id and _is_uuid(user_id) else None)
        if user is None or not user.is_active or user.token_version != token_version:
            raise HTTPException(
                status.HTTP_401_UNAUTHORIZED,
                detail="Your session has expired or is invalid; please sign in again",
                headers={"WWW-Authenticate": "Bearer"},
            )
        return Principal(organisation_id=user.organisation_id, role=user.role, user=user)
    raise _UNAUTHENTICATED


def _is_uuid(value: str) -> bool:
    try:
        uuid.UUID(value)
    except ValueError:
        return False
    return True


CurrentPrincipal = Annotated[Principal, Depends(get_principal)]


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
